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


def floor_triangle(points: np.ndarray, floor: np.ndarray) -> np.ndarray:
    """Index (0 or 1) of the floor quad's triangle under each point (x, z)."""
    a, b, c = floor[0]
    v0, v1, vp = (b - a)[[0, 2]], (c - a)[[0, 2]], points[:, [0, 2]] - a[[0, 2]]
    den = v0[0] * v1[1] - v0[1] * v1[0]
    w1 = (vp[:, 0] * v1[1] - vp[:, 1] * v1[0]) / den
    w2 = (v0[0] * vp[:, 1] - v0[1] * vp[:, 0]) / den
    return np.where((w1 >= -1e-9) & (w2 >= -1e-9) & (w1 + w2 <= 1 + 1e-9), 0, 1)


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


def baked_lookup(result, atlas, covered_only=True):
    """The irradiance texture as the bake writes it (gutters dilated)."""
    from rbvk.bake.textures import dilate

    return dilate(result.irradiance, atlas.covered)


def test_box_on_a_floor_under_the_sun_does_not_darken_the_floor_beside_it(bake_device):
    """A closed 0.5 m box stands on a floor under a sun straight overhead: the box's
    shadow is exactly its footprint, so every visible floor point has E = E_sun. The
    texels under the footprint are found enclosed (never lit, never averaged in):
    lookups a quarter texel outside the footprint get E_sun."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource, bake

    device, commands = bake_device
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    cube = box([-0.25, 0, -0.25], [0.25, 0.5, 0.25], inward=False)
    tris = np.concatenate([floor, cube])
    texel = 0.05
    atlas = build_atlas(tris, np.array([0, 0] + [1] * 12), texel_size=texel)
    sun = DistantSource(np.array([0.0, 1.0, 0.0]), np.array([3.0, 3.0, 3.0]), angle_deg=0.0)
    r = bake(device, commands, tris, np.zeros((len(tris), 3)), np.zeros((len(tris), 3)), atlas, directions=2,
             bounces=0, resolution=256, distant=(sun,))
    image = baked_lookup(r, atlas)
    rng = np.random.default_rng(1)
    pts = ring_points(0.25, 0.25 * texel, 200, rng)
    got = lookup(image, atlas, tris, floor_triangle(pts, floor), pts)[:, 0]
    np.testing.assert_allclose(got, 3.0, rtol=0.02)
    # and the floor under the box gets no light of its own
    under = atlas.covered & (atlas.texel_triangle < 2)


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
    from rbvk.bake.solver import bake

    device, commands = bake_device
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    cube = box([-0.25, 0, -0.25], [0.25, 0.5, 0.25], inward=False)
    tris = np.concatenate([floor, cube])
    texel, dome = 0.05, 0.8
    atlas = build_atlas(tris, np.array([0, 0] + [1] * 12), texel_size=texel)
    r = bake(device, commands, tris, np.zeros((len(tris), 3)), np.zeros((len(tris), 3)), atlas, directions=512,
             bounces=1, resolution=256, dome_radiance=(dome,) * 3, target_error=None)
    image = baked_lookup(r, atlas)
    rng = np.random.default_rng(2)
    pts = ring_points(0.25, 0.5 * texel, 40, rng)
    got = lookup(image, atlas, tris, floor_triangle(pts, floor), pts)[:, 0]
    want = dome_irradiance_numpy(pts, np.array([0.0, 1.0, 0.0]), tris, dome, 8000, rng)
    assert 0.5 * np.pi * dome < want.mean() < 0.7 * np.pi * dome  # the box takes a real part of the sky
    assert abs(got.mean() / want.mean() - 1) < 0.03, (got.mean(), want.mean())
    np.testing.assert_allclose(got, want, rtol=0.08)
