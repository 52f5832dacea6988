"""The bidirectional estimator's eye subpaths with imperfect ray-bundles (point splats)
against the same estimator with the triangles' bundles, on test_bidir's sunlit floor
bouncing onto a wall.

Both use the same bundle directions and jitter each frame (the points have their own
random stream), so their per-frame ratio is nearly free of the estimator's noise. The
expected bias of the points is the Boolean model's: an eye ray from the wall finds the
floor unless its bundle pixel is a hole, which a Poisson set of discs of `coverage` times
the area each point stands for leaves with probability exp(-coverage) (nothing lies
behind the floor, so such a path is lost), plus the discs' bleed past the floor's edges
(r = 2.2 cm at coverage 3: measured +0.7 %)."""
from __future__ import annotations

import numpy as np
import pytest

from tests.gi.test_bidir import FLOOR_RADIOSITY, SIZE, _floor_bounce, _frames

pytestmark = pytest.mark.gpu
ROWS = slice(8, SIZE)  # as test_bidir: from 0.25 m up


def _eye_ratios(device, commands, frames=6, **eye_kw):
    world, got = _frames(device, commands, frames, mis=False, **eye_kw)
    return got["eye"][:, ROWS].mean((1, 2)) / _floor_bounce(world, FLOOR_RADIOSITY)[ROWS].mean()


def test_point_splat_eye_paths_lose_the_holes_fraction(device, commands):
    triangles = _eye_ratios(device, commands)
    for coverage in (3.0, 5.0):
        points = _eye_ratios(device, commands, bundle_geometry="points", splat_coverage=coverage)
        paired = points / triangles
        sigma = paired.std(ddof=1) / np.sqrt(len(paired))
        expected = 1.0 - np.exp(-coverage)
        print(f"coverage {coverage}: points / triangles {paired.mean():.4f} (sigma of the mean {sigma:.4f}), "
              f"Boolean model {expected:.4f}; points / numpy {points.mean():.4f}, triangles / numpy "
              f"{triangles.mean():.4f}")
        # 1.5 %: the edges' bleed (+0.7 % measured) and 4 sigma of the paired frames (< 0.6 %)
        assert abs(paired.mean() - expected) < 0.015
