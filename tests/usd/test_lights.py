"""usd_io.lights (UsdLux -> Light, the spec's radiance formula) and usd_io.light_field
(quadrature references checked against closed forms)."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pxr")

from rbvk.usd_io import light_field as lf
from rbvk.usd_io.common import SceneError
from rbvk.usd_io.lights import Light, Shaping, blackbody_rgb, distant_size_factor, load_lights

from tests.data_paths import LUXTEST
HEADER = '#usda 1.0\n(\n    metersPerUnit = {mpu}\n    upAxis = "Y"\n)\n'


def write(tmp_path: Path, body: str, mpu: float = 1, name: str = "lights.usda") -> Path:
    path = tmp_path / name
    path.write_text(HEADER.format(mpu=mpu) + body)
    return path


def prim(type_name: str, name: str, attrs: str = "", meta: str = "") -> str:
    head = f'def {type_name} "{name}"' + (f" (\n    {meta}\n)" if meta else "")
    lines = "\n".join("    " + a.strip() for a in attrs.strip().splitlines() if a.strip())
    return f"{head}\n{{\n{lines}\n}}\n"


def one(tmp_path, type_name, attrs="", mpu=1, meta="", **kw) -> Light:
    lights = load_lights(write(tmp_path, prim(type_name, "L", attrs, meta), mpu), **kw)
    assert len(lights) == 1
    return lights[0]


def mk(kind, transform=None, radiance=(1.0, 2.0, 3.0), **kw) -> Light:
    """A Light built directly (world metres), for the light-field tests."""
    m = np.eye(4) if transform is None else np.asarray(transform, dtype=np.float64)
    return Light(kind=kind, path="/test", type_name="", transform=m, radiance=np.asarray(radiance, float), **kw)


BASE = """
    float inputs:intensity = 2
    float inputs:exposure = 1
    color3f inputs:color = (0.5, 1, 0.25)
