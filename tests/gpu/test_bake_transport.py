"""Radiance exchange on ray-bundles against analytic answers."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.bake.loop import bake_of

pytestmark = pytest.mark.gpu




def quad(corner, e0, e1):
    """Two triangles of the parallelogram corner + [0,1] e0 + [0,1] e1, normal e0 x e1."""
    c, a, b = (np.asarray(v, float) for v in (corner, e0, e1))
    return np.array([[c, c + a, c + a + b], [c, c + a + b, c + b]])


def inward_cube(size=1.0):
    """A closed cube whose faces' normals point inside (a furnace)."""
    s = size
    faces = [
        quad([0, 0, 0], [s, 0, 0], [0, s, 0]),  # z = 0, normal +z
        quad([0, 0, s], [0, s, 0], [s, 0, 0]),  # z = s, normal -z
        quad([0, 0, 0], [0, s, 0], [0, 0, s]),  # x = 0, normal +x
        quad([s, 0, 0], [0, 0, s], [0, s, 0]),  # x = s, normal -x
        quad([0, 0, 0], [0, 0, s], [s, 0, 0]),  # y = 0, normal +y
        quad([0, s, 0], [s, 0, 0], [0, 0, s]),  # y = s, normal -y
    ]
    return np.concatenate(faces)


def test_furnace_reaches_the_geometric_series(bake_device):
    """Closed box, albedo 0.5, emission 0.5 everywhere: after K bounces of Jacobi
    iteration every texel's radiance is 0.5 * sum_{k<=K} 0.5^k (-> 1)."""
    device, commands = bake_device
    tris = inward_cube()
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, 0.5 - tris[:, 0]) > 0), "normals must point inside"
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=0.125)
    albedo = np.full((len(tris), 3), 0.5)
    emission = np.full((len(tris), 3), 0.5)
    result = bake_of(device, commands, tris, albedo, emission, atlas, directions=128, bounces=4, resolution=128)
    expected = 0.5 * sum(0.5 ** k for k in range(5))
    L = result.radiance[atlas.covered]
    assert abs(L.mean() - expected) < 0.01 * expected, L.mean()
    rms = np.sqrt(np.mean((L - expected) ** 2)) / expected
    assert rms < 0.03, rms
    assert result.error < 0.05


def test_plane_under_a_uniform_dome_gets_pi_L(bake_device):
    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    assert np.cross(plane[0, 1] - plane[0, 0], plane[0, 2] - plane[0, 0])[1] > 0
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.25)
    dome = 0.8
    result = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=256, bounces=1,
                  resolution=64, dome_radiance=(dome, dome, dome))
    E = result.irradiance[atlas.covered]
    assert abs(E.mean() - np.pi * dome) < 0.01 * np.pi * dome, E.mean()


def test_error_falls_with_directions(bake_device):
    """The two-halves error estimate falls about as 1/sqrt(N) or faster."""
    device, commands = bake_device
    tris = inward_cube()
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=0.125)
    errs = {}
    for n in (32, 512):
        r = bake_of(device, commands, tris, np.full((12, 3), 0.5), np.full((12, 3), 0.5), atlas, directions=n,
                 bounces=1, resolution=96)
        errs[n] = r.error
    assert errs[512] < errs[32] / np.sqrt(512 / 32) * 1.5, errs


def test_distant_light_gives_cosine_irradiance_and_shadows(bake_device):
    """A sun 30 degrees off the plane's normal: E = E_perp cos(30 deg) on the lit part,
    zero in the shadow of a floating occluder (its shadow lands where geometry says)."""
    from rbvk.bake.solver import DistantSource

    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])  # normal +y
    blocker = quad([-0.5, 1, -0.5], [1, 0, 0], [0, 0, 1])  # normal -y, 1 m above, 1 x 1 m
    tris = np.concatenate([floor, blocker])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    theta = np.radians(30)
    to_light = np.array([np.sin(theta), np.cos(theta), 0.0])
    sun = DistantSource(to_light, np.array([3.0, 3.0, 3.0]), angle_deg=0.0, samples=64)
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
             resolution=256, distant=(sun,))
    floor_texels = (atlas.texel_triangle >= 0) & (atlas.texel_triangle < 2) & (atlas.texel_area > 0.99 * 0.01)
    E = r.irradiance[floor_texels][:, 0]
    expected = 3.0 * np.cos(theta)
    lit = E > 0.9 * expected
    assert abs(E[lit].mean() / expected - 1) < 0.005  # jittered grids: unbiased
    np.testing.assert_allclose(E[lit], expected, rtol=0.05)
    # texels cut by the shadow's outline (4.3 m long, texels 0.1 m): partly lit
    penumbra = (E > 0.02 * expected) & ~lit
    assert penumbra.sum() < 2 * 4.3 / 0.1, penumbra.sum()
    lit = E > 0.5 * expected
    shadow_area = (~lit).sum() * 0.01
    assert abs(shadow_area - 1.0) < 0.25, shadow_area  # the 1 m^2 blocker's shadow, sun unit-projected
    # the blocker's underside faces away from the sun: unlit
    under = (atlas.texel_triangle >= 2) & atlas.covered
    assert np.all(r.irradiance[under] == 0)


