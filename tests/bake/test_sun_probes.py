"""The DistantLights' light at the lookup probes (rbvk.bake.sun_probes) against numpy ray
casting toward the sun (tests/reference/visibility.py): a box standing on a floor and a
slab floating over it, a point sun at an angle. Away from the shadows' edges (by two of
the probes' fine bundle pixels) every probe point must get exactly E cos or nothing; on
the floor's contact with the box, the lit side stays lit and the shadowed side dark."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tests.bake.test_bake_hard_cases import box
from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu

RESOLUTION = 96  # the "bake's" bundles; the probes' are FINE times finer
TO_LIGHT = np.array([0.45, 0.8, 0.3]) / np.linalg.norm([0.45, 0.8, 0.3])


def scene() -> np.ndarray:
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    cube = box([-0.5, 0, -0.5], [-0.1, 0.4, -0.1], inward=False)
    slab = box([0.1, 0.5, 0.1], [0.6, 0.55, 0.5], inward=False)
    return np.concatenate([floor, cube, slab])


def probe_light(bake_device, triangles, receivers, normals, replicates=4):
    """(replicates, n) the sun probes' irradiance (red) at receivers (n, 3), and the fine pixel."""
    from rbvk.bake.solver import DistantSource
    from rbvk.bake.sun_probes import fine_resolution, sun_probe_light
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.passes.radiance_exchange import LightmapTarget

    device, commands = bake_device
    light = DistantSource(TO_LIGHT, np.full(3, 2.0), angle_deg=0.0)
    uvs = np.full((len(triangles), 3, 2), 0.5)
    with BundleGeometry(device, commands, triangles, margin=2.0 / RESOLUTION) as geometry, \
            RayBundleTracer(device, geometry, RESOLUTION) as tracer:
        target = LightmapTarget(device, commands, tracer, uvs, 4, 4)
        try:
            points = np.zeros((len(receivers), 2, 4))
            points[:, 0, :3] = receivers - geometry.center
            points[:, 1, :3], points[:, 1, 3] = normals, 1.0
            passes = SimpleNamespace(device=device, commands=commands, geometry=geometry, tracer=tracer,
                                     target=target)
            lit = sun_probe_light(passes, [light], points, seed=3, replicates=replicates)
            pixel = 2 * tracer.plane_radius / fine_resolution(RESOLUTION, device.limits["maxViewportDimension"])
        finally:
            target.destroy()
    return lit[..., 0], pixel


def sunlit(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    from tests.reference.visibility import segments_blocked

    return ~segments_blocked(points + 1e-6 * TO_LIGHT, points + 10.0 * TO_LIGHT, triangles)


def test_probes_away_from_shadow_edges_get_the_ray_cast_sun(bake_device):
    from rbvk.bundle.frame import basis_for_direction

    tris = scene()
    rng = np.random.default_rng(5)
    pts = np.stack([rng.uniform(-0.98, 0.98, 3000), np.zeros(3000), rng.uniform(-0.98, 0.98, 3000)], axis=1)
    outside = ~((np.abs(pts[:, 0] + 0.3) < 0.2) & (np.abs(pts[:, 2] + 0.3) < 0.2))  # not under the box
    pts = pts[outside]
    normals = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    got, pixel = probe_light(bake_device, tris, pts, normals)
    want = sunlit(pts, tris)
    # clear of every edge: the same answer two fine pixels away across the sun's image plane
    u, v = basis_for_direction(-TO_LIGHT)
    clear = np.ones(len(pts), bool)
    for step in (u, -u, v, -v):
        moved = pts + 2 * pixel * step
        moved = moved - TO_LIGHT * (moved[:, 1] / TO_LIGHT[1])[:, None]  # back onto the floor along the sun
        clear &= sunlit(moved, tris) == want
    assert clear.mean() > 0.9 and want[clear].mean() > 0.3 and (~want[clear]).mean() > 0.05
    expected = np.where(want, 2.0 * TO_LIGHT[1], 0.0)
    np.testing.assert_allclose(got[:, clear], np.broadcast_to(expected[clear], got[:, clear].shape), atol=1e-5)
    # at the edges a probe gets the fraction of its jittered bundles that see the sun
    assert np.all((got >= -1e-6) & (got <= 2.0 * TO_LIGHT[1] + 1e-5))


def test_the_contact_with_a_box_neither_leaks_nor_darkens(bake_device):
    """Floor points a quarter to two of the bake's bundle pixels from the box's base, on its
    sunlit side (lit) and in its shadow (dark), and the box's sunlit faces' points just
    above the floor (lit): the lift towards the light must not reach into the box nor let
    the floor shadow the face."""
    tris = scene()
    bake_pixel = 2 * np.sqrt(3.0) / RESOLUTION  # about the bundles' pixel over this scene
    gap = np.array([0.25, 0.5, 1.0, 2.0]) * bake_pixel
    along = np.linspace(-0.4, -0.2, 7)  # clear of the shadow edges off its corners
    a, g = np.meshgrid(along, gap)
    a, g = a.ravel(), g.ravel()
    lit_floor = np.stack([np.full_like(a, -0.1) + g, np.zeros_like(a), a], 1)  # beside its +x face (towards the sun)
    dark_floor = np.stack([np.full_like(a, -0.5) - g, np.zeros_like(a), a], 1)  # beyond its -x face, in its shadow
    face = np.stack([np.full_like(a, -0.1), g, a], 1)  # its +x face, just above the floor
    floor_normal = np.broadcast_to([0.0, 1.0, 0.0], lit_floor.shape)
    face_normal = np.broadcast_to([1.0, 0.0, 0.0], face.shape)
    got, _ = probe_light(bake_device, tris, np.concatenate([lit_floor, dark_floor, face]),
                         np.concatenate([floor_normal, floor_normal, face_normal]))
    n = len(a)
    assert sunlit(lit_floor, tris).all() and not sunlit(dark_floor, tris).any() and sunlit(face, tris).all()
    np.testing.assert_allclose(got[:, :n], 2.0 * TO_LIGHT[1], rtol=1e-5)
    np.testing.assert_allclose(got[:, n:2 * n], 0.0, atol=1e-6)
    np.testing.assert_allclose(got[:, 2 * n:], 2.0 * TO_LIGHT[0], rtol=1e-5)
