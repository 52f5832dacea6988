"""Light probes (rbvk.bake.light_probes) against answers known without the bake: a
furnace (uniform radiance: E = pi L at every normal), probes inside a closed box
(dropped), a uniform dome over a black floor and a rectangle light (their SH projected
in numpy by ray casting), and a sun with a blocker's shadow."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.bake.light_probes import probe_grid
from rbvk.bake.loop import bake_of
from rbvk.bake.sh_maps import irradiance, sh_basis
from rbvk.bundle.directions import spherical_fibonacci
from tests.bake.test_bake_hard_cases import box
from tests.gpu.test_bake_transport import inward_cube, quad, rect_samples

pytestmark = pytest.mark.gpu

AXES = np.concatenate([np.eye(3), -np.eye(3)])


def grid_at(points):
    """A probe 'grid' of the given points (probe_grid's tuple form)."""
    points = np.asarray(points, float).reshape(-1, 3)
    return points, points[0], 1.0, (len(points), 1, 1)


def projected(radiance_of, n=200_000):
    """(9, 3) SH of incident radiance radiance_of(w (n, 3)) -> (n, 3), by a dense
    spherical Fibonacci quadrature."""
    w = spherical_fibonacci(n)
    return 4 * np.pi / n * np.einsum("nk,nc->kc", sh_basis(w), radiance_of(w))


def hits_quad(origin, w, corner, e0, e1):
    """(n,) whether rays origin + t w (t > 0) cross the parallelogram corner + [0,1] e0 + [0,1] e1."""
    normal = np.cross(e0, e1)
    denom = w @ normal
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((np.asarray(corner) - origin) @ normal) / denom
        p = origin + t[:, None] * w - corner
    a = (p @ e0) / (e0 @ e0)
    b = (p @ e1) / (e1 @ e1)
    return (t > 0) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)


def test_probes_in_a_furnace_see_the_uniform_radiance(bake_device):
    """Closed box, albedo 0.5, emission 0.5: every probe inside receives the walls'
    radiance L from all sides, E(n) = pi L at every normal, and no L1 or L2."""
    device, commands = bake_device
    tris = inward_cube()
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=0.125)
    grid = probe_grid(tris, 0.25)
    r = bake_of(device, commands, tris, np.full((12, 3), 0.5), np.full((12, 3), 0.5), atlas, directions=128,
                bounces=6, resolution=128, probes=grid)
    probes = r.probes
    assert len(probes.positions) == 64 and probes.dropped == 0
    radiance = r.radiance[atlas.covered].mean()
    e = irradiance(probes.sh[:, None], AXES[None])
    np.testing.assert_allclose(e, np.pi * radiance, rtol=0.02)
    assert np.abs(probes.sh[:, 1:]).max() < 0.02 * probes.sh[:, 0].mean()
    assert probes.error < 0.02


def test_probes_inside_a_closed_box_are_dropped(bake_device):
    """A floor and a closed 1 m box on it: the probes inside the box see its back sides
    and are dropped, every other one is kept."""
    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    cube = box([-0.5, 0, -0.5], [0.5, 1, 0.5], inward=False)
    tris = np.concatenate([floor, cube])
    atlas = build_atlas(tris, np.array([0, 0] + [1] * len(cube)), texel_size=0.25)
    grid = probe_grid(np.concatenate([tris, [[[-2, 2, -2], [2, 2, 2], [0, 2, 0]]]]), 0.5)
    inside = (np.abs(grid[0][:, [0, 2]]) < 0.5).all(axis=1) & (grid[0][:, 1] < 1)
    assert inside.any() and (~inside).any()
    r = bake_of(device, commands, tris, np.full((len(tris), 3), 0.5), np.zeros((len(tris), 3)), atlas,
                directions=64, bounces=1, resolution=128, dome_radiance=(1.0, 1.0, 1.0), probes=grid)
    assert r.probes.dropped == inside.sum()
    kept = {tuple(p) for p in np.round(r.probes.positions, 6)}
    assert kept == {tuple(p) for p in np.round(grid[0][~inside], 6)}


def test_a_probe_over_a_black_floor_under_a_dome_matches_ray_casting(bake_device):
    """Dome radiance 0.8 above a 4 x 4 m black floor: a probe 0.5 m over its centre and
    one 0.3 m beyond its edge receive the dome where their rays miss the floor."""
    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    atlas = build_atlas(floor, np.zeros(2, int), texel_size=0.25)
    points = np.array([[0.0, 0.5, 0.0], [2.3, 0.3, 0.0]])
    r = bake_of(device, commands, floor, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=64, bounces=1,
                resolution=256, dome_radiance=(0.8, 0.8, 0.8), probes=grid_at(points))
    for p, got in zip(points, r.probes.sh):
        want = projected(lambda w: np.where(hits_quad(p, w, [-2, 0, -2], np.array([0, 0, 4.0]),
                                                      np.array([4.0, 0, 0]))[:, None], 0.0, 0.8) * np.ones(3))
        np.testing.assert_allclose(got, want, atol=0.01 * want[0, 0])


def test_a_rect_light_and_its_blocker_at_the_probes(bake_device):
    """A 1 x 1 m light facing down, 1.5 m up: a probe in the open gets the light's SH
    (numpy: the light's radiance over the solid angle it covers), one just under a
    blocker gets nothing from it."""
    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    blocker = quad([-0.25, 0.75, -0.25], [0.5, 0, 0], [0, 0, 0.5])  # normal -y
    tris = np.concatenate([floor, blocker])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    corner, e0, e1 = np.array([-0.5, 1.5, -0.5]), np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
    light = rect_samples(corner, e0, e1, [0, -1, 0], [2.0] * 3)
    points = np.array([[1.2, 0.6, 0.3], [0.0, 0.7, 0.0]])
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=64, bounces=1,
                resolution=128, area_lights=(light,), target_error=0.005, probes=grid_at(points))
    want = projected(lambda w: np.where(hits_quad(points[0], w, corner, e0, e1)[:, None], 2.0, 0.0) * np.ones(3))
    got = r.probes.sh
    np.testing.assert_allclose(got[0], want, atol=0.02 * want[0, 0])
    assert np.abs(got[1]).max() < 1e-3 * want[0, 0]


def test_a_sun_lights_the_probes_outside_a_blockers_shadow(bake_device):
    """A sun 30 degrees off vertical over a black floor and a floating blocker: a probe in
    the open gets c_k = E Y_k(towards the sun); one in the blocker's shadow nothing."""
    from rbvk.bake.solver import DistantSource

    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    blocker = quad([-0.5, 1, -0.5], [1, 0, 0], [0, 0, 1])
    tris = np.concatenate([floor, blocker])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    theta = np.radians(30)
    to_light = np.array([np.sin(theta), np.cos(theta), 0.0])
    sun = DistantSource(to_light, np.array([3.0, 3.0, 3.0]), angle_deg=0.0, samples=64)
    shadowed = -to_light / to_light[1] * 0.7  # 0.3 m under the blocker's centre, along the sun
    points = np.array([[1.5, 0.5, 1.5], shadowed + [0, 1.0, 0]])
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
                resolution=256, distant=(sun,), probes=grid_at(points))
    np.testing.assert_allclose(r.probes.sh[0], 3.0 * sh_basis(to_light)[:, None] * np.ones(3), atol=1e-3)
    assert np.abs(r.probes.sh[1]).max() < 1e-6
