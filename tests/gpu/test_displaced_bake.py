"""Bakes of displaced surfaces (GPU tessellation) against analytic answers, numpy ray
casting and the CPU pre-tessellated surface."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas, texel_points
from rbvk.bake.solver import DistantSource
from rbvk.bake.loop import bake_of
from rbvk.bundle.tessellation import pretessellate
from tests.gpu.displaced_scenes import displaced_plane, mesa_map, pretessellated, sinusoid_map

pytestmark = pytest.mark.gpu

THETA = np.radians(30)
TO_SUN = np.array([np.sin(THETA), 0.0, np.cos(THETA)])
LOW_SUN = np.array([np.sin(2 * THETA), 0.0, np.cos(2 * THETA)])


def sun_bake(bake_device, tris, disp, atlas, to_light=TO_SUN, resolution=128):
    device, commands = bake_device
    sun = DistantSource(to_light, np.array([3.0, 3.0, 3.0]), angle_deg=0.0)
    zeros = np.zeros((len(tris), 3))
    return bake_of(device, commands, tris, zeros, zeros, atlas, directions=2, bounces=0, resolution=resolution,
                distant=(sun,), displacement=disp)


def test_sun_on_a_displaced_sinusoid_follows_the_cosine_of_the_displaced_normal(bake_device):
    """z = s h(u), h = 0.5 + 0.5 sin(4 pi u), u = (x + 1) / 2, slopes up to 17 degrees,
    sun 30 degrees off +z: no self-shadowing, so E = E_perp (n . l) with the analytic
    normal n ~ (-dz/dx, 0, 1) at each texel, within 2 %."""
    scale = 0.1
    tris, disp = displaced_plane(sinusoid_map(256, periods=2), scale)
    atlas = build_atlas(tris, np.zeros(len(tris), int), 0.05, displacement=disp)
    r = sun_bake(bake_device, tris, disp, atlas)
    points = texel_points(atlas, tris, disp).reshape(atlas.height, atlas.width, 2, 4)
    x = points[..., 0, 0]
    slope = scale * 0.5 * 4 * np.pi * np.cos(4 * np.pi * (x + 1) / 2) * 0.5  # dz/dx
    n = np.stack([-slope, np.zeros_like(slope), np.ones_like(slope)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    expected = 3.0 * n @ TO_SUN
    full = atlas.covered & (atlas.texel_area > 0.99 * 0.05 ** 2)
    E = r.irradiance[..., 0]
    np.testing.assert_allclose(E[full], expected[full], rtol=0.02)
    # the displaced texel points lie on the displaced surface: z = s h(u)
    z = points[..., 0, 2][full]
    np.testing.assert_allclose(z, scale * (0.5 + 0.5 * np.sin(4 * np.pi * (x[full] + 1) / 2)), atol=2e-4)
    # texel areas are the displaced surface's: sqrt(1 + slope^2) per unit flat area
    stretch = atlas.texel_area[full] / 0.05 ** 2
    np.testing.assert_allclose(stretch, np.sqrt(1 + slope[full] ** 2), rtol=0.01)


def occluded(origins: np.ndarray, direction: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Numpy Moller-Trumbore: does the ray origin + t direction (t > 0) hit any triangle?"""
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-12
    e1, e2, p, det, v0 = e1[ok], e2[ok], p[ok], det[ok], tris[ok, 0]
    out = np.zeros(len(origins), bool)
    for start in range(0, len(origins), 32):
        o = origins[start:start + 32, None, :]
        s = o - v0[None]
        u = np.einsum("rtj,tj->rt", s, p) / det
        q = np.cross(s, e1[None])
        v = (q @ direction) / det
        t = np.einsum("rtj,tj->rt", q, e2) / det
        out[start:start + 32] = ((u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)).any(axis=1)
    return out


