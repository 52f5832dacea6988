"""`rbvk render` of meshes the bake did not bake, lit by its light probes
(rbvk.render.probe_lighting): the probe field's interpolation against numpy, and a
render of a cube added after the bake inside a furnace room, whose radiance must be
albedo times the room's."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rbvk.bake.sh_maps import COSINE_LOBE, sh_basis
from rbvk.render.probe_lighting import ProbeField, _filled
from tests.render import scenes

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"


def test_the_field_interpolates_a_linear_field_exactly_and_fills_dropped_cells():
    """c00 linear in position: trilinear interpolation gives it back between the probes,
    the outer cells' value beyond them; a dropped cell takes its neighbours' mean."""
    dims = (4, 3, 2)
    origin, spacing = np.array([1.0, -1.0, 0.5]), 0.5
    centres = origin + np.stack(np.meshgrid(*[np.arange(n) for n in dims], indexing="ij"), -1) * spacing
    sh = np.zeros(dims + (9, 3))
    sh[..., 0, :] = (2.0 + centres @ [1.0, 0.5, -0.25])[..., None]
    field = ProbeField(sh, origin, spacing)
    rng = np.random.default_rng(3)
    points = origin + rng.uniform(0, 1, (50, 3)) * (np.array(dims) - 1) * spacing
    up = np.broadcast_to([0.0, 0.0, 1.0], points.shape)
    want = COSINE_LOBE[0] * sh_basis(up)[:, :1] * (2.0 + points @ [1.0, 0.5, -0.25])[:, None]
    np.testing.assert_allclose(field.irradiance(points, up), want * np.ones(3), rtol=1e-9)
    far = field.irradiance(origin[None] - 10.0, up[:1])  # clamped to cell (0, 0, 0)
    np.testing.assert_allclose(far, field.irradiance(origin[None], up[:1]))
    known = np.ones(dims, bool)
    known[1, 1, 0] = False
    filled = _filled(np.where(known[..., None, None], sh, 0.0), known)
    neighbours = [sh[0, 1, 0], sh[2, 1, 0], sh[1, 0, 0], sh[1, 2, 0], sh[1, 1, 1]]
    np.testing.assert_allclose(filled[1, 1, 0], np.mean(neighbours, axis=0))


def _quads(quads) -> str:
    pts = [p for q in quads for p in q]
    return (f"point3f[] points = [{', '.join(f'({x:g}, {y:g}, {z:g})' for x, y, z in pts)}]\n"
            f"        int[] faceVertexCounts = [{', '.join('4' for _ in quads)}]\n"
            f"        int[] faceVertexIndices = [{', '.join(str(i) for i in range(len(pts)))}]")


def _box(h: float, inward: bool):
    """The six quads of the cube [-h, h]^3, counter-clockwise seen from outside (inside if `inward`)."""
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, v = [(axis + 1) % 3, (axis + 2) % 3]
            corners = []
            for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = sign * h, a * h, b * h
                corners.append(p)
            if (sign < 0) != inward:
                corners = corners[::-1]
            faces.append(corners)
    return faces


def room_stage(path: Path) -> None:
    """A closed 4 m room (inward faces, albedo 0.5, emission 0.5) and a camera in it."""
    mesh = f"""
def Mesh "Room" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"
    {_quads(_box(2.0, inward=True))}
    rel material:binding = </Glow>
}}
"""
    scenes.write_stage(path, scenes.material("Glow", (0.5,) * 3, (0.5,) * 3), mesh,
                       scenes.camera((0, 0, 1.8), (0, 0, 0), aperture=(20.955, 20.955)))


def added_stage(path: Path, baked: str) -> None:
    """A layer over the bake `baked` that adds a 0.6 m cube (no material: albedo 0.18)."""
    path.write_text(f"""#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
    subLayers = [@{baked}@]
)
def Mesh "Moving"
{{
    uniform token subdivisionScheme = "none"
    {_quads(_box(0.3, inward=False))}
}}
""")


def run(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RBVK_VALIDATION": "1"}
    r = subprocess.run([sys.executable, str(ENTRY), *args], cwd=folder, env=env, capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0 and "Traceback" not in r.stderr and "rbvk.validation" not in r.stderr, r.stderr[-3000:]
    return r


@pytest.mark.gpu
def test_a_cube_added_after_the_bake_is_lit_by_the_probes(tmp_path):
    """A closed room (albedo 0.5, emission 0.5: radiance 1 everywhere, the furnace) baked
    with probes, then a grey cube (UsdPreviewSurface's fallback albedo 0.18) added in a
    layer over the bake: its faces render at albedo x the walls' radiance, E = pi L from
    the probes, within 3 %; without probes it is an error naming the mesh."""
    from rbvk.bake.textures import read_exr

    room_stage(tmp_path / "room.usda")
    added_stage(tmp_path / "added.usda", "./out/room.baked.usda")
    run(tmp_path, "bake", "room.usda", "-o", "out/room.baked.usda", "--texel-size", "0.25", "--bundle-res", "64",
        "--directions", "256", "--target-error", "0.05", "--error-camera", "none", "--probes", "1")
    run(tmp_path, "render", "added.usda", "--camera", "/Camera", "--width", "64", "--height", "64",
        "--samples", "4", "-o", "added.exr")
    image = read_exr(tmp_path / "added.exr")[..., :3]
    walls = np.concatenate([image[:6, :6].reshape(-1, 3), image[-6:, -6:].reshape(-1, 3)])
    cube = image[26:38, 26:38].reshape(-1, 3)
    assert abs(walls.mean() - 1.0) < 0.05, walls.mean()
    np.testing.assert_allclose(cube.mean(axis=0), 0.18 * walls.mean(), rtol=0.03)

    added_stage(tmp_path / "plain.usda", "./plain/room.baked.usda")
    run(tmp_path, "bake", "room.usda", "-o", "plain/room.baked.usda", "--texel-size", "0.25", "--bundle-res", "64",
        "--directions", "64", "--target-error", "0.2", "--error-camera", "none")
    env = {**os.environ, "RBVK_VALIDATION": "1"}
    r = subprocess.run([sys.executable, str(ENTRY), "render", "plain.usda", "--camera", "/Camera", "--width",
                        "16", "--height", "16", "-o", "plain.exr"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 1 and "/Moving" in r.stderr and "--probes" in r.stderr, r.stderr[-2000:]