"""
COLOR = np.array([0.5, 1.0, 0.25])


# ----------------------------------------------------------------------------- radiance formula
@pytest.mark.parametrize("normalize", [False, True])
def test_rect_radiance_intensity_exposure_color_normalize(tmp_path, normalize):
    light = one(tmp_path, "RectLight", BASE + f"""
        float inputs:width = 2
        float inputs:height = 3
        bool inputs:normalize = {int(normalize)}""")
    # 2 · 2^1 · colour, divided by the area 2·3 = 6 when normalized.
    expected = 4.0 * COLOR / (6.0 if normalize else 1.0)
    np.testing.assert_allclose(light.radiance, expected, rtol=1e-6)
    assert light.kind == "rect" and light.width == 2 and light.height == 3
    assert light.size_factor == pytest.approx(6.0 if normalize else 1.0)
    np.testing.assert_allclose(light.axis, [0, 0, -1])


def test_rect_normalize_includes_transform_scale(tmp_path):
    light = one(tmp_path, "RectLight", BASE + """
        float inputs:width = 2
        float inputs:height = 3
        bool inputs:normalize = 1
        double3 xformOp:scale = (2, 0.5, 7)
        uniform token[] xformOpOrder = ["xformOp:scale"]""")
    # world area = (2·2)·(3·0.5) = 6 (the z scale does not matter)
    assert light.size_factor == pytest.approx(6.0)
    assert light.world_area == pytest.approx(6.0)
    np.testing.assert_allclose(light.radiance, 4.0 * COLOR / 6.0, rtol=1e-6)


@pytest.mark.parametrize("type_name, attrs, area", [
    ("DiskLight", "float inputs:radius = 0.5", math.pi * 0.25),
    ("SphereLight", "float inputs:radius = 0.5", 4 * math.pi * 0.25),
    ("CylinderLight", "float inputs:radius = 0.5\nfloat inputs:length = 2", 2 * math.pi * 0.5 * 2),
])
@pytest.mark.parametrize("normalize", [False, True])
def test_area_light_size_factors(tmp_path, type_name, attrs, area, normalize):
    light = one(tmp_path, type_name, BASE + attrs + f"\nbool inputs:normalize = {int(normalize)}")
    np.testing.assert_allclose(light.radiance, 4.0 * COLOR / (area if normalize else 1.0), rtol=1e-6)
    assert light.world_area == pytest.approx(area)


def test_sphere_normalize_uniform_scale_squared(tmp_path):
    light = one(tmp_path, "SphereLight", """
        float inputs:radius = 0.5
        bool inputs:normalize = 1
        double3 xformOp:scale = (3, 3, 3)
        uniform token[] xformOpOrder = ["xformOp:scale"]""")
    assert light.size_factor == pytest.approx(4 * math.pi * 1.5 ** 2)
    np.testing.assert_allclose(light.radiance, 1.0 / (4 * math.pi * 2.25), rtol=1e-6)


@pytest.mark.parametrize("angle", [0.0, 0.53, 10.0, 120.0, 200.0])
@pytest.mark.parametrize("normalize", [False, True])
def test_distant_size_factor(tmp_path, angle, normalize):
    light = one(tmp_path, "DistantLight", BASE + f"float inputs:angle = {angle}\nbool inputs:normalize = {int(normalize)}")
    theta = math.radians(angle) / 2
    if theta == 0:
        factor = 1.0
    elif theta <= math.pi / 2:
        factor = math.pi * math.sin(theta) ** 2
    else:
        factor = (2 - math.sin(theta) ** 2) * math.pi
    assert distant_size_factor(angle) == pytest.approx(factor)
    np.testing.assert_allclose(light.radiance, 4.0 * COLOR / (factor if normalize else 1.0), rtol=1e-6)
    assert light.angle == pytest.approx(angle)


def test_distant_fallback_intensity_is_50000(tmp_path):
    light = one(tmp_path, "DistantLight")
    np.testing.assert_allclose(light.radiance, [50000.0] * 3)
    assert light.angle == pytest.approx(0.53)


def test_normalized_distant_light_gives_intensity_lux_facing_it(tmp_path):
    for angle in (1.0, 40.0, 160.0):
        light = one(tmp_path, "DistantLight", f"float inputs:intensity = 3\nfloat inputs:angle = {angle}\n"
                    "bool inputs:normalize = 1")
        # the light travels along -Z: a surface facing +Z faces it
        e = lf.irradiance(light, (0, 0, 0), (0, 0, 1))
        np.testing.assert_allclose(e, 3.0, rtol=1e-6)


def test_dome_ignores_normalize(tmp_path):
    light = one(tmp_path, "DomeLight", BASE + "bool inputs:normalize = 1")
    np.testing.assert_allclose(light.radiance, 4.0 * COLOR, rtol=1e-6)
    assert light.size_factor == 1.0


def test_color_temperature_6500_is_white(tmp_path):
    light = one(tmp_path, "SphereLight", """
        float inputs:intensity = 2
        bool inputs:enableColorTemperature = 1
        float inputs:colorTemperature = 6500""")
    np.testing.assert_allclose(light.radiance, [2.0, 2.0, 2.0], rtol=1e-6)
    assert light.color_temperature == 6500
    # Storm's luma-1 normalisation is not white at 6500 K
    np.testing.assert_allclose(blackbody_rgb(6500, "luma"), [1.0433, 0.9836, 1.0346], atol=2e-4)
    np.testing.assert_allclose(blackbody_rgb(6500), [1, 1, 1], atol=1e-12)


def test_color_temperature_warm_and_cool_and_disabled(tmp_path):
    warm = one(tmp_path, "SphereLight", "bool inputs:enableColorTemperature = 1\nfloat inputs:colorTemperature = 2000")
    assert warm.radiance[0] > warm.radiance[1] > warm.radiance[2]
    cool = one(tmp_path, "SphereLight", "bool inputs:enableColorTemperature = 1\nfloat inputs:colorTemperature = 9000")
    assert cool.radiance[2] > cool.radiance[1] > cool.radiance[0]
    off = one(tmp_path, "SphereLight", "bool inputs:enableColorTemperature = 0\nfloat inputs:colorTemperature = 2000")
    np.testing.assert_allclose(off.radiance, [1, 1, 1])
    assert off.color_temperature is None


def test_color_temperature_out_of_range_is_clamped_with_a_warning(tmp_path):
    lights = load_lights(write(tmp_path, prim("SphereLight", "L", "bool inputs:enableColorTemperature = 1\n"
                                              "float inputs:colorTemperature = 11000")))
    assert lights[0].color_temperature == 10000
    np.testing.assert_allclose(lights[0].radiance, blackbody_rgb(10000))
    assert any("/L: inputs:colorTemperature: 11000 K is outside" in w for w in lights.warnings)


# ----------------------------------------------------------------------------- units, transforms
def test_meters_per_unit_scales_positions_and_sizes(tmp_path):
    body = prim("RectLight", "L", """
        float inputs:width = 100
        float inputs:height = 50
        bool inputs:normalize = 1
        double3 xformOp:translate = (0, 200, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]""")
    path = write(tmp_path, body, mpu=0.01)
    scene = load_lights(path)[0]
    assert scene.width == pytest.approx(1.0) and scene.height == pytest.approx(0.5)
    np.testing.assert_allclose(scene.position, [0, 2, 0])
    assert scene.world_area == pytest.approx(0.5)
    # the spec (default) normalizes by the area in scene units², the PR-3587 option by m²
    assert scene.size_factor == pytest.approx(5000.0) and scene.size_factor_units == "scene units^2"
    metres = load_lights(path, normalize_area="meters")[0]
    assert metres.size_factor == pytest.approx(0.5) and metres.size_factor_units == "m^2"
    np.testing.assert_allclose(metres.radiance / scene.radiance, 1e4, rtol=1e-9)
    # the same light authored in metres gives the same irradiance as the metres option
    ref = load_lights(write(tmp_path, prim("RectLight", "L", """
        float inputs:width = 1
        float inputs:height = 0.5
        bool inputs:normalize = 1
        double3 xformOp:translate = (0, 2, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]"""), name="m.usda"))[0]
    p, n = (0.1, 2.05, -0.8), (0, 0, 1)
    np.testing.assert_allclose(lf.irradiance(metres, p, n), lf.irradiance(ref, p, n), rtol=1e-9)


def test_unnormalized_light_irradiance_is_unit_independent(tmp_path):
    cm = load_lights(write(tmp_path, prim("SphereLight", "L", """
        float inputs:radius = 20
        double3 xformOp:translate = (0, 300, 0)
        uniform token[] xformOpOrder = ["xformOp:translate"]"""), mpu=0.01))[0]
    assert cm.radius == pytest.approx(0.2)
    e = lf.irradiance(cm, (0, 0, 0), (0, 1, 0))
    np.testing.assert_allclose(e, math.pi * (0.2 / 3.0) ** 2, rtol=1e-6)


def test_world_transform_of_nested_xforms(tmp_path):
    body = """def Xform "A" {
    double3 xformOp:translate = (1, 2, 3)
    double xformOp:rotateX = 90
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
""" + "\n".join("    " + l for l in prim("DiskLight", "L", """
        float inputs:radius = 0.25
        double3 xformOp:translate = (0, 0, 1)
        uniform token[] xformOpOrder = ["xformOp:translate"]""").splitlines()) + "\n}\n"
    light = load_lights(write(tmp_path, body, mpu=0.5))[0]
    assert light.path == "/A/L"
    # rotateX 90 maps local +Z to world -Y; translations in metres (× 0.5)
    np.testing.assert_allclose(light.position, [0.5, 0.5, 1.5], atol=1e-12)
    np.testing.assert_allclose(light.axis, [0, 1, 0], atol=1e-12)
    assert light.radius == pytest.approx(0.125)


def test_invisible_and_guide_lights_are_skipped(tmp_path):
    body = (prim("SphereLight", "Visible") + prim("SphereLight", "Hidden", 'token visibility = "invisible"')
            + prim("SphereLight", "Guide", 'uniform token purpose = "guide"')
            + 'def Xform "Off" {\n    token visibility = "invisible"\n' + prim("RectLight", "Child") + "}\n")
    lights = load_lights(write(tmp_path, body))
    assert [l.path for l in lights] == ["/Visible"]


def test_treat_as_point_and_line_flags(tmp_path):
    pt = one(tmp_path, "SphereLight", "float inputs:radius = 0.1\nbool treatAsPoint = 1")
    ln = one(tmp_path, "CylinderLight", "float inputs:radius = 0.1\nbool treatAsLine = 1")
    assert pt.treat_as_point and not pt.treat_as_line
    assert ln.treat_as_line and ln.length == 1.0
    # a point light gives exactly what the finite sphere gives a point facing it
    sphere = mk("sphere", radius=0.1)
    point = mk("sphere", radius=0.1, treat_as_point=True)
    for p in [(0, 0, 2.0), (0.3, -1.0, 0.5)]:
        n = -np.asarray(p) / np.linalg.norm(p)
        np.testing.assert_allclose(lf.irradiance(point, p, n), lf.sphere_irradiance_exact(sphere, p, n), rtol=1e-12)


# ----------------------------------------------------------------------------- errors and warnings
def test_bad_values_are_all_reported_at_once(tmp_path):
    body = (prim("RectLight", "NegIntensity", "float inputs:intensity = -1")
            + prim("RectLight", "ZeroWidth", "float inputs:width = 0")
            + prim("SphereLight", "NegRadius", "float inputs:radius = -0.5")
            + prim("DiskLight", "NanExposure", "float inputs:exposure = nan")
            + prim("CylinderLight", "BadColor", "color3f inputs:color = (1, -1, 0)")
            + prim("DomeLight", "MissingTexture", "asset inputs:texture:file = @./nowhere.exr@")
            + prim("SphereLight", "Fine"))
    path = write(tmp_path, body)
    with pytest.raises(SceneError) as info:
        load_lights(path)
    problems = info.value.problems
    assert len(problems) == 6, problems
    expect = [("/NegIntensity", "inputs:intensity", "negative"), ("/ZeroWidth", "inputs:width", "zero-size"),
              ("/NegRadius", "inputs:radius", "> 0"), ("/NanExposure", "inputs:exposure", "not finite"),
              ("/BadColor", "inputs:color", "negative"), ("/MissingTexture", "inputs:texture:file", "cannot be resolved")]
    for (prim_path, attr, what), line in zip(expect, problems):
        assert line.startswith(f"{path}: {prim_path}: {attr}: ") and what in line, line
    assert "6 problems" in str(info.value)


def test_unreadable_light_texture_is_an_error(tmp_path):
    (tmp_path / "junk.exr").write_text("not an image")
    with pytest.raises(SceneError) as info:
        load_lights(write(tmp_path, prim("RectLight", "L", "asset inputs:texture:file = @./junk.exr@")))
    assert "/L: inputs:texture:file:" in info.value.problems[0] and "not a readable image" in info.value.problems[0]


def test_unsupported_features_warn_naming_prim_and_attribute(tmp_path):
    body = (prim("SphereLight", "Linked", """
                rel collection:lightLink:includes = </Other>
                float inputs:specular = 0.5""",
                 meta='prepend apiSchemas = ["CollectionAPI:lightLink"]')
            + prim("SphereLight", "Filtered", "rel light:filters = </Filter>")
            + prim("LightFilter", "Filter")
            + prim("PortalLight", "Portal")
            + prim("Mesh", "Glow", "", meta='prepend apiSchemas = ["MeshLightAPI"]')
            + prim("SphereLight", "Old", "float intensity = 4")
            + prim("Xform", "Other"))
    lights = load_lights(write(tmp_path, body))
    assert sorted(l.path for l in lights) == ["/Filtered", "/Linked", "/Old"]
    text = "\n".join(lights.warnings)
    for needle in ["/Linked: collection:lightLink: light linking (includes) is not supported",
                   "/Linked: inputs:specular: 0.5: the specular multiplier",
                   "/Filtered: light:filters: light filters are not supported",
                   "/Portal: PortalLight", "/Glow: MeshLightAPI",
                   "/Old: intensity: unprefixed"]:
        assert needle in text, (needle, text)


def test_time_sampled_lights_at_default_time_warn(tmp_path):
    lights = load_lights(write(tmp_path, prim("RectLight", "L", "float inputs:intensity.timeSamples = {1: 5, 2: 6}")))
    assert lights[0].radiance[0] == 1.0  # the schema fallback
    assert any("time-sampled (inputs:intensity)" in w for w in lights.warnings)
    assert load_lights(write(tmp_path, prim("RectLight", "L", "float inputs:intensity.timeSamples = {1: 5, 2: 6}")),
                       2)[0].radiance[0] == 6.0


def test_dome_texture_format_and_pole(tmp_path):
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(oiio.ImageSpec(8, 4, 3, "float"))
    oiio.ImageBufAlgo.fill(buf, (0.5, 0.5, 0.5))
    assert buf.write(str(tmp_path / "env.exr"))
    ok = one(tmp_path, "DomeLight", 'asset inputs:texture:file = @./env.exr@\ntoken inputs:texture:format = "latlong"')
    assert ok.texture_file == str(tmp_path / "env.exr") and ok.texture_format == "latlong"
    lights = load_lights(write(tmp_path, prim("DomeLight", "L", 'asset inputs:texture:file = @./env.exr@\n'
                                              'token inputs:texture:format = "mirroredBall"')))
    assert lights[0].texture_file is None
    assert any("/L: inputs:texture:format: 'mirroredBall' dome textures are not supported" in w for w in lights.warnings)
    z = load_lights(write(tmp_path, prim("DomeLight_1", "L", 'uniform token poleAxis = "Z"')))[0]
    assert z.kind == "dome" and z.dome_pole == "Z"


# ----------------------------------------------------------------------------- luxtest
DESCRIPTIONS = json.loads((LUXTEST / "light_descriptions.json").read_text()) if LUXTEST.exists() else {}
LUX_KINDS = {"rect": "rect", "disk": "disk", "sphere": "sphere", "cylinder": "cylinder", "distant": "distant",
             "dome": "dome", "visibleRect": "rect"}
FALLBACKS = {"inputs:intensity": 1.0, "inputs:exposure": 0.0, "inputs:normalize": False,
             "inputs:enableColorTemperature": False, "inputs:colorTemperature": 6500.0, "inputs:radius": 0.5,
             "inputs:width": 1.0, "inputs:angle": 0.53, "inputs:shaping:cone:angle": 180.0,
             "inputs:shaping:cone:softness": 0.0, "inputs:shaping:focus": 0.0,
             "inputs:shaping:focusTint": [0.0, 0.0, 0.0]}


def _expected(name: str, frame: int) -> dict:
    values = dict(FALLBACKS)
    if name == "distant":
        values["inputs:intensity"] = 50000.0
    for group in DESCRIPTIONS[name].get("frame_groups", []):
        if group["frames"][0] <= frame <= group["frames"][1]:
            values.update(group["non_default_constants"])
            for attr, by_frame in group["varying"].items():
                values[attr] = by_frame[str(frame)]
    return values


@pytest.mark.skipif(not LUXTEST.exists(), reason="shared luxtest scenes not present")
@pytest.mark.parametrize("name", sorted(LUX_KINDS))
def test_luxtest_lights_match_light_descriptions(name):
    from pxr import Usd, UsdGeom

    desc = DESCRIPTIONS[name]
    stage = Usd.Stage.Open(str(LUXTEST / desc["usd_path"]))
    first, last = desc["frames"]
    for frame in range(first, last + 1):
        ies = _expected(name, frame).get("inputs:shaping:ies:file") if name not in ("dome", "visibleRect") else None
        if ies and not (LUXTEST / "usd" / ies).exists():  # the luxtest profiles are not in the shared copy
            with pytest.raises(SceneError) as info:
                load_lights(stage, frame)
            assert any(": inputs:shaping:ies:file: @" in p and "cannot be resolved" in p for p in info.value.problems)
            continue
        lights = load_lights(stage, frame)
        assert len(lights) == 1, (name, frame)
        light = lights[0]
        assert light.kind == LUX_KINDS[name]
        if name in ("dome", "visibleRect"):
            assert light.texture_file and light.texture_file.endswith("dome_grid_2k.exr")
            np.testing.assert_allclose(light.radiance, 1.0)
            continue
        exp = _expected(name, frame)
        assert light.intensity == pytest.approx(exp["inputs:intensity"]), frame
        assert light.exposure == pytest.approx(exp["inputs:exposure"]), frame
        assert light.normalize == exp["inputs:normalize"], frame
        if name in ("disk", "sphere", "cylinder"):
            assert light.radius == pytest.approx(exp["inputs:radius"]), frame
        if name == "rect":
            assert light.width == pytest.approx(exp["inputs:width"]) and light.height == pytest.approx(2.0)
        if name == "distant":
            assert light.angle == pytest.approx(exp["inputs:angle"]), frame
        if "xformOp:transform" in exp:  # the light's own matrix; its parent /lights is animated too
            parent = UsdGeom.XformCache(frame).GetLocalToWorldTransform(stage.GetPrimAtPath("/lights"))
            world = np.asarray(exp["xformOp:transform"]) @ np.array(parent).reshape(4, 4)
            np.testing.assert_allclose(light.transform, world, atol=1e-9)
        # The spec's formula, recomputed from the description alone.
        scalar = exp["inputs:intensity"] * 2.0 ** exp["inputs:exposure"]
        if exp["inputs:normalize"]:
            r = exp["inputs:radius"]
            scalar /= {"rect": exp["inputs:width"] * 2.0, "disk": math.pi * r * r, "sphere": 4 * math.pi * r * r,
                       "cylinder": 2 * math.pi * r * 1.0,
                       "distant": distant_size_factor(exp["inputs:angle"])}[name]
        rgb = np.full(3, scalar)
        if exp["inputs:enableColorTemperature"]:
            t = exp["inputs:colorTemperature"]
            assert light.color_temperature == pytest.approx(min(t, 10000.0))
            rgb = rgb * blackbody_rgb(t)
            if t == 6500.0:
                np.testing.assert_allclose(light.radiance, scalar, rtol=1e-6)  # white
        else:
            assert light.color_temperature is None
        np.testing.assert_allclose(light.radiance, rgb, rtol=1e-5, err_msg=f"{name} frame {frame}")
        # Shaping: recorded when it changes the emission.
        cone = exp["inputs:shaping:cone:angle"]
        focus = exp["inputs:shaping:focus"]
        limit = 90.0 if name in ("rect", "disk") else 180.0
        cone_active = cone * (1 - exp["inputs:shaping:cone:softness"]) < limit
        focus_active = focus > 0 and exp["inputs:shaping:focusTint"] != [1.0, 1.0, 1.0]
        if name != "distant" and (cone_active or focus_active):
            assert light.shaping is not None, frame
            assert light.shaping.cone_angle == pytest.approx(min(cone, 180.0))
            assert light.shaping.cone_softness == pytest.approx(exp["inputs:shaping:cone:softness"])
            assert light.shaping.focus == pytest.approx(focus if focus_active else 0.0)
            np.testing.assert_allclose(light.shaping.focus_tint, exp["inputs:shaping:focusTint"])
        else:
            assert light.shaping is None, frame


@pytest.mark.skipif(not LUXTEST.exists(), reason="shared luxtest scenes not present")
def test_luxtest_sphere_on_floor_matches_closed_form():
    light = load_lights(LUXTEST / "usd/sphere.usda", 1)[0]  # radius 0.5 at (0, 1, 0), intensity 5
    e = lf.irradiance(light, (0, 0, 0), (0, 1, 0))
    np.testing.assert_allclose(e, math.pi * 5 * (0.5 / 1.0) ** 2, rtol=1e-6)


@pytest.mark.skipif(not LUXTEST.exists(), reason="shared luxtest scenes not present")
def test_luxtest_rect_on_floor_quadrature_vs_polygon():
    light = load_lights(LUXTEST / "usd/rect.usda", 8)[0]  # width 1.1, tilted 45 degrees, 1 m up
    for p in [(0, 0, 0), (0.5, 0, -0.5), (-1.0, 0, -1.0)]:
        q = lf.irradiance(light, p, (0, 1, 0))
        np.testing.assert_allclose(q, lf.rect_irradiance_exact(light, p, (0, 1, 0)), rtol=1e-3)


# ----------------------------------------------------------------------------- quadrature vs closed forms
def _rot(axis, degrees):
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.eye(4)
    m[i, i] = m[j, j] = c
    m[i, j], m[j, i] = s, -s
    return m


@pytest.mark.parametrize("p, n", [
    ((0.1, 0.2, -0.3), (0, 0, 1)),
    ((0.7, -0.4, -0.2), (0.3, 0.2, 0.9)),
    ((0.2, 0.1, -0.05), (1, 0, 0.1)),      # the light straddles the receiver's horizon
    ((1.5, 0.0, -0.5), (-1, 0, 0.2)),
])
def test_rect_quadrature_matches_polygon_formula(p, n):
    m = _rot(0, 30) @ _rot(1, -20)
    m[3, :3] = (0.2, -0.1, 0.05)
    light = mk("rect", m, width=1.0, height=0.5)
    # move the receiver into the light's frame
    pw = np.asarray(p) @ m[:3, :3] + m[3, :3]
    nw = np.asarray(n, dtype=float) @ m[:3, :3]
    nw /= np.linalg.norm(nw)
    exact = lf.rect_irradiance_exact(light, pw, nw)
    assert exact[0] > 0
    np.testing.assert_allclose(lf.irradiance(light, pw, nw), exact, rtol=1e-3)


def test_rect_non_uniform_scale_and_back_side():
    m = np.diag([2.0, 0.5, 3.0, 1.0])
    light = mk("rect", m, width=1.0, height=1.0)
    for p, n in [((0.3, 0.1, -0.4), (0, 0, 1)), ((-0.8, 0.2, -0.1), (0.5, 0, 1))]:
        np.testing.assert_allclose(lf.irradiance(light, p, n), lf.rect_irradiance_exact(light, p, n), rtol=1e-3)
    assert not lf.irradiance(light, (0, 0, 0.5), (0, 0, -1)).any()  # behind: rect lights are one-sided
    assert not lf.rect_irradiance_exact(light, (0, 0, 0.5), (0, 0, -1)).any()


def test_polygon_formula_against_known_values():
    # a unit-radiance square of side 2 at distance 1, centred over the point: four 1×1
    # quarters, each π·F with the parallel-rectangle corner form factor
    # F = (1/2π)[A/√(1+A²)·atan(B/√(1+A²)) + B/√(1+B²)·atan(A/√(1+B²))], A = B = 1
    sq = [(-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]
    e = lf.polygon_irradiance(sq, (0, 0, 0), (0, 0, 1))
    quarter = 0.5 * 2 * (1 / math.sqrt(2)) * math.atan(1 / math.sqrt(2))
    assert float(e) == pytest.approx(4 * quarter, rel=1e-12)
    # half a plane at a tiny distance gives π/2; an infinite plane π
    big = [(-1e6, -1e6, 1), (1e6, -1e6, 1), (1e6, 1e6, 1), (-1e6, 1e6, 1)]
    assert float(lf.polygon_irradiance(big, (0, 0, 0), (0, 0, 1))) == pytest.approx(math.pi, rel=1e-5)


@pytest.mark.parametrize("h", [0.05, 0.3, 2.0])
def test_disk_on_axis(h):
    light = mk("disk", _rot(1, 180), radius=0.4)  # flipped: emits towards +Z
    e = lf.irradiance(light, (0, 0, h), (0, 0, -1))
    np.testing.assert_allclose(e, lf.disk_irradiance_on_axis(light.radiance, 0.4, h), rtol=1e-3)
    np.testing.assert_allclose(e, math.pi * light.radiance * 0.16 / (0.16 + h * h), rtol=1e-3)


def test_disk_is_one_sided_and_approaches_a_point_source():
    light = mk("disk", radius=0.01)
    assert not lf.irradiance(light, (0, 0, 1), (0, 0, -1)).any()  # the disk emits towards -Z
    e = lf.irradiance(light, (0.3, 0, -2), (0, 0, 1))
    d2 = 0.09 + 4
    cos = 2 / math.sqrt(d2)
    np.testing.assert_allclose(e, light.radiance * math.pi * 1e-4 * cos * cos / d2, rtol=1e-3)


@pytest.mark.parametrize("p, n", [
    ((0, 0, 2.0), (0, 0, -1)),                 # facing the centre
    ((0, 0, 0.7), (0, 0, -1)),                 # close (the world radius is 0.6)
    ((0, 0, 2.0), (1, 0, -1)),                 # tilted, sphere above the horizon
    ((0, 0, 2.0), (1, 0, -0.1)),               # straddling the horizon
    ((1.0, -2.0, 0.5), (0.2, 0.9, -0.1)),
])
def test_sphere_quadrature_matches_closed_form(p, n):
    m = np.diag([1.5, 1.5, 1.5, 1.0]) @ _rot(2, 40)
    light = mk("sphere", m, radius=0.4)  # world radius 0.6
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    exact = lf.sphere_irradiance_exact(light, p, n)
    np.testing.assert_allclose(lf.irradiance(light, p, n), exact, rtol=1e-3)
    if np.allclose(np.asarray(p) / np.linalg.norm(p), -n):
        d = np.linalg.norm(p)
        np.testing.assert_allclose(exact, math.pi * light.radiance * (0.6 / d) ** 2, rtol=1e-12)


def test_ellipsoid_sphere_light_area_and_far_field():
    light = mk("sphere", np.diag([1.0, 2.0, 0.5, 1.0]), radius=0.1)
    # far away along +Z the ellipsoid shows an ellipse of semi-axes 0.1 and 0.2: I = L π ab
    p = (0, 0, 50.0)
    e = lf.irradiance(light, p, (0, 0, -1))
    np.testing.assert_allclose(e, light.radiance * math.pi * 0.1 * 0.2 / 50.0 ** 2, rtol=2e-3)
    np.testing.assert_allclose(light.point_intensity([0, 0, 1]), light.radiance * math.pi * 0.02, rtol=1e-12)


@pytest.mark.parametrize("direction", [(1, 0, 0), (0, 1, 0), (1, 1, 0.5)])
def test_point_intensity_of_a_rotated_ellipsoid_is_its_far_field(direction):
    """Regression: the projected area used A^-T w, which ignores a rotation applied after a
    non-uniform scale; it is pi |det A| |A^-1 w| (the far field of the finite ellipsoid)."""
    m = np.diag([3.0, 1.0, 0.5, 1.0]) @ _rot(2, 40)
    finite = mk("sphere", m, radius=0.01)
    point = mk("sphere", m, radius=0.01, treat_as_point=True)
    w = np.asarray(direction, float) / np.linalg.norm(direction)
    far = 20.0 * w
    np.testing.assert_allclose(lf.irradiance(point, far, -w), lf.irradiance(finite, far, -w, n=64), rtol=1e-4)


def test_cylinder_long_limit_and_one_sidedness():
    # an infinitely long cylinder: E = π L r / d for a surface parallel to the axis facing it
    light = mk("cylinder", radius=0.1, length=200.0)
    e = lf.irradiance(light, (0, 0, 1.0), (0, 0, -1))
    np.testing.assert_allclose(e, math.pi * light.radiance * 0.1, rtol=1e-3)
    rotated = mk("cylinder", _rot(2, 90), radius=0.1, length=200.0)  # axis along world Y
    np.testing.assert_allclose(lf.irradiance(rotated, (0, 0, 1.0), (0, 0, -1)), e, rtol=1e-9)
    assert not lf.irradiance(light, (0, 0, 0.05), (0, 0, -1)).any()  # inside


def test_cylinder_line_limit_far_away():
    cyl = mk("cylinder", radius=0.001, length=0.5)
    line = mk("cylinder", radius=0.001, length=0.5, treat_as_line=True)
    p, n = (0.2, 0.1, 3.0), (0, 0, -1)
    np.testing.assert_allclose(lf.irradiance(line, p, n), lf.irradiance(cyl, p, n), rtol=1e-3)


@pytest.mark.parametrize("angle", [0.53, 20.0, 120.0, 180.0, 300.0])
@pytest.mark.parametrize("n", [(0, 0, 1), (1, 0, 1), (1, 0, 0.1), (1, 0, -0.3)])
def test_distant_cap_quadrature_matches_closed_form(angle, n):
    light = mk("distant", _rot(0, -90), angle=angle)  # a rotated light; the normal is rotated with it
    nw = np.asarray(n, dtype=float) @ _rot(0, -90)[:3, :3]
    nw /= np.linalg.norm(nw)
    exact = lf.distant_irradiance_exact(light, nw)
    np.testing.assert_allclose(lf.irradiance(light, (0, 0, 0), nw), exact, rtol=1e-3, atol=1e-12)
    s = -light.axis
    if math.radians(angle) / 2 + math.acos(float(np.clip(nw @ s, -1, 1))) <= math.pi / 2:
        # fully above the horizon: π sin²θ cos α
        th = math.radians(angle) / 2
        np.testing.assert_allclose(exact, light.radiance * math.pi * math.sin(th) ** 2 * float(nw @ s), rtol=1e-12)


def test_cap_irradiance_limits():
    assert lf.cap_irradiance(1.0, math.pi / 2) == pytest.approx(math.pi)
    assert lf.cap_irradiance(0.0, math.pi / 2) == pytest.approx(math.pi / 2)
    assert lf.cap_irradiance(-1.0, math.pi / 2) == pytest.approx(0.0, abs=1e-12)
    assert lf.cap_irradiance(0.3, math.pi) == pytest.approx(math.pi)
    for c in (-0.9, -0.2, 0.0, 0.4, 0.95):  # continuity across the horizon-clipping switch
        for sigma in (0.1, 0.7, 1.4):
            s2 = math.sin(sigma) ** 2
            edge = math.sqrt(s2)
            a = lf.cap_irradiance(edge - 1e-9, sigma)
            b = lf.cap_irradiance(edge + 1e-9, sigma)
            assert a == pytest.approx(b, abs=1e-6)


def test_dome_uniform_gives_pi_l_for_any_normal():
    light = mk("dome", _rot(0, 33))
    for n in [(0, 1, 0), (0, -1, 0), (0.3, 0.4, 0.5), (1, 0, 0)]:
        np.testing.assert_allclose(lf.irradiance(light, (0, 0, 0), n), math.pi * light.radiance, rtol=1e-9)
    np.testing.assert_allclose(lf.dome_irradiance_uniform(light), math.pi * light.radiance)


def test_shaping_cone_and_focus_in_quadrature():
    # a hard 30-degree cone on a small disk: on axis unchanged, 40 degrees off axis dark
    disk = mk("disk", radius=0.01)
    cone = mk("disk", radius=0.01, shaping=Shaping(cone_angle=30.0))
    on = (0, 0, -1.0)
    off = (math.tan(math.radians(40)), 0, -1.0)
    np.testing.assert_allclose(lf.irradiance(cone, on, (0, 0, 1)), lf.irradiance(disk, on, (0, 0, 1)), rtol=1e-9)
    assert not lf.irradiance(cone, off, (0, 0, 1)).any()
    # focus 2 with a black tint: × cos² of the emission angle
    focus = mk("disk", radius=0.01, shaping=Shaping(focus=2.0))
    c = math.cos(math.radians(40))
    np.testing.assert_allclose(lf.irradiance(focus, off, (0, 0, 1)), lf.irradiance(disk, off, (0, 0, 1)) * c * c,
                               rtol=1e-3)
    # a white tint disables focus; softness 1 is a smoothstep from the axis to the cutoff
    assert np.allclose(Shaping(focus=3.0, focus_tint=(1, 1, 1)).factor(0.3), 1.0)
    soft = Shaping(cone_angle=60.0, cone_softness=1.0)
    t = 30.0 / 60.0
    np.testing.assert_allclose(soft.factor(math.cos(math.radians(30))), 1 - t * t * (3 - 2 * t))


# ----------------------------------------------------------------------------- textured lights
def _exr(path: Path, pixels: np.ndarray) -> str:
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, c, "float"))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, dtype=np.float32))
    assert buf.write(str(path)), buf.geterror()
    return str(path)


def test_textured_rect_uniform_texture_scales_the_exact_result(tmp_path):
    tex = _exr(tmp_path / "half.exr", np.full((4, 6, 3), 0.5))
    plain = mk("rect", width=1.0, height=0.8)
    textured = mk("rect", width=1.0, height=0.8, texture_file=tex)
    for p, n in [((0.1, 0.0, -0.7), (0, 0, 1)), ((0.4, -0.2, -0.3), (0.2, 0.1, 1))]:
        np.testing.assert_allclose(lf.irradiance(textured, p, n), 0.5 * lf.rect_irradiance_exact(plain, p, n),
                                   rtol=1e-3)


def test_textured_rect_orientation(tmp_path):
    # left image column bright: it sits at local +X (the schema's min corner at (+X, +Y))
    img = np.zeros((2, 2, 3))
    img[:, 0] = 1.0
    tex = _exr(tmp_path / "left.exr", img)
    light = mk("rect", radiance=(1, 1, 1), width=1.0, height=1.0, texture_file=tex)
    plus_x = mk("rect", np.array([[0.5, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0.25, 0, 0, 1]]),
                radiance=(1, 1, 1), width=1.0, height=1.0)  # the +X half as its own light
    p, n = (0.3, 0.0, -0.5), (0, 0, 1)
    np.testing.assert_allclose(lf.irradiance(light, p, n), lf.rect_irradiance_exact(plus_x, p, n), rtol=1e-3)


def test_textured_dome_uniform_and_hemispheres(tmp_path):
    uniform = _exr(tmp_path / "u.exr", np.full((8, 16, 3), 0.25))
    light = mk("dome", radiance=(2, 2, 2), texture_file=uniform, texture_format="latlong")
    np.testing.assert_allclose(lf.irradiance(light, (0, 0, 0), (0.2, 0.7, -0.3)), math.pi * 0.5, rtol=1e-4)
    # top half of the image (+Y hemisphere) at 1, bottom at 0
    img = np.zeros((8, 16, 3))
    img[:4] = 1.0
    sky = mk("dome", radiance=(1, 1, 1), texture_file=_exr(tmp_path / "sky.exr", img), texture_format="latlong")
    np.testing.assert_allclose(lf.irradiance(sky, (0, 0, 0), (0, 1, 0)), math.pi, rtol=1e-4)
    np.testing.assert_allclose(lf.irradiance(sky, (0, 0, 0), (0, -1, 0)), 0.0, atol=1e-4)
    np.testing.assert_allclose(lf.irradiance(sky, (0, 0, 0), (1, 0, 0)), math.pi / 2, rtol=1e-4)
    # the quarter column around u = 0.25 is +X
    img = np.zeros((8, 16, 3))
    img[:, 2:6] = 1.0
    east = mk("dome", radiance=(1, 1, 1), texture_file=_exr(tmp_path / "east.exr", img), texture_format="latlong")
    assert lf.irradiance(east, (0, 0, 0), (1, 0, 0))[0] > 10 * lf.irradiance(east, (0, 0, 0), (-1, 0, 0))[0]
    # DomeLight_1 with poleAxis Z: the image's top is world +Z
    zsky = mk("dome", radiance=(1, 1, 1), texture_file=sky.texture_file, texture_format="latlong", dome_pole="Z")
    np.testing.assert_allclose(lf.irradiance(zsky, (0, 0, 0), (0, 0, 1)), math.pi, rtol=1e-4)


@pytest.mark.skipif(not LUXTEST.exists(), reason="shared luxtest scenes not present")
def test_luxtest_dome_texture_is_integrated():
    light = load_lights(LUXTEST / "usd/dome.usda", 1)[0]
    up = lf.irradiance(light, (0, 0, 0), (0, 1, 0))
    img = lf.load_light_texture(light.texture_file)
    assert img.shape == (1024, 2048, 3)
    # bounded by π × the brightest texel, positive, and different from the downward side
    assert (up > 0).all() and (up <= math.pi * img.max() + 1e-9).all()
    down = lf.irradiance(light, (0, 0, 0), (0, -1, 0))
    total = up + down  # the two hemispheres together: ∫ L |cos| over the sphere
    # ∫ |cos| over the sphere of the mean-weighted texture: check against a direct numpy sum
    h, w = img.shape[:2]
    theta = (np.arange(h) + 0.5) / h * math.pi
    solid = (np.cos(np.arange(h) / h * math.pi) - np.cos((np.arange(h) + 1) / h * math.pi)) * 2 * math.pi / w
    direct = (img * (np.abs(np.cos(theta)) * solid)[:, None, None]).sum(axis=(0, 1))
    np.testing.assert_allclose(total, direct, rtol=1e-3)


def test_instanced_lights_and_point_instancer_prototypes(tmp_path):
    body = '''class Xform "Proto"
{
    def SphereLight "L"
    {
        float inputs:radius = 0.25
    }
}
def Xform "A" (
    instanceable = true
    references = </Proto>
)
{
    double3 xformOp:translate = (1, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def Xform "B" (
    instanceable = true
    references = </Proto>
)
{
    double3 xformOp:translate = (2, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
def PointInstancer "PI"
{
    rel prototypes = </PI/P>
    int[] protoIndices = [0]
    point3f[] positions = [(0, 0, 0)]
    def Xform "P"
    {
        def RectLight "R"
        {
        }
    }
}
'''
    lights = load_lights(write(tmp_path, body))
    assert sorted(l.path for l in lights) == ["/A/L", "/B/L"]
    np.testing.assert_allclose(sorted(l.position[0] for l in lights), [1, 2])
    assert any("/PI/P/R: lights inside PointInstancer prototypes are not supported" in w for w in lights.warnings)


def test_wrongly_typed_light_values_are_errors_naming_the_attribute(tmp_path):
    """Found by the fuzz corpus: a string intensity or colour raised ValueError from float()."""
    body = (prim("RectLight", "StringIntensity", 'string inputs:intensity = "bright"')
            + prim("SphereLight", "StringColor", 'string inputs:color = "red"'))
    with pytest.raises(SceneError) as info:
        load_lights(write(tmp_path, body))
    problems = info.value.problems
    assert len(problems) == 2, problems
    assert "/StringIntensity: inputs:intensity: 'bright' is not a number" in problems[0]
    assert "/StringColor: inputs:color: 'red' is not a finite RGB colour" in problems[1]


def test_an_xform_op_of_the_wrong_type_is_an_error_naming_the_light(tmp_path):
    """Found by the fuzz corpus: Tf.ErrorException out of the light's transform."""
    attrs = 'token xformOp:translate = "here"\nuniform token[] xformOpOrder = ["xformOp:translate"]'
    with pytest.raises(SceneError) as info:
        load_lights(write(tmp_path, prim("RectLight", "L", attrs)))
    assert "/L: xformOpOrder: the transform cannot be computed: " in info.value.problems[0]