def test_shadow_of_a_displaced_mesa_matches_numpy_ray_casting(bake_device):
    """A 0.75 m square mesa 0.3 m high (walls: linear ramps one 0.25 m height texel wide)
    displaced out of the plane, sun 60 degrees off +z:
    texels lit by the bake are those whose sample point sees the sun past the CPU
    pre-tessellated surface (numpy ray casting), except texels the shadow's outline
    crosses (rays from the texel's corners disagree). The reference starts its rays
    where the distant-light pass looks from: the sample point lifted 1.5 bundle pixels
    along its normal (glsl/passes/distant_light.comp)."""
    tris, disp = displaced_plane(mesa_map(8, 0.3, 0.7), 0.3, quads=4)
    texel = 0.04
    atlas = build_atlas(tris, np.zeros(len(tris), int), texel, displacement=disp)
    r = sun_bake(bake_device, tris, disp, atlas, to_light=LOW_SUN, resolution=96)
    micro, _, _ = pretessellate(tris, disp.normals, disp.uvs, disp, 16)
    micro = micro[micro[..., 2].max(axis=1) > 1e-4]  # the floor cannot shadow points above it
    points = texel_points(atlas, tris, disp)
    covered = np.flatnonzero(points[:, 1, 3] > 0)
    p, n = points[covered, 0, :3], points[covered, 1, :3]
    flat = n[:, 2] > 0.99  # floor and mesa top (walls are steep ramps one height texel wide)
    radius = (np.sqrt(2) + 0.3) * (1 + 2 / 96)  # the plane's sphere, the displacement margin, the jitter
    p = p[flat] + 1.5 * (2 * radius / 96) * n[flat]
    lit_ref = ~occluded(p, LOW_SUN, micro)
    ambiguous = np.zeros(len(p), bool)
    for dx, dy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
        ambiguous |= (~occluded(p + 0.75 * texel * np.array([dx, dy, 0.0]), LOW_SUN, micro)) != lit_ref
    E = r.irradiance[..., 0].ravel()[covered][flat]
    lit = E > 0.5 * 3.0 * LOW_SUN[2]
    assert (~lit_ref).sum() > 20 and lit_ref.sum() > 1000  # a real shadow, and light
    clear = ~ambiguous
    mismatch = (lit != lit_ref) & clear
    assert mismatch.sum() <= 0.005 * clear.sum(), (mismatch.sum(), clear.sum())
    np.testing.assert_allclose(E[lit & lit_ref & clear], 3.0 * (n[flat] @ LOW_SUN)[lit & lit_ref & clear], rtol=0.02)


def test_pretessellated_and_gpu_tessellated_bakes_agree(bake_device):
    """The same displaced sinusoid under a dome and a sun, albedo 0.5, one bounce of
    exchange: baked once through the tessellation stages and once as the CPU's flat
    micro-triangles (same formula, same atlas texels). Per-texel irradiance agrees
    within the two bakes' own error estimates; the means within 1 %."""
    device, commands = bake_device
    tris, disp = displaced_plane(sinusoid_map(128, periods=1), 0.15, quads=4)
    atlas = build_atlas(tris, np.zeros(len(tris), int), 0.1, displacement=disp)
    sun = DistantSource(TO_SUN, np.array([2.0, 2.0, 2.0]), angle_deg=0.0)
    common = dict(directions=256, bounces=1, resolution=64, distant=(sun,), dome_radiance=(0.5, 0.5, 0.5), seed=1)
    albedo = np.full((len(tris), 3), 0.5)
    gpu = bake_of(device, commands, tris, albedo, np.zeros_like(albedo), atlas, displacement=disp, **common)
    micro, micro_atlas = pretessellated(tris, disp, atlas, 16)
    m_albedo = np.full((len(micro), 3), 0.5)
    cpu = bake_of(device, commands, micro, m_albedo, np.zeros_like(m_albedo), micro_atlas, **common)
    both = atlas.covered & micro_atlas.covered & (atlas.texel_area > 0.99 * 0.1 ** 2)
    a, b = gpu.irradiance[both][:, 0], cpu.irradiance[both][:, 0]
    assert abs(a.mean() / b.mean() - 1) < 0.01, (a.mean(), b.mean())
    rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2))
    allowed = 1.5 * np.hypot(gpu.error, cpu.error) + 0.01
    assert rel < allowed, (rel, gpu.error, cpu.error)
    # same displaced areas from the stretch formula and from the micro-triangles
    np.testing.assert_allclose(atlas.texel_area[both], micro_atlas.texel_area[both], rtol=0.01)

