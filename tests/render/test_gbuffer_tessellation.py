"""The dynamic renderer's G-buffer through the tessellation stages, against numpy:
Phong-tessellated positions vs a ray cast of the Phong surface (written out here, with
the octahedron's analytic smooth normals), displaced positions, depth and normals vs the
analytic height field, and no tessellation pipeline where no mesh asks for it."""
from __future__ import annotations

import numpy as np
import pytest

from tests.bake.displaced_stage import displaced_stage
from tests.gpu.displaced_scenes import sinusoid_map
from tests.render import scenes
from tests.render.frames import render
from tests.render.rays import first_hit, pixel_rays

pytestmark = pytest.mark.gpu
CENTRE = np.array([0.0, 1.0, 0.0])
OCTAHEDRON = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
FACES = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]  # outward ccw


def octahedron(tessellation: str | None) -> str:
    attr = f'\n    uniform token rbvk:tessellation = "{tessellation}"' if tessellation else ""
    points = ", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in OCTAHEDRON)
    return f"""
def Mesh "Ball" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"{attr}
    point3f[] points = [{points}]
    int[] faceVertexCounts = [{", ".join(["3"] * len(FACES))}]
    int[] faceVertexIndices = [{", ".join(str(i) for f in FACES for i in f)}]
    rel material:binding = </Grey>
    double3 xformOp:translate = ({CENTRE[0]:g}, {CENTRE[1]:g}, {CENTRE[2]:g})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""


def phong_point(p: np.ndarray, n: np.ndarray, b: np.ndarray, alpha: float) -> np.ndarray:
    """Boubekeur and Alexa's Phong tessellation of one triangle p (3, 3), unit corner
    normals n (3, 3), at barycentrics b (k, 3): the linear point moved towards the
    barycentric mix of its projections onto the corners' tangent planes."""
    lin = b @ p
    proj = [lin - ((lin - p[i]) @ n[i])[:, None] * n[i] for i in range(3)]
    return (1 - alpha) * lin + alpha * sum(b[:, i:i + 1] * proj[i] for i in range(3))


def phong_mesh(alpha: float, level: int) -> tuple[np.ndarray, float]:
    """(micro-triangles of the Phong octahedron at `level`, largest deviation of the
    Phong surface from the flat faces)."""
    ij = [(i, j) for j in range(level + 1) for i in range(level + 1 - j)]
    index = {v: k for k, v in enumerate(ij)}
    bary = np.array([[level - i - j, i, j] for i, j in ij], float) / level
    tris = [(index[i, j], index[i + 1, j], index[i, j + 1]) for j in range(level) for i in range(level - j)]
    tris += [(index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]) for j in range(level)
             for i in range(level - j - 1)]
    out, deviation = [], 0.0
    for face in FACES:
        corners = OCTAHEDRON[list(face)]
        normals = corners / np.linalg.norm(corners, axis=1, keepdims=True)  # the octahedron's smooth normals
        verts = phong_point(corners, normals, bary, alpha)
        deviation = max(deviation, float(np.linalg.norm(verts - bary @ corners, axis=1).max()))
        out.append(verts[np.array(tris)])
    return np.concatenate(out) + CENTRE, deviation


def ray_distances(origins, dirs, triangles, chunk=128) -> np.ndarray:
    return np.concatenate([first_hit(origins[k:k + chunk], dirs[k:k + chunk], triangles)
                           for k in range(0, len(origins), chunk)])


def _distance_along(frame, origins, dirs):
    world = frame.position[..., :3].reshape(-1, 3).astype(np.float64) + frame.centre
    return np.einsum("ni,ni->n", world - origins, dirs), frame.position[..., 3].reshape(-1) > 0


def test_phong_tessellated_gbuffer_positions_lie_on_the_phong_surface(device, commands, tmp_path):
    """A flat octahedron marked rbvk:tessellation = "phong" is drawn as its Phong surface
    (alpha 0.75): each pixel's G-buffer point is where its ray meets the numpy Phong
    surface, within the flat micro-triangles' own error along the ray: a quadratic patch's
    interpolation error over micro-triangles 1/level the size is at most 4/3 of its
    deviation from the flat face over level^2 (the circumradius of an equilateral
    micro-triangle against its half edge), at the level the renderer chose, which keeps
    it within a pixel; the flat faces are ~0.2 m away."""
    w = h = 48
    path = scenes.write_stage(tmp_path / "phong.usda", scenes.material("Grey"), octahedron("phong"),
                              scenes.distant_light(3.0, (-90, 0, 0)), scenes.camera_down())
    [f] = render(device, commands, path, w, h)
    assert f.tess_level is not None and f.tess_level >= 2 and not f.warnings
    origins, dirs = pixel_rays(f.world_to_clip, w, h)
    fine, deviation = phong_mesh(0.75, 32)
    expected = ray_distances(origins, dirs, fine)
    flat = ray_distances(origins, dirs, np.array([OCTAHEDRON[list(t)] for t in FACES]) + CENTRE)
    got, hit = _distance_along(f, origins, dirs)
    ref_hit = np.isfinite(expected)
    edge = scenes.near_edge(ref_hit.reshape(h, w), 1).reshape(-1)
    assert np.array_equal(hit[~edge], ref_hit[~edge])
    # the reference surface's normal from its neighbouring pixels' points: grazing rays
    # (cos < 0.5) are left out, where an inward chord is met far along the ray
    world = (origins + np.where(ref_hit, expected, 0.0)[:, None] * dirs).reshape(h, w, 3)
    normal = np.cross(np.gradient(world, axis=1), np.gradient(world, axis=0)).reshape(-1, 3)
    cos = np.abs(np.einsum("ni,ni->n", dirs, normal)) / np.maximum(np.linalg.norm(normal, axis=1), 1e-30)
    inside = ref_hit & hit & ~edge & ~scenes.near_edge(ref_hit.reshape(h, w), 2).reshape(-1) & (cos > 0.5)
    assert inside.sum() > 300
    cos = cos[inside]
    chord = deviation / f.tess_level ** 2 + deviation / 32 ** 2
    error = np.abs(got[inside] - expected[inside])
    assert np.all(error <= 4 / 3 * chord / cos + 1e-4), (error.max(), chord)
    pixel = 2 * 1.0 / (np.linalg.norm(f.world_to_clip[1, :3]) * h)  # at the top corner, 1 m from the eye
    assert deviation / f.tess_level ** 2 <= pixel
    assert np.abs(flat[inside] - expected[inside]).max() > 0.1  # the test tells curved from flat


