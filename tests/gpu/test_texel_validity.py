"""The light-leak test on ray-bundles (glsl/passes/backface_test.comp) against numpy
ray casting of the same lines."""
from __future__ import annotations

import numpy as np
import pytest

from tests.bake.test_bake_hard_cases import box
from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu


def test_backface_fractions_match_numpy_ray_casting(device, commands):
    """A closed box standing on a floor and a single-sided wall facing away from part of
    the floor: floor points under the box see only back faces, points behind the wall
    see it near, open ones none; per point both fractions agree with exact ray casting
    of the same lines from the same lifted points."""
    from rbvk.bake import texel_validity as tv
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer

    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    cube = box([-0.3, 0, -0.3], [0.3, 0.6, 0.3], inward=False)
    wall = quad([0.6, 0, -1], [0, 1, 0], [0, 0, 2])  # x = 0.6, normal +x: the floor at x < 0.6 sees its back
    tris = np.concatenate([floor, cube, wall])
    res = 128
    rng = np.random.default_rng(3)
    xz = rng.uniform(-0.95, 0.95, (400, 2))
    with BundleGeometry(device, commands, tris, margin=2.0 / res) as geometry, \
            RayBundleTracer(device, geometry, res) as tracer:
        pixel = 2 * geometry.radius / res
        # away from the box's and the wall's edges, where a pixel's lines differ from its centre's
        xz = xz[(np.abs(np.abs(xz) - 0.3) > 3 * pixel).all(axis=1) & (np.abs(xz[:, 0] - 0.6) > 1.5 * pixel)]
        just_behind = np.stack([0.6 - rng.uniform(1.0, 2.0, 40) * pixel, rng.uniform(-0.8, 0.8, 40)], axis=1)
        xz = np.concatenate([xz, just_behind])
        points = np.zeros((len(xz), 2, 4))
        points[:, 0, 0], points[:, 0, 2] = xz[:, 0], xz[:, 1]
        points[:, 1, 1] = points[:, 1, 3] = 1.0
        got = tv.bundle_backface_test(device, commands, tracer, seed=5)(points)
        want = tv.backface_fractions_numpy(points, tris, tv.probe_directions(5), tv.LIFT_PIXELS * pixel,
                                           tv.NEAR_PIXELS * pixel)
    under = (np.abs(xz) < 0.3).all(axis=1)
    behind = (xz[:, 0] < 0.6) & (xz[:, 0] > 0.6 - 2 * pixel)
    assert under.sum() > 20 and behind.sum() >= 40
    np.testing.assert_allclose(got[under, 0], 1.0)
    assert np.all(want[behind, 1] > tv.BEHIND_TOLERANCE + 0.1), "the scene must put points just behind the wall"
    np.testing.assert_allclose(got, want, atol=2.5 / tv.PROBE_DIRECTIONS)  # a line or two of 32 may differ
    enclosed = tv.is_enclosed(got)
    assert enclosed[under].all() and enclosed[behind].all()
    assert not enclosed[~under & ~behind & ((xz[:, 0] < 0.6 - 4 * tv.NEAR_PIXELS * pixel) | (xz[:, 0] > 0.6))].any()
