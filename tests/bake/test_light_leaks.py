"""Light leaks (texels inside or behind geometry) and the remaining hard cases of the
bake, each against an analytic or numpy answer: a box standing on a floor, a wall
through another wall, a sun at grazing incidence, coplanar faces, sub-texel triangles."""
from __future__ import annotations

import numpy as np
import pytest

from tests.bake.test_bake_hard_cases import box
from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu


def lookup(image: np.ndarray, atlas, triangles: np.ndarray, tri: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Bilinear lookups (as the renderer's linear sampler, clamped at the edge) of the
    atlas `image` (H, W, C) at world `points` (n, 3) on triangles `tri` (n,)."""
    a, b, c = (triangles[tri, k] for k in range(3))
    e0, e1, ep = b - a, c - a, points - a
    d00, d01, d11 = (np.einsum("ij,ij->i", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    d20, d21 = np.einsum("ij,ij->i", ep, e0), np.einsum("ij,ij->i", ep, e1)
    den = d00 * d11 - d01 * d01
    w1, w2 = (d11 * d20 - d01 * d21) / den, (d00 * d21 - d01 * d20) / den
    uv = (1 - w1 - w2)[:, None] * atlas.uvs[tri, 0] + w1[:, None] * atlas.uvs[tri, 1] + w2[:, None] * atlas.uvs[tri, 2]
    x, y = uv[:, 0] * atlas.width - 0.5, uv[:, 1] * atlas.height - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]

    def at(yy, xx):
        return image[np.clip(yy, 0, atlas.height - 1), np.clip(xx, 0, atlas.width - 1)]

    return ((1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1))
            + fy * ((1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1)))


def containing_triangle(points: np.ndarray, triangles: np.ndarray, candidates, axes=(0, 2)) -> np.ndarray:
    """Index among `candidates` (triangles of one plane) of the triangle containing each
    point, tested in the plane's two coordinate `axes`."""
    axes = list(axes)
    out = np.full(len(points), -1)
    for t in candidates:
        a, b, c = triangles[t][:, axes]
        v0, v1, vp = b - a, c - a, points[:, axes] - a
        den = v0[0] * v1[1] - v0[1] * v1[0]
        w1 = (vp[:, 0] * v1[1] - vp[:, 1] * v1[0]) / den
        w2 = (v0[0] * vp[:, 1] - v0[1] * vp[:, 0]) / den
        out[(out < 0) & (w1 >= -1e-9) & (w2 >= -1e-9) & (w1 + w2 <= 1 + 1e-9)] = t
    assert np.all(out >= 0)
    return out


def ring_points(half: float, offset: float, n: int, rng) -> np.ndarray:
    """n floor points (y = 0) at `offset` outside the square footprint |x|, |z| <= half,
    along its four sides (away from the corners)."""
    side = rng.integers(0, 4, n)
    along = rng.uniform(-0.8 * half, 0.8 * half, n)
    out = half + offset
    xz = np.select([side[:, None] == k for k in range(4)],
                   [np.stack([np.full(n, out), along], 1), np.stack([np.full(n, -out), along], 1),
                    np.stack([along, np.full(n, out)], 1), np.stack([along, np.full(n, -out)], 1)])
    return np.stack([xz[:, 0], np.zeros(n), xz[:, 1]], axis=1)


def baked_lookup(result, atlas):
    """The irradiance texture as the bake writes it (gutters dilated)."""
    from rbvk.bake.textures import with_gutter

    return with_gutter(result.irradiance, atlas.covered)


def test_box_on_a_floor_under_the_sun_does_not_darken_the_floor_beside_it(bake_device):
    """A closed 0.5 m box stands on a floor under a sun straight overhead: the box's
    shadow is exactly its footprint, so every visible floor point has E = E_sun. The
    texels under the footprint are found enclosed (never lit, never averaged in):
    lookups a quarter texel outside the footprint get E_sun."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    cube = box([-0.25, 0, -0.25], [0.25, 0.5, 0.25], inward=False)
    tris = np.concatenate([floor, cube])
    texel = 0.05
    atlas = build_atlas(tris, np.array([0, 0] + [1] * 12), texel_size=texel)
    sun = DistantSource(np.array([0.0, 1.0, 0.0]), np.array([3.0, 3.0, 3.0]), angle_deg=0.0)
    r = bake_of(device, commands, tris, np.zeros((len(tris), 3)), np.zeros((len(tris), 3)), atlas, directions=2,
             bounces=0, resolution=256, distant=(sun,))
    image = baked_lookup(r, atlas)
    rng = np.random.default_rng(1)
    pts = ring_points(0.25, 0.25 * texel, 200, rng)
    got = lookup(image, atlas, tris, containing_triangle(pts, tris, (0, 1)), pts)[:, 0]
    np.testing.assert_allclose(got, 3.0, rtol=0.02)


def dome_irradiance_numpy(points: np.ndarray, normal: np.ndarray, triangles: np.ndarray, radiance: float,
                          rays: int, rng) -> np.ndarray:
    """Irradiance from a uniform dome of `radiance` at `points` with unit `normal`, by
    cosine-weighted ray casting against `triangles` (exact hits): pi L times the
    unblocked fraction."""
    from rbvk.bake.texel_validity import ray_first_hits
    from rbvk.bundle.frame import basis_for_direction

    u, v = basis_for_direction(normal)
    out = np.zeros(len(points))
    for i, p in enumerate(points):
        r, phi = np.sqrt(rng.uniform(size=rays)), rng.uniform(0, 2 * np.pi, rays)
        dirs = (r * np.cos(phi))[:, None] * u + (r * np.sin(phi))[:, None] * v + np.sqrt(1 - r * r)[:, None] * normal
        t, _ = ray_first_hits(np.broadcast_to(p + 1e-9 * normal, dirs.shape), dirs, triangles)
        out[i] = np.pi * radiance * np.mean(~np.isfinite(t))
    return out


def test_box_on_a_floor_under_a_dome_matches_ray_casting_beside_it(bake_device):
    """The same box under a uniform dome (no sun): floor lookups half a texel outside the
    footprint match the irradiance numpy ray casting gives at those points (the box
    occludes part of their sky), instead of blending in the dark texels under the box."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    cube = box([-0.25, 0, -0.25], [0.25, 0.5, 0.25], inward=False)
    tris = np.concatenate([floor, cube])
    texel, dome = 0.05, 0.8
    atlas = build_atlas(tris, np.array([0, 0] + [1] * 12), texel_size=texel)
    r = bake_of(device, commands, tris, np.zeros((len(tris), 3)), np.zeros((len(tris), 3)), atlas, directions=512,
             bounces=1, resolution=256, dome_radiance=(dome,) * 3, target_error=None)
    image = baked_lookup(r, atlas)
    rng = np.random.default_rng(2)
    pts = ring_points(0.25, 0.5 * texel, 40, rng)
    got = lookup(image, atlas, tris, containing_triangle(pts, tris, (0, 1)), pts)[:, 0]
    want = dome_irradiance_numpy(pts, np.array([0.0, 1.0, 0.0]), tris, dome, 8000, rng)
    assert 0.5 * np.pi * dome < want.mean() < 0.7 * np.pi * dome  # the box takes a real part of the sky
    assert abs(got.mean() / want.mean() - 1) < 0.03, (got.mean(), want.mean())
    np.testing.assert_allclose(got, want, rtol=0.08)


@pytest.mark.parametrize("thickness", [0.02, 0.1])
def test_a_wall_through_another_wall_lets_no_light_through(bake_device, thickness):
    """Wall A (a 10 cm slab) runs through wall B (a slab of `thickness`, 2 cm: thinner
    than a 5 cm texel, or 10 cm); a sun lights only the far side of B (x > 0), and one
    bounce off everything (albedo 0.5). No light path reaches A's near side (B shadows
    it and blocks every bounce), so its irradiance and every lookup on it up to the wall
    must be 0, while the far side gets at least the sun's E cos = 1 W m^-2. Texels of A
    that straddle or sit inside B would otherwise carry the far side's light."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    a = box([-0.5, 0, -0.05], [0.5, 0.6, 0.05], inward=False)
    b = box([-thickness / 2, 0, -0.6], [thickness / 2, 1.2, 0.6], inward=False)
    tris = np.concatenate([a, b])
    texel = 0.05
    atlas = build_atlas(tris, np.repeat([0, 1], 12), texel_size=texel)
    to_light = np.array([1.0, 1.0, 0.5]) / 1.5
    sun = DistantSource(to_light, np.array([3.0] * 3), angle_deg=0.0)
    r = bake_of(device, commands, tris, np.full((len(tris), 3), 0.5), np.zeros((len(tris), 3)), atlas,
             directions=64, bounces=1, resolution=256, distant=(sun,), target_error=None)
    # texels of A wholly on the near side
    centre = atlas.texel_triangle >= 0
    near_side = centre & (atlas.texel_triangle < 12)
    xs = tris[np.maximum(atlas.texel_triangle, 0)][..., 0].max(axis=-1)
    assert np.all(r.irradiance[near_side & (xs < -thickness / 2)] == 0)
    image = baked_lookup(r, atlas)
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    side = np.flatnonzero((normals[:12, 2] > 0))  # A's +z face, lit by the sun on the far side
    rng = np.random.default_rng(4)
    for gap in (0.0, 0.25, 0.5, 1.0, 2.0):  # texels from B's near face
        pts = np.stack([np.full(100, -thickness / 2 - gap * texel - 1e-4), rng.uniform(0.05, 0.55, 100),
                        np.full(100, 0.05)], axis=1)
        got = lookup(image, atlas, tris, containing_triangle(pts, tris, side, (0, 1)), pts)
        assert np.all(got == 0), (gap, got.max())
    pts = np.stack([rng.uniform(thickness / 2 + 2 * texel, 0.45, 100), rng.uniform(0.05, 0.55, 100),
                    np.full(100, 0.05)], axis=1)
    far = lookup(image, atlas, tris, containing_triangle(pts, tris, side, (0, 1)), pts)
    assert far.min() > 0.98 * 3.0 * to_light[2], far.min()


def grid(corner, e0, e1, n: int) -> np.ndarray:
    """The parallelogram corner + [0,1] e0 + [0,1] e1 as n x n quads (2 n^2 triangles,
    normal e0 x e1)."""
    e0, e1 = np.asarray(e0, float) / n, np.asarray(e1, float) / n
    return np.concatenate([quad(np.asarray(corner, float) + i * e0 + j * e1, e0, e1)
                           for i in range(n) for j in range(n)])


def test_sun_at_grazing_incidence_gives_cosine_irradiance(bake_device):
    """A sun 89 degrees from a plane's normal: E = E_sun cos(89 deg) = 0.0524 W m^-2
    for E_sun = 3, within 0.5 % (the shadow test must not let the plane shadow itself)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.1)
    theta = np.radians(89.0)
    sun = DistantSource(np.array([np.sin(theta), np.cos(theta), 0.0]), np.array([3.0] * 3), angle_deg=0.0)
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=2, bounces=0,
             resolution=128, distant=(sun,))
    E = r.irradiance[atlas.covered]
    np.testing.assert_allclose(E, 3.0 * np.cos(theta), rtol=0.005)