def test_progressive_bake_stops_at_target_error_and_converged_bounces(bake_device):
    """Jacobi with bounces=None: iterate until a bounce adds < 1 % (the furnace tends to
    1); target_error stops each bounce's gathering once its estimate is below it."""
    device, commands = bake_device
    tris = inward_cube()
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=0.125)
    seen = []
    r = bake_of(device, commands, tris, np.full((12, 3), 0.5), np.full((12, 3), 0.5), atlas, directions=2048,
             bounces=None, resolution=96, target_error=0.03, progress=seen.append, solver="jacobi")
    assert 5 <= r.bounces <= 10, r.bounces  # 0.5^k < 1 % after ~7 bounces
    assert r.error <= 0.03 and r.directions < 2048
    L = r.radiance[atlas.covered].mean()
    assert abs(L - 1.0) < 0.02, L
    assert [p.bounce for p in seen] == sorted(p.bounce for p in seen)


def rect_samples(corner, e0, e1, normal, radiance):
    """A parallelogram light, sampled by the bake through `draw`."""
    from rbvk.bake.solver import AreaSource

    def draw(uv):
        pts = np.asarray(corner) + uv[:, :1] * np.asarray(e0) + uv[:, 1:] * np.asarray(e1)
        return pts, np.broadcast_to(normal, pts.shape).copy()

    return AreaSource(draw, np.asarray(radiance) * np.linalg.norm(np.cross(e0, e1)))


def test_rect_light_matches_the_polygon_formula_and_casts_shadows(bake_device):
    """A 1 x 1 m light 1.5 m above a floor: explicitly sampled irradiance on unshadowed
    texels matches Lambert's polygon formula (an independent closed form) within 2 %,
    and a blocker halfway up darkens the texels under it."""
    from rbvk.usd_io.light_field import polygon_irradiance

    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])  # normal +y
    blocker = quad([-0.25, 0.75, -0.25], [0.5, 0, 0], [0, 0, 0.5])  # normal -y, 0.5 x 0.5 m
    tris = np.concatenate([floor, blocker])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    corners = np.array([[-0.5, 1.5, -0.5], [0.5, 1.5, -0.5], [0.5, 1.5, 0.5], [-0.5, 1.5, 0.5]])
    light = rect_samples(corners[0], corners[1] - corners[0], corners[3] - corners[0], [0, -1, 0], [2.0] * 3)
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
             resolution=128, area_lights=(light,), target_error=0.01)
    from rbvk.bake.atlas import texel_points

    pts = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)
    on_floor = (atlas.texel_triangle >= 0) & (atlas.texel_triangle < 2) & (atlas.texel_area > 0.99 * 0.01)
    xz = pts[on_floor][:, 0, [0, 2]]
    E = r.irradiance[on_floor][:, 0]
    exact = np.array([polygon_irradiance(corners, p, [0, 1, 0], 2.0) for p in pts[on_floor][:, 0, :3]])
    exact = np.asarray(exact).reshape(len(E), -1)[:, 0]
    # A segment from floor point p to light point q crosses the blocker's height at
    # (p + q) / 2, inside the blocker for some q iff |p| < 1 in both x and z: beyond
    # that (and a texel), the receiver sees the whole light.
    clear = (np.abs(xz) > 1.1).any(axis=1)
    np.testing.assert_allclose(E[clear], exact[clear], rtol=0.02)
    under = (np.abs(xz) < 0.05).all(axis=1)
    assert under.any() and np.all(E[under] < 0.3 * exact[under])


