"""`rbvk bake` end to end: a small stage in, a layer and light maps out, the input untouched."""
from __future__ import annotations

import hashlib

import numpy as np
import pytest
from click.testing import CliRunner

pytestmark = pytest.mark.gpu

STAGE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
    def Mesh "floor" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-2, 0, -2), (-2, 0, 2), (2, 0, 2), (2, 0, -2)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/grey>
    }
    def Scope "Looks"
    {
        def Material "grey"
        {
            token outputs:surface.connect = </World/Looks/grey/surface.outputs:surface>
            def Shader "surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
                token outputs:surface
            }
        }
    }
    def Camera "cam"
    {
        float focalLength = 10
        float horizontalAperture = 20
        float verticalAperture = 20
        float2 clippingRange = (0.1, 100)
        double3 xformOp:translate = (0, 3, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
    def RectLight "light"
    {
        float inputs:intensity = 10
        float inputs:width = 1
        float inputs:height = 1
        double3 xformOp:translate = (0, 1.5, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
}
"""


def run(args):
    from rbvk.cli.main import main

    return CliRunner().invoke(main, args, catch_exceptions=False)


def test_bake_writes_a_layer_of_overs_and_light_maps(tmp_path):
    from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdUtils

    from rbvk.bake.textures import read_exr
    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    before = hashlib.sha256(src.read_bytes()).hexdigest()
    out = tmp_path / "out" / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--bounces", "1", "--directions", "64", "--texel-size", "0.2"])
    assert result.exit_code == 0, result.output
    assert hashlib.sha256(src.read_bytes()).hexdigest() == before, "the input stage must not change"
    assert "estimated error" in result.output

    stage = Usd.Stage.Open(str(out))
    layer = stage.GetRootLayer()
    assert list(layer.subLayerPaths) == ["../scene.usda"]
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert layer.defaultPrim == "World"
    assert "rbvk:bake" in layer.customLayerData
    floor = stage.GetPrimAtPath("/World/floor")
    assert layer.GetPrimAtPath("/World/floor").specifier == Sdf.SpecifierOver
    st1 = UsdGeom.PrimvarsAPI(floor).GetPrimvar("st1")
    assert st1.GetInterpolation() == "faceVarying" and len(st1.Get()) == 4
    # the default --bind variant: the light map for every purpose (Blender imports "full")
    for purpose in ("allPurpose", "full", "preview"):
        bound = UsdShade.MaterialBindingAPI(floor).ComputeBoundMaterial(purpose)[0]
        assert bound.GetPath().pathString == "/World/rbvk_looks/lightmap", purpose
    # the layer's folder alone would lose its input: the warning says so and names --package
    assert "copying that folder alone breaks the bake; --package" in result.output
    _, _, unresolved = UsdUtils.ComputeAllDependencies(str(out))
    assert not unresolved
    from pxr import UsdValidation

    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    assert len(validators) > 10 and not errors, [e.GetMessage() for e in errors]

    irradiance = read_exr(out.parent / "textures" / "scene.irradiance.exr")
    light = load_lights(str(src))[0]
    peak = float(rect_irradiance_exact(light, [0, 0, 0], [0, 1, 0])[0])
    covered = irradiance[..., 3] > 0.5
    # the brightest texel sits under the light: its irradiance (direct, plus one bounce
    # of nothing: the floor alone sees no other surface) is the exact peak within 5 %
    assert abs(irradiance[..., 0][covered].max() / peak - 1) < 0.05


def test_render_of_the_bake_shows_albedo_over_pi_times_irradiance(tmp_path):
    """`rbvk render` from a camera above the floor: the pixel at the image centre (the
    point under the light) is albedo / pi * E_peak; beyond the floor, nothing."""
    from rbvk.bake.textures import read_exr
    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    out = tmp_path / "scene.baked.usda"
    assert run(["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.1"]).exit_code == 0
    image_path = tmp_path / "view.exr"
    result = run(["render", str(out), "--camera", "/World/cam", "--width", "65", "--height", "65",
                  "-o", str(image_path)])
    assert result.exit_code == 0, result.output
    image = read_exr(image_path)
    peak = float(rect_irradiance_exact(load_lights(str(src))[0], [0, 0, 0], [0, 1, 0])[0])
    assert abs(image[32, 32, 0] / (0.5 / np.pi * peak) - 1) < 0.05
    # the 4 m floor seen from 3 m with a 90-degree view fills the middle 4/6 of the image
    assert image[32, 2, 3] == 0 and image[32, 20, 3] == 1
    assert run(["render", str(out), "--camera", "/World/cam", "-o", str(tmp_path / "v.png")]).exit_code == 0


def test_bad_stage_exits_1_naming_prim_and_attribute(tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text(STAGE.replace("(2, 0, 2)", "(nan, 0, 2)"))
    result = run(["bake", str(bad), "-o", str(tmp_path / "x.usda")])
    assert result.exit_code == 1
    assert "/World/floor" in result.output and "points" in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "x.usda").exists()


def test_sh_1_writes_four_coefficient_maps_named_in_the_layer(tmp_path):
    from pxr import Usd

    from rbvk.bake.textures import read_exr

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    out = tmp_path / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.2", "--sh", "1"])
    assert result.exit_code == 0, result.output
    stage = Usd.Stage.Open(str(out))
    floor = stage.GetPrimAtPath("/World/floor")
    names = ["L00", "L1m1", "L10", "L11"]
    files = [floor.GetAttribute(f"rbvk:lightmap:sh:{n}").Get().resolvedPath for n in names]
    assert all(files)
    c = [read_exr(f)[..., 0] for f in files]
    irr = read_exr(out.parent / "textures" / "scene.irradiance.exr")
    covered = irr[..., 3] > 0.5
    # light from above: the y coefficient is positive everywhere, and under the light
    # the L1 vector (x, y, z) = (L11, L1-1, L10) points straight up
    assert np.all(c[1][covered] > 0)
    y, x = np.unravel_index(np.argmax(np.where(covered, irr[..., 0], 0)), covered.shape)
    v = np.array([c[3][y, x], c[1][y, x], c[2][y, x]])
    np.testing.assert_allclose(v / np.linalg.norm(v), [0, 1, 0], atol=0.1)


def test_usage_errors_exit_2(tmp_path):
    assert run(["bake", "--texel-size", "-1", "x.usda"]).exit_code == 2
    assert run(["bake", "--sh", "3", str(tmp_path / "x.usda")]).exit_code == 2
    assert run(["bake", "--bind", "material", str(tmp_path / "x.usda")]).exit_code == 2
    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    result = run(["bake", str(src), "-o", str(tmp_path / "scene.usdz"), "--package"])
    assert result.exit_code == 2 and "--package writes a .usdz beside it" in result.output


INSTANCED = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

class Xform "Proto"
{
    def Mesh "Geo"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]
        uniform token subdivisionScheme = "none"
    }
}

def Xform "World"
{
    def Xform "A" (
        instanceable = true
        references = </Proto>
    )
    {
        double3 xformOp:translate = (-1.5, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Xform "B" (
        instanceable = true
        references = </Proto>
    )
    {
        double3 xformOp:translate = (1.5, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
    def Camera "Cam"
    {
        float focalLength = 10
        float horizontalAperture = 20
        float verticalAperture = 20
        double3 xformOp:translate = (0, 6, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
    def DistantLight "sun"
    {
        float inputs:intensity = 2
        bool inputs:normalize = 1
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
}
"""


def test_scene_graph_instances_get_their_own_light_maps(tmp_path):
    """Overs below an instance are ignored by composition, so the bake layer makes the
    baked instances real prims; each then carries its own st1 into the shared atlas."""
    from pxr import Usd, UsdGeom

    from rbvk.cli.main import main

    src = tmp_path / "inst.usda"
    src.write_text(INSTANCED)
    before = src.read_bytes()
    result = CliRunner().invoke(main, ["bake", str(src), "--texel-size", "0.1", "--bounces", "0"])
    assert result.exit_code == 0, result.output
    assert src.read_bytes() == before
    stage = Usd.Stage.Open(str(tmp_path / "inst.baked.usda"))
    uvs = []
    for name in ("A", "B"):
        assert not stage.GetPrimAtPath(f"/World/{name}").IsInstance()
        geo = stage.GetPrimAtPath(f"/World/{name}/Geo")
        st1 = UsdGeom.PrimvarsAPI(geo).GetPrimvar("st1").Get()
        assert st1 is not None and geo.GetAttribute("rbvk:lightmap:file").Get() is not None
        uvs.append(np.asarray(st1))
    # two different charts of the atlas (not one shared set of UVs)
    assert np.abs(uvs[0] - uvs[1]).max() > 0.05
    from rbvk.bake.textures import read_exr

    out = tmp_path / "view.exr"
    result = CliRunner().invoke(main, ["render", str(tmp_path / "inst.baked.usda"), "--camera", "/World/Cam",
                                       "--width", "64", "--height", "64", "-o", str(out)])
    assert result.exit_code == 0, result.output
    image = read_exr(out)[..., :3]
    # both instances lit by the sun from straight above: 0.18 / pi * 2 W m^-2 (default albedo)
    for x in (0.5 - 1.5 / 12, 0.5 + 1.5 / 12):  # the instances' centres in the image (12 m wide at 6 m)
        px = image[32, int(x * 64)]
        np.testing.assert_allclose(px, 0.18 / np.pi * 2, rtol=0.02)


POINT_INSTANCED = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
    def PointInstancer "PI"
    {
        point3f[] positions = [(-2, 0, 0), (0, 0, 0), (2.5, 0, 0)]
        float3[] scales = [(1, 1, 1), (0.5, 0.5, 0.5), (1.5, 1.5, 1.5)]
        int[] protoIndices = [0, 0, 0]
        rel prototypes = [</World/PI/Protos/Plate>]
        def Scope "Protos"
        {
            def Mesh "Plate"
            {
                int[] faceVertexCounts = [4]
                int[] faceVertexIndices = [0, 1, 2, 3]
                point3f[] points = [(-0.5, 0, -0.5), (-0.5, 0, 0.5), (0.5, 0, 0.5), (0.5, 0, -0.5)]
                uniform token subdivisionScheme = "none"
            }
        }
    }
    def Camera "Cam"
    {
        float focalLength = 10
        float horizontalAperture = 20
        float verticalAperture = 20
        double3 xformOp:translate = (0, 6, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }
    def DistantLight "sun"
    {
        float inputs:intensity = 2
        bool inputs:normalize = 1
        float3 xformOp:rotateXYZ = (-60, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
}
"""


def test_point_instances_share_the_prototype_st1_with_a_scale_and_offset_each(tmp_path):
    """Like Unity's lightmapScaleOffset: the prototype carries one st1, every instance a
    scale and offset into the atlas (primvars:rbvk:lightmapScaleOffset on the
    PointInstancer), sized to the instance; rbvk render shows each instance lit."""
    from pxr import Usd, UsdGeom, UsdShade

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    src = tmp_path / "pi.usda"
    src.write_text(POINT_INSTANCED)
    result = CliRunner().invoke(main, ["bake", str(src), "--texel-size", "0.05", "--bounces", "0"])
    assert result.exit_code == 0, result.output
    assert "not written back" not in result.output
    stage = Usd.Stage.Open(str(tmp_path / "pi.baked.usda"))
    # the prototype keeps its own (here: no) material: the light-map one would ignore the scale and offset
    assert "their prototypes keep their own material" in result.output
    assert not UsdShade.MaterialBindingAPI(stage.GetPrimAtPath("/World/PI/Protos/Plate")).ComputeBoundMaterial("full")[0]
    so = np.asarray(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/PI")).GetPrimvar("rbvk:lightmapScaleOffset").Get())
    assert so.shape == (3, 4)
    # each instance's region scales with its size (scales 1, 0.5, 1.5), regions disjoint
    np.testing.assert_allclose(so[:, 0] / so[0, 0], [1, 0.5, 1.5], rtol=0.05)
    st1 = np.asarray(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath("/World/PI/Protos/Plate")).GetPrimvar("st1").Get())
    boxes = [(st1 * s[:2] + s[2:]) for s in so]
    for a in range(3):
        assert np.all((boxes[a] >= -1e-6) & (boxes[a] <= 1 + 1e-6))
        for b in range(a):
            lo_a, hi_a, lo_b, hi_b = boxes[a].min(0), boxes[a].max(0), boxes[b].min(0), boxes[b].max(0)
            assert np.any(hi_a <= lo_b + 1e-6) or np.any(hi_b <= lo_a + 1e-6), (a, b)
    out = tmp_path / "view.exr"
    result = CliRunner().invoke(main, ["render", str(tmp_path / "pi.baked.usda"), "--camera", "/World/Cam",
                                       "--width", "96", "--height", "96", "-o", str(out)])
    assert result.exit_code == 0, result.output
    image = read_exr(out)[..., :3]
    expected = 0.18 / np.pi * 2 * np.cos(np.radians(30))  # the sun 60 degrees above the horizon
    for x in (-2, 0, 2.5):  # instance centres, 12 m across the image at 6 m
        np.testing.assert_allclose(image[48, int((0.5 + x / 12) * 96)], expected, rtol=0.03)


@pytest.mark.parametrize("body", [
    'def RectLight "light"\n{\n    float inputs:intensity = 10\n}\n',
    'def RectLight "light"\n{\n}\ndef Mesh "empty"\n{\n    point3f[] points = []\n    int[] faceVertexCounts = []\n'
    '    int[] faceVertexIndices = []\n}\n',
])
def test_a_stage_with_nothing_to_bake_is_one_error_naming_it(tmp_path, body):
    """Issue 13: a RectLight-only stage ended `rbvk bake` in `ValueError: positions is
    empty` (the bounding sphere of no triangles) instead of a message."""
    src = tmp_path / "lit_nothing.usda"
    src.write_text('#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n' + body)
    result = run(["bake", str(src), "-o", str(tmp_path / "out.usda")])
    assert result.exit_code == 1
    assert f"error: {src}: nothing to bake: no visible Mesh" in result.output
    assert not (tmp_path / "out.usda").exists()


@pytest.mark.parametrize("args, expect", [
    (["--texel-size", "1e-9"], "/World/floor: --texel-size 1e-09 m gives this mesh ~"),
    (["--seed", "-1"], "Invalid value for '--seed'"),
])
def test_absurd_bake_options_are_one_error(tmp_path, args, expect):
    """Found by the fuzz corpus: --texel-size 1e-9 laid out sectors for hours (one mesh
    is never split, so it asked for ~1e19 texels); --seed -1 reached numpy's ValueError."""
    from rbvk.cli.main import main

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    result = CliRunner().invoke(main, ["bake", str(src), "-o", str(tmp_path / "out.usda"), *args])
    assert result.exit_code in (1, 2) and expect in result.output, result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
    assert not (tmp_path / "out.usda").exists()


@pytest.mark.parametrize("option, value", [("--texel-size", "inf"), ("--time-limit", "nan"),
                                           ("--bundle-res", "1000000000")])
def test_non_finite_and_oversized_options_are_usage_errors(tmp_path, option, value):
    """Found by the fuzz corpus: --texel-size inf passed `> 0` and laid out an inf-texel
    atlas for minutes; --bundle-res 1e9 was silently clamped to 4096^2 bundles."""
    from rbvk.cli.main import main

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    result = CliRunner().invoke(main, ["bake", str(src), "-o", str(tmp_path / "out.usda"), option, value])
    assert result.exit_code == 2 and f"Invalid value for '{option}'" in result.output, result.output


def test_the_estimate_names_whose_view_it_is(tmp_path):
    """--error-camera: by default the stage's cameras (named on the summary line and in the
    layer), `none` surface area, and a path that is no camera of the stage one error
    naming the file, the path and the option, before any GPU work."""
    from pxr import Sdf

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    base = ["bake", str(src), "--bounces", "0", "--texel-size", "0.25"]
    seen = run(base + ["-o", str(tmp_path / "a.usda")])
    assert seen.exit_code == 0 and "(as seen from /World/cam)" in seen.output, seen.output
    area = run(base + ["-o", str(tmp_path / "b.usda"), "--error-camera", "none"])
    assert area.exit_code == 0 and "as seen from" not in area.output
    views = [Sdf.Layer.FindOrOpen(str(tmp_path / f)).customLayerData["rbvk:bake"]["errorView"]
             for f in ("a.usda", "b.usda")]
    assert views == ["/World/cam", "surface area"]
    # a camera that sees none of the baked texels: the weights fall back to area, and say so
    away = tmp_path / "away.usda"
    away.write_text(STAGE.replace("float3 xformOp:rotateXYZ = (-90, 0, 0)", "float3 xformOp:rotateXYZ = (90, 0, 0)", 1))
    sky = run(["bake", str(away), "--bounces", "0", "--texel-size", "0.25", "-o", str(tmp_path / "d.usda")])
    assert sky.exit_code == 0 and "as seen from" not in sky.output, sky.output
    assert Sdf.Layer.FindOrOpen(str(tmp_path / "d.usda")).customLayerData["rbvk:bake"]["errorView"] == "surface area"
    bad = run(base + ["-o", str(tmp_path / "c.usda"), "--error-camera", "/World/floor"])
    assert bad.exit_code == 1 and "Traceback" not in bad.output
    assert all(s in bad.output for s in (str(src), "/World/floor", "--error-camera", "/World/cam")), bad.output
    assert not (tmp_path / "c.usda").exists()
