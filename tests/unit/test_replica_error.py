"""The area lights' progressive error estimate (rbvk.bake.solver.sample_replicas) against
the true error, in numpy: a square light over a floor with a blocker casting a soft
shadow, every texel sampled with the same light points (as the shadow-map pass does),
so the texels' errors are alike. Over many seeds the estimate at the stop must be of the
size of the true error; with two replicas (the former two halves) it read low, and the
same check tells so."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.solver import REPLICA_BATCH, REPLICAS, light_uv, sample_replicas

LIGHT = (np.array([-0.25, 0.5, -0.25]), np.array([0.5, 0, 0]), np.array([0, 0, 0.5]))  # corner, edges
BLOCKER = (0.25, (-0.35, 0.05), (-0.2, 0.2))  # height, x range, z range


def floor_points(k: int = 20) -> np.ndarray:
    x = (np.arange(k) + 0.5) / k * 2 - 1
    gx, gz = np.meshgrid(x, x)
    return np.stack([gx.ravel(), np.zeros(k * k), gz.ravel()], axis=1)


def sums(points: np.ndarray, uv: np.ndarray, blocker: bool = True) -> np.ndarray:
    """(texels, 3) sums over the light points `uv` of L A cos_x cos_y / d^2 times the
    visibility past the blocker (L A = 1): the shadow-map pass's estimator."""
    corner, e0, e1 = LIGHT
    y = corner + uv[:, :1] * e0 + uv[:, 1:] * e1  # (n, 3)
    rel = y[None] - points[:, None]  # receiver -> light
    d2 = np.einsum("tnj,tnj->tn", rel, rel)
    cos = rel[..., 1] / np.sqrt(d2)  # receiver normal +y; the light's -y: the same cosine
    height, (x0, x1), (z0, z1) = BLOCKER
    at = points[:, None] + rel * (height / rel[..., 1:2])  # where the segment crosses the blocker's plane
    blocked = blocker & (at[..., 0] > x0) & (at[..., 0] < x1) & (at[..., 2] > z0) & (at[..., 2] < z1)
    e = np.where(blocked, 0.0, cos * cos / d2).sum(axis=1)
    return np.repeat(e[:, None], 3, axis=1)


def pooled_ratio(replicas: int, batch: int, goal: float, seeds: int, blocker: bool = True) -> float:
    """sqrt(mean estimated^2 / mean true^2) over seeds, at the stop."""
    points = floor_points()
    covered = np.ones(len(points), bool)
    exact = sum(sums(points, blocker=blocker, uv=light_uv(start, 4096, np.zeros(2))) for start in range(0, 1 << 16, 4096)) / (1 << 16)
    est, true = [], []
    for seed in range(seeds):
        mean, variance, n, error = sample_replicas(lambda uv: sums(points, uv, blocker), replicas, batch, goal, covered,
                                                   np.random.default_rng(seed))
        est.append(error)
        true.append(np.sqrt(np.mean((mean - exact) ** 2) / np.mean(exact ** 2)))
    return float(np.sqrt(np.mean(np.square(est)) / np.mean(np.square(true))))


@pytest.mark.parametrize("blocker", [False, True])
def test_replicas_estimate_the_error_of_shared_light_samples(blocker):
    """With and without the soft shadow; the goal (half the bake's target) is where the
    stops fall between rounds (the estimate read at its first dip below the goal)."""
    ratio = pooled_ratio(REPLICAS, REPLICA_BATCH, 0.004, seeds=40, blocker=blocker)
    # measured 0.92 either way; 40 seeds of a 7-degree-of-freedom estimate
    assert 0.8 < ratio < 1.25, ratio


def test_two_replicas_read_the_error_low():
    """The former two halves (two replicas of 64 samples a round): one degree of freedom
    for all texels, taken as soon as it dips below the goal (measured 0.65)."""
    assert pooled_ratio(2, 64, 0.004, seeds=40, blocker=False) < 0.75