def test_diffuse_box_floor_matches_the_form_factor_closed_form(bake_device):
    """A closed 1 m box whose ceiling emits L = 1 and whose walls are black: the floor's
    irradiance at each texel is Lambert's polygon formula for the ceiling (pi L F), the
    radiance exchange's direct path from emissive geometry against a closed form."""
    from rbvk.bake.atlas import texel_points
    from rbvk.usd_io.light_field import polygon_irradiance

    device, commands = bake_device
    tris = inward_cube()
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    ceiling = n[:, 1] < -0.5  # faces at y = 1, normals down
    floor = n[:, 1] > 0.5
    emission = np.zeros((12, 3))
    emission[ceiling] = 1.0
    atlas = build_atlas(tris, np.arange(12) // 2, texel_size=0.1)
    r = bake_of(device, commands, tris, np.zeros((12, 3)), emission, atlas, directions=2048, bounces=1,
             resolution=128, target_error=0.01)
    pts = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)
    on_floor = atlas.covered & floor[np.maximum(atlas.texel_triangle, 0)] & (atlas.texel_area > 0.99 * 0.01)
    corners = np.array([[0, 1, 0], [1, 1, 0], [1, 1, 1], [0, 1, 1]], float)
    exact = np.array([polygon_irradiance(corners, p, [0, 1, 0], 1.0) for p in pts[on_floor][:, 0, :3]])
    got = r.irradiance[on_floor][:, 0]
    exact = np.asarray(exact, float).reshape(len(got), -1)[:, 0]
    assert abs(got.mean() / exact.mean() - 1) < 0.01
    np.testing.assert_allclose(got, exact, rtol=0.05)


SH_Y00, SH_Y1 = 0.282095, 0.488603


def test_sh_l1_of_a_uniform_dome_and_the_irradiance_it_gives(bake_device):
    """A plane (normal +y) under a uniform dome L: the SH projection of its incident
    radiance is c00 = 2 pi Y00 L, c1-1 (y) = pi Y1 L, c10 = c11 = 0, and the cosine
    convolution of those (A0 = pi, A1 = 2 pi / 3) gives back E = pi L for the normal."""
    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.25)
    L = 0.8
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=1024, bounces=1,
             resolution=64, dome_radiance=(L, L, L), sh_order=1)
    c = r.sh[atlas.covered][..., 0].mean(axis=0)  # (4,) red channel
    np.testing.assert_allclose(c, [2 * np.pi * SH_Y00 * L, np.pi * SH_Y1 * L, 0, 0], atol=0.02 * L)
    e_from_sh = np.pi * c[0] * SH_Y00 + 2 * np.pi / 3 * c[1] * SH_Y1
    assert abs(e_from_sh / (np.pi * L) - 1) < 0.02


def test_sh_l1_of_a_sun_points_at_the_sun(bake_device):
    """A DistantLight's incident radiance projects onto Y(w_sun): the L1 vector of the
    coefficients points at the sun; bounces = 0, so all of it is direct."""
    from rbvk.bake.solver import DistantSource

    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.25)
    to_light = np.array([0.6, 0.8, 0.0])
    sun = DistantSource(to_light, np.array([2.0, 2.0, 2.0]), angle_deg=0.0)
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=2, bounces=0,
             resolution=64, distant=(sun,), sh_order=1)
    c = r.sh[atlas.covered][..., 0].mean(axis=0)
    np.testing.assert_allclose(c, 2.0 * np.array([SH_Y00, SH_Y1 * to_light[1], SH_Y1 * to_light[2],
                                                   SH_Y1 * to_light[0]]), rtol=0.02, atol=1e-3)


def test_error_estimate_includes_the_direct_light_noise(bake_device):
    """With no bounce the estimate is the direct light's own (it was 0 before), and it
    is of the size of the true error against a converged bake of the same light, in the
    same metric (the lookup error of the reflected radiance over the mean: the RMS of a
    bilinear lookup of the difference, which lookup_error gives halved for two maps)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import lookup_error, per_texel
    from rbvk.bake.loop import bake_of

    device, commands = bake_device
    floor = quad(np.array([-1.0, 0, -1]), np.array([0, 0, 2.0]), np.array([2.0, 0, 0]))
    atlas = build_atlas(floor, np.zeros(2, int), texel_size=0.1)
    light = rect_samples(np.array([-0.25, 0.5, -0.25]), [0.5, 0, 0], [0, 0, 0.5], [0, -1, 0], [10.0] * 3)

    def run(target, seed):
        return bake_of(device, commands, floor, np.full((2, 3), 0.5), np.zeros((2, 3)), atlas, directions=64,
                    bounces=0, resolution=64, area_lights=(light,), target_error=target, seed=seed)

    converged = run(0.001, 99).irradiance
    estimated, true = [], []
    for seed in range(4):
        r = run(0.05, seed)
        estimated.append(r.error)
        albedo = per_texel(np.full((2, 3), 0.5), atlas)
        true.append(2 * lookup_error(np.stack([r.irradiance, converged]), albedo, np.zeros_like(albedo),
                                     np.where(atlas.covered, atlas.texel_area, 0.0), atlas.covered))
    assert min(estimated) > 0
    # pooled over seeds: estimate and truth agree within a factor of 3 (one light's
    # samples are shared by all texels, so single readings scatter)
    ratio = np.sqrt(np.mean(np.square(true)) / np.mean(np.square(estimated)))
    assert 1 / 3 < ratio < 3, (estimated, true)
