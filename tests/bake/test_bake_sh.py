"""`rbvk bake --sh 2 | auto` end to end: nine coefficient maps, the layer's description of
them, and the order `auto` gives each material."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.bake.test_bake_cli import STAGE, run

pytestmark = pytest.mark.gpu

NAMES = ["L00", "L1m1", "L10", "L11", "L2m2", "L2m1", "L20", "L21", "L22"]
Y00 = 0.5 / np.sqrt(np.pi)


def test_sh_2_writes_nine_rgb_maps_described_in_the_layer(tmp_path):
    """--sh 2: nine RGB EXRs in coefficient order named on the mesh, shOrder 2, and the
    basis, order, normalisation and units in customLayerData; the L2 irradiance at the
    floor's normal agrees with the irradiance map within the L2 truncation bound
    3/32 int L dw = 3/32 c00 / Y00 (plus the estimators' noise)."""
    from pxr import Usd

    from rbvk.bake.textures import read_exr

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    out = tmp_path / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.2", "--sh", "2"])
    assert result.exit_code == 0, result.output
    stage = Usd.Stage.Open(str(out))
    floor = stage.GetPrimAtPath("/World/floor")
    assert floor.GetAttribute("rbvk:lightmap:shOrder").Get() == 2
    files = [floor.GetAttribute(f"rbvk:lightmap:sh:{n}").Get().resolvedPath for n in NAMES]
    assert all(files) and len(set(files)) == 9
    assert sorted(p.name for p in (tmp_path / "textures").glob("*.sh.*.exr")) == sorted(
        f"scene.sh.{n}.exr" for n in NAMES)
    maps = [read_exr(f) for f in files]
    assert all(m.shape[2] == 3 for m in maps)
    data = stage.GetRootLayer().customLayerData["rbvk:bake"]
    assert data["shOrder"] == 2 and data["shCoefficients"].split() == NAMES
    assert "Y22 = 0.546274 (x^2 - y^2)" in data["shBasis"] and "Sloan order" in data["shBasis"]
    assert "A_2 = pi / 4" in data["shNormalisation"] and "W m^-2" in data["shUnits"]
    assert data["shOrderRule"] == "--sh 2: every mesh"

    irr = read_exr(out.parent / "textures" / "scene.irradiance.exr")
    covered = irr[..., 3] > 0.5
    c = np.stack([m[..., 0] for m in maps], axis=-1)[covered]  # (texels, 9) red
    y_up = np.array([Y00, 0.488603, 0, 0, 0, 0, -0.315392, 0, -0.546274])  # Y_k(0, 1, 0)
    a = np.array([np.pi] + [2 * np.pi / 3] * 3 + [np.pi / 4] * 5)
    e_l2 = c @ (a * y_up)
    bound = 3 / 32 * c[:, 0] / Y00
    e = irr[..., 0][covered]
    lit = e > 0.05 * e.max()
    assert np.all(np.abs(e_l2 - e)[lit] <= bound[lit] + 0.02 * e[lit])
    # straight under the small light (18 degrees half-angle), L2 overshoots as for a sun
    # facing the surface, whose L2 kernel gives 17/16 of the exact irradiance
    centre = np.argmax(e)
    assert 1.0 < e_l2[centre] / e[centre] < 17 / 16 + 0.01


NORMAL_MAPPED = """
    def Mesh "%(name)s" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [%(points)s]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/%(name)s>
    }
"""

LOOK = """
        def Material "%(name)s"
        {
            token outputs:surface.connect = </World/Looks/%(name)s/surface.outputs:surface>
            def Shader "surface"
            {
                uniform token info:id = "UsdPreviewSurface"
                float inputs:roughness = %(roughness)s
%(normal)s                token outputs:surface
            }
            def Shader "st"
            {
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }
            def Shader "bumps"
            {
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./normal.exr@
                token inputs:sourceColorSpace = "raw"
                float2 inputs:st.connect = </World/Looks/%(name)s/st.outputs:result>
                float3 outputs:rgb
            }
        }
"""


def test_sh_auto_picks_the_order_per_material(tmp_path):
    """--sh auto: a smooth normal-mapped material gets L2 (nine maps), a rough one L1
    (four), one without a normal map L0 (none); the atlas holds L2 and the layer states
    the rule; the passes project each texel onto its own mesh's coefficients only (the
    rest stay zero; an L0 mesh's texels get none)."""
    from pxr import Usd, UsdGeom

    from rbvk.bake.sh_maps import L1_MIN_ROUGHNESS
    from rbvk.bake.textures import read_exr, write_exr

    write_exr(tmp_path / "normal.exr", np.broadcast_to([0.0, 0.0, 1.0], (4, 4, 3)), {})
    normal = "                normal3f inputs:normal.connect = </World/Looks/%s/bumps.outputs:rgb>\n"
    meshes = {"smooth": ("(-2, 0, -2), (-2, 0, 0), (0, 0, 0), (0, 0, -2)", 0.3, True),
              "rough": ("(0, 0, -2), (0, 0, 0), (2, 0, 0), (2, 0, -2)", 0.95, True),
              "plain": ("(-2, 0, 0), (-2, 0, 2), (2, 0, 2), (2, 0, 0)", 0.3, False)}
    assert 0.3 < L1_MIN_ROUGHNESS <= 0.95
    prims = "".join(NORMAL_MAPPED % {"name": n, "points": p} for n, (p, _, _) in meshes.items())
    looks = "".join(LOOK % {"name": n, "roughness": r, "normal": normal % n if nm else ""}
                    for n, (_, r, nm) in meshes.items())
    text = STAGE.split('    def Mesh "floor"')[0] + prims + '    def Scope "Looks"\n    {\n' + looks + "    }\n"
    text += STAGE[STAGE.index('    def Camera "cam"'):]
    src = tmp_path / "scene.usda"
    src.write_text(text)
    out = tmp_path / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.25"])
    assert result.exit_code == 0, result.output
    stage = Usd.Stage.Open(str(out))
    for name, order, count in (("smooth", 2, 9), ("rough", 1, 4), ("plain", None, 0)):
        prim = stage.GetPrimAtPath(f"/World/{name}")
        assert prim.GetAttribute("rbvk:lightmap:shOrder").Get() == order, name
        have = [n for n in NAMES if prim.GetAttribute(f"rbvk:lightmap:sh:{n}")]
        assert have == NAMES[:count], (name, have)
    data = stage.GetRootLayer().customLayerData["rbvk:bake"]
    assert data["shOrder"] == 2 and data["shOrderRule"].startswith("--sh auto, per material")
    assert len(list((tmp_path / "textures").glob("*.sh.*.exr"))) == 9

    maps = np.stack([read_exr(tmp_path / "textures" / f"scene.sh.{n}.exr")[..., 0] for n in NAMES], axis=-1)
    irr = read_exr(tmp_path / "textures" / "scene.irradiance.exr")
    h, w = irr.shape[:2]
    for name, order in (("smooth", 2), ("rough", 1), ("plain", 0)):
        st1 = np.asarray(UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(f"/World/{name}")).GetPrimvar("st1").Get())
        centre = st1.mean(axis=0)  # the quad's centre texel (one chart a quad)
        c = maps[int((1 - centre[1]) * h), int(centre[0] * w)]
        n = (order + 1) ** 2 if order else 0
        assert np.all(c[n:] == 0), (name, c)
        assert np.all(c[:n] != 0) or n == 0, (name, c)  # lit from above: every used coefficient set