def test_coplanar_faces_both_get_the_plane_answer(bake_device):
    """Two coincident 2 x 2 m quads (opposite diagonals, albedo 0.2 and 0.8) under a
    uniform dome and a sun 30 degrees off the normal: z-fighting must neither shadow one
    by the other nor make NaNs; both get E = pi L + E_sun cos(30 deg)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    a = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    c = np.array([[-1, 0, -1], [-1, 0, 1], [1, 0, -1], [-1, 0, 1], [1, 0, 1], [1, 0, -1]], float).reshape(2, 3, 3)
    assert np.all(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])[:, 1] > 0)  # normal +y, other diagonal
    tris = np.concatenate([a, c])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.125)
    albedo = np.array([[0.2] * 3] * 2 + [[0.8] * 3] * 2)
    theta, dome = np.radians(30.0), 0.5
    sun = DistantSource(np.array([np.sin(theta), np.cos(theta), 0.0]), np.array([2.0] * 3), angle_deg=0.0)
    r = bake_of(device, commands, tris, albedo, np.zeros((4, 3)), atlas, directions=256, bounces=2, resolution=64,
             dome_radiance=(dome,) * 3, distant=(sun,), target_error=None)
    assert np.all(np.isfinite(r.irradiance)) and np.all(np.isfinite(r.radiance))
    expected = np.pi * dome + 2.0 * np.cos(theta)
    for quad_tris in ((0, 1), (2, 3)):
        E = r.irradiance[np.isin(atlas.texel_triangle, quad_tris)][:, 0]
        assert abs(E.mean() / expected - 1) < 0.01, (quad_tris, E.mean(), expected)
        np.testing.assert_allclose(E, expected, rtol=0.05)


def test_sub_texel_triangles_keep_irradiance_and_energy(bake_device):
    """Triangles smaller than a texel: a plane of 3200 triangles (5 cm quads, 25 cm
    texels) under a uniform dome gets pi L; a closed furnace cube whose faces are 16 x 16
    quads (half a texel each), albedo 0.5 and emission 0.5, reaches the geometric series
    0.5 sum_k 0.5^k after 3 bounces (energy is conserved across triangles in a texel)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    plane = grid([-1, 0, -1], [0, 0, 2], [2, 0, 0], 40)
    atlas = build_atlas(plane, np.zeros(len(plane), int), texel_size=0.25)
    dome = 0.8
    r = bake_of(device, commands, plane, np.zeros((len(plane), 3)), np.zeros((len(plane), 3)), atlas, directions=128,
             bounces=1, resolution=64, dome_radiance=(dome,) * 3, target_error=None)
    E = r.irradiance[atlas.covered][:, 0]
    assert abs(E.mean() / (np.pi * dome) - 1) < 0.01, E.mean()

    s, n = 1.0, 16
    faces = [grid([0, 0, 0], [s, 0, 0], [0, s, 0], n), grid([0, 0, s], [0, s, 0], [s, 0, 0], n),
             grid([0, 0, 0], [0, s, 0], [0, 0, s], n), grid([s, 0, 0], [0, 0, s], [0, s, 0], n),
             grid([0, 0, 0], [0, 0, s], [s, 0, 0], n), grid([0, s, 0], [s, 0, 0], [0, 0, s], n)]
    cube = np.concatenate(faces)
    normals = np.cross(cube[:, 1] - cube[:, 0], cube[:, 2] - cube[:, 0])
    assert np.all(np.einsum("ij,ij->i", normals, 0.5 - cube[:, 0]) > 0), "normals must point inside"
    atlas = build_atlas(cube, np.repeat(np.arange(6), 2 * n * n), texel_size=0.125)
    r = bake_of(device, commands, cube, np.full((len(cube), 3), 0.5), np.full((len(cube), 3), 0.5), atlas,
             directions=128, bounces=3, resolution=96, target_error=None)
    expected = 0.5 * sum(0.5 ** k for k in range(4))
    L = r.radiance[atlas.covered]
    assert abs(L.mean() / expected - 1) < 0.01, L.mean()
    assert np.sqrt(np.mean((L / expected - 1) ** 2)) < 0.03
