"""`rbvk render` reads a baked SH light map at the normal-mapped shading normal
(glsl/passes/render_lightmap.frag, rbvk.bake.texel_materials.tangent_frames): a plane
whose normal map tilts it 30 degrees towards a sun, baked at L2, renders what numpy reads
from the same SH maps at the tilted normal, about 1 / cos 30 degrees brighter than the
plane without the map; a green-flipped encoding with the spec's signed scale and bias
renders the same."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rbvk.bake.sh_maps import irradiance
from rbvk.bake.texel_materials import tangent_frames
from tests.render import scenes
from tests.usd.test_materials import image

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"
TILT = np.radians(30.0)
TOWARDS_SUN = np.array([0.0, np.cos(TILT), np.sin(TILT)])  # the sun of rotateXYZ (-60, 0, 0)


def test_tangent_frames_follow_s_and_t():
    """s along +x and t along +z on a +y-facing triangle: T = +x, and the bitangent
    w N x T = +z needs w = -1."""
    tri = np.array([[[-1.0, 0, -1], [-1, 0, 1], [1, 0, 1]]])
    st = (tri[..., [0, 2]] + 1) / 2
    np.testing.assert_allclose(tangent_frames(tri, st), [[1.0, 0.0, 0.0, -1.0]], atol=1e-12)
    flipped = st.copy()
    flipped[..., 1] = 1 - flipped[..., 1]  # t along -z: right-handed
    np.testing.assert_allclose(tangent_frames(tri, flipped), [[1.0, 0.0, 0.0, 1.0]], atol=1e-12)


def plane_stage(path: Path, normal_map: str | None, scale="(2, 2, 2, 1)", bias="(-1, -1, -1, 0)") -> None:
    normal = ""
    nodes = ""
    if normal_map:
        normal = "        normal3f inputs:normal.connect = </Looks/M/N.outputs:rgb>\n"
        nodes = f"""    def Shader "N"
    {{
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @{normal_map}@
        token inputs:sourceColorSpace = "raw"
        float4 inputs:scale = {scale}
        float4 inputs:bias = {bias}
        float2 inputs:st.connect = </Looks/M/Reader.outputs:result>
        float3 outputs:rgb
    }}
    def Shader "Reader"
    {{
        uniform token info:id = "UsdPrimvarReader_float2"
        string inputs:varname = "st"
        float2 outputs:result
    }}
"""
    mesh = """
def Mesh "Plane" (prepend apiSchemas = ["MaterialBindingAPI"])
{
    uniform token subdivisionScheme = "none"
    point3f[] points = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    texCoord2f[] primvars:st = [(0, 0), (0, 1), (1, 1), (1, 0)] (interpolation = "vertex")
    rel material:binding = </Looks/M>
}
"""
    material = f"""
def Scope "Looks"
{{
def Material "M"
{{
    token outputs:surface.connect = </Looks/M/Surface.outputs:surface>
    def Shader "Surface"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
        float inputs:roughness = 0.2
{normal}        token outputs:surface
    }}
{nodes}}}
}}
"""
    scenes.write_stage(path, material, mesh, scenes.distant_light(3.0, (-60.0, 0, 0)), scenes.camera_down(3.0))


def run(folder: Path, *args: str) -> None:
    r = subprocess.run([sys.executable, str(ENTRY), *args], cwd=folder, env={**os.environ, "RBVK_VALIDATION": "1"},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "Traceback" not in r.stderr and "rbvk.validation" not in r.stderr, r.stderr[-3000:]
    assert "8-bit normal map" not in r.stderr, r.stderr[-2000:]


def bake_and_render(folder: Path, name: str) -> tuple[np.ndarray, Path]:
    run(folder, "bake", f"{name}.usda", "-o", f"{name}/b.usda", "--sh", "2", "--texel-size", "0.25",
        "--bundle-res", "64", "--directions", "64", "--target-error", "0.2", "--error-camera", "none")
    run(folder, "render", f"{name}/b.usda", "--width", "32", "--height", "32", "--samples", "1", "-o", f"{name}.exr")
    from rbvk.bake.textures import read_exr

    return read_exr(folder / f"{name}.exr")[12:20, 12:20, :3].reshape(-1, 3), folder / name


@pytest.mark.gpu
def test_a_normal_map_turns_the_sh_light_map_towards_the_sun(tmp_path):
    from rbvk.bake.sh_maps import SH_NAMES
    from rbvk.bake.textures import read_exr

    tilted = np.array([0.0, np.sin(TILT), np.cos(TILT)])  # tangent space: towards +t (+z), 30 degrees
    image(tmp_path / "n.png", np.broadcast_to((tilted + 1) / 2, (4, 4, 3)), "uint8")
    flipped = (tilted + 1) / 2 * [1, -1, 1] + [0, 1, 0]  # green stored as 1 - g
    image(tmp_path / "n_flip.png", np.broadcast_to(flipped, (4, 4, 3)), "uint8")
    plane_stage(tmp_path / "mapped.usda", "./n.png")
    plane_stage(tmp_path / "flip.usda", "./n_flip.png", "(2, -2, 2, 2)", "(-1, 1, -1, -1)")
    plane_stage(tmp_path / "flat.usda", None)
    mapped, folder = bake_and_render(tmp_path, "mapped")
    flip, _ = bake_and_render(tmp_path, "flip")
    flat, _ = bake_and_render(tmp_path, "flat")
    # numpy's reading of the bake's own SH maps (uniform over the plane) at the tilted normal
    maps = np.stack([read_exr(folder / "textures" / f"b.sh.{n}.exr")[..., :3] for n in SH_NAMES])
    covered = np.abs(maps).sum(axis=(0, 3)) > 0
    c = maps[:, covered].mean(axis=1)  # (9, 3)
    want = 0.5 / np.pi * irradiance(c[None], TOWARDS_SUN[None])[0]
    np.testing.assert_allclose(mapped.mean(axis=0), want, rtol=0.02)
    np.testing.assert_allclose(flip.mean(axis=0), mapped.mean(axis=0), rtol=0.01)
    ratio = mapped.mean() / flat.mean()
    assert abs(ratio * np.cos(TILT) - 1) < 0.1, ratio  # E_sun cos 0 against E_sun cos 30 degrees, within L2's error