def test_displaced_gbuffer_depth_and_normals_follow_the_height_field(device, commands, tmp_path):
    """The displaced floor of tests/bake/displaced_stage (y = 0.1 h(u), h = 0.5 + 0.5
    sin(4 pi u), u = (x + 1) / 2) seen from above: each pixel ray's distance to the G-buffer
    point vs the numpy intersection of the ray with that height field (bisection), within
    the micro-triangles' chord error; normals vs the height field's gradient."""
    w = h = 48
    scale = 0.1
    path = displaced_stage(tmp_path, sinusoid_map(256, 2), scale)
    [f] = render(device, commands, path, w, h, camera="/World/Camera")
    assert f.tess_level is not None and not f.warnings
    origins, dirs = pixel_rays(f.world_to_clip, w, h)

    def height(x):
        return scale * (0.5 + 0.5 * np.sin(4 * np.pi * (x + 1) / 2))

    lo, hi = (scale - origins[:, 1]) / dirs[:, 1], -origins[:, 1] / dirs[:, 1]  # rays down: y = 0.1, then 0
    for _ in range(60):  # g(t) = y(t) - H(x(t)) decreases along these rays (|H'| |dx| < |dy|)
        mid = 0.5 * (lo + hi)
        above = origins[:, 1] + mid * dirs[:, 1] > height(origins[:, 0] + mid * dirs[:, 0])
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    expected = 0.5 * (lo + hi)
    point = origins + expected[:, None] * dirs
    inside = (np.abs(point[:, 0]) < 0.97) & (np.abs(point[:, 2]) < 0.97)
    got, hit = _distance_along(f, origins, dirs)
    assert hit[inside].all()
    pixel = 2 * 2.0 / (np.linalg.norm(f.world_to_clip[1, :3]) * h)  # at the nearest corner's distance, ~2 m
    curvature = scale * 0.5 * (2 * np.pi) ** 2
    chord = (pixel ** 2 / 8) * curvature  # a micro-edge is at most a pixel
    error = np.abs(got - expected)[inside]
    assert error.max() <= 2 * chord / np.abs(dirs[inside, 1]).min() + 2e-4, (error.max(), chord)
    flat = np.abs(-origins[:, 1] / dirs[:, 1] - expected)[inside]
    assert flat.max() > 0.09  # the flat floor would be off by up to the full height
    slope = scale * 0.5 * np.cos(4 * np.pi * (point[:, 0] + 1) / 2) * 2 * np.pi
    normal = np.stack([-slope, np.ones_like(slope), np.zeros_like(slope)], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    got_normal = f.normal[..., :3].reshape(-1, 3)
    np.testing.assert_allclose(got_normal[inside], normal[inside], atol=0.03)


def test_only_scenes_with_tessellated_meshes_build_the_tessellation_pipeline(device, commands, tmp_path):
    """The ground alone, a flat octahedron, and the displaced floor with --tessellation off
    build no tessellation pipeline; the octahedron with `phong` (or the override) does."""
    light = scenes.distant_light(3.0, (-90, 0, 0))
    plain = scenes.write_stage(tmp_path / "plain.usda", scenes.material("Grey"), scenes.ground(), light,
                               scenes.camera_down())
    flat = scenes.write_stage(tmp_path / "flat.usda", scenes.material("Grey"), octahedron(None), light,
                              scenes.camera_down())
    ball = scenes.write_stage(tmp_path / "ball.usda", scenes.material("Grey"), octahedron("phong"), light,
                              scenes.camera_down())
    assert render(device, commands, plain, 16, 16)[0].tess_level is None
    assert render(device, commands, flat, 16, 16)[0].tess_level is None
    assert render(device, commands, displaced_stage(tmp_path, sinusoid_map(16, 1), 0.1), 16, 16,
                  camera="/World/Camera", tessellation="off")[0].tess_level is None
    assert render(device, commands, ball, 16, 16, tessellation="off")[0].tess_level is None
    assert render(device, commands, ball, 16, 16)[0].tess_level is not None
    assert render(device, commands, flat, 16, 16, tessellation="phong")[0].tess_level is not None