def test_sh_2_in_sectors_each_mesh_names_its_sectors_maps_and_renders(bake_device, tmp_path):
    """A vast-scene bake (sectors) with --sh 2: every mesh names the nine maps of its own
    sector's texture set, and `rbvk render` places each sector's SH maps under its
    meshes: the SH render agrees with the render of the irradiance maps (an --sh 0 bake
    of the same seed: the same irradiance) within the L2 truncation error, where maps
    of the wrong sector would light the corridor's far end from its near end."""
    from pxr import Usd

    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked
    from tests.bake.test_sectors import corridor_stage

    device, commands = bake_device
    src = tmp_path / "corridor.usda"
    corridor_stage(src)
    kw = dict(texel_size=0.25, target_error=0.05, bounces=1, seed=3, max_texels=1200)
    sh = bake_stage(src, BakeOptions(output=tmp_path / "sh" / "corridor.baked.usda", sh="2", **kw))
    l0 = bake_stage(src, BakeOptions(output=tmp_path / "l0" / "corridor.baked.usda", sh="0", **kw))
    assert sh.sectors >= 2
    stage = Usd.Stage.Open(str(sh.output))
    for prim in stage.Traverse():
        if not prim.GetAttribute("rbvk:lightmap:file"):
            continue
        sector = Path(prim.GetAttribute("rbvk:lightmap:file").Get().path).name.split(".")[1]  # s0, s1, ...
        assert prim.GetAttribute("rbvk:lightmap:shOrder").Get() == 2
        for name in NAMES:
            assert prim.GetAttribute(f"rbvk:lightmap:sh:{name}").Get().path.endswith(f".{sector}.sh.{name}.exr")
    images = [render_baked(device, commands, s.output, "/Camera", 64, 64)[..., :3] for s in (sh, l0)]
    covered = images[1].sum(axis=2) > 0
    assert covered.mean() > 0.9
    a, b = images[0][covered], images[1][covered]
    rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2))
    assert 0 < rel < 0.1, rel
    far_end = images[0][24:40, 24:40].mean() / images[1][24:40, 24:40].mean()
    assert abs(far_end - 1) < 0.1, far_end
