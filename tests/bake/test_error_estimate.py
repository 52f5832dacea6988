"""The bake's estimated relative RMS error against its true error, pooled over seeds
(tests/bake/area_error_scenes.py): area lights, whose samples all texels share, and the
gathering of a dome, which must stay calibrated beside them.

The check is sqrt(mean estimated^2 / mean true^2) over seeds, in 0.7 .. 1.4: the
estimate is a variance estimate, unbiased in the mean square; single runs scatter (the
texels' errors are alike, so one run's true error is a few random draws), hence the
pooling. Before the area lights' replicas (two halves of one shared sample set) the
plane read 0.58 (target 0.01) and 0.43 (0.004)."""
from __future__ import annotations

import numpy as np
import pytest

from tests.bake.area_error_scenes import BoxWithDisk, PlaneUnderRect, quad, relative_rms_difference

pytestmark = pytest.mark.gpu


def pooled(pairs) -> float:
    est, true = np.array(pairs).T
    return float(np.sqrt(np.mean(est ** 2) / np.mean(true ** 2)))


@pytest.mark.parametrize("target", [0.01, 0.004])
def test_rect_light_estimate_matches_lamberts_formula(bake_device, target):
    """A floor under a RectLight, no bounce: the true error is against the polygon formula."""
    scene = PlaneUnderRect()
    runs = [scene.bake(bake_device, target, seed) for seed in range(12)]
    assert all(r.error <= target for r in runs)
    ratio = pooled([(r.error, scene.true_error(r)) for r in runs])
    assert 0.7 < ratio < 1.4, ratio


def test_disk_light_in_a_box_with_a_shadow(bake_device):
    """A closed box lit by a DiskLight, a block casting a soft shadow (and standing on
    floor texels that take their neighbours' values), no bounce: the true error is
    against a converged bake, less that bake's own estimated error (~0.0006, a quarter of
    the runs'), which the difference also holds. Measured 0.86; before the replicas 0.74,
    inside the band too (the plane above is the case that tells them apart), so this
    test guards the fill's share of the estimate and a harder light, not the fix."""
    scene = BoxWithDisk(bounces=0)
    reference = scene.converge(bake_device)
    runs = [scene.bake(bake_device, 0.005, seed) for seed in range(12)]
    est = np.array([r.error for r in runs])
    true2 = np.array([scene.true_error(r) ** 2 for r in runs]) - reference.error ** 2
    ratio = float(np.sqrt(np.mean(est ** 2) / np.mean(true2)))
    assert 0.7 < ratio < 1.4, ratio


def test_dome_gathering_estimate_stays_calibrated(bake_device):
    """A plane under a uniform dome (E = pi L exactly), 64 directions, one bounce: the
    gathering's two-halves estimate, which the direct light's variance is added to."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import bake

    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.1)
    pairs = []
    for seed in range(6):
        r = bake(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=64, bounces=1,
                 resolution=64, dome_radiance=(0.8, 0.8, 0.8), seed=seed, target_error=None)
        pairs.append((r.error, relative_rms_difference(r.irradiance, np.full(r.irradiance.shape, 0.8 * np.pi),
                                                       atlas.covered)))
    assert 0.7 < pooled(pairs) < 1.4, pairs
