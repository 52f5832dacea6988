"""MIS weights of the bidirectional estimator: they sum to one over the strategies for
random paths (the hard cases included), the combined estimator is unbiased, and the GLSL
weights are the numpy ones."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.bundle.directions import bundle_directions
from rbvk.render.gi.mis import UNIFORM_SPHERE_PDF, eye_area_pdf, mis_weights, path_strategy_pdfs, vpl_area_pdf
from tests.gpu.kernels import run_kernel


def _random_paths(rng, n):
    """Bounce points y on random surfaces, seen from random G-buffer points x: the two
    strategies' area densities at y (VPL: exitance / W; eye: uniform sphere directions)."""
    x = rng.uniform(-1, 1, (n, 3))
    y = rng.uniform(-1, 1, (n, 3))
    normal_y = rng.normal(size=(n, 3))
    normal_y /= np.linalg.norm(normal_y, axis=1, keepdims=True)
    d = y - x
    dist = np.linalg.norm(d, axis=1)
    cos_y = np.einsum("nk,nk->n", normal_y, d) / dist
    exitance = rng.exponential(1.0, n) * (rng.random(n) > 0.1)  # a tenth unlit: VPLs never land there
    return np.stack([vpl_area_pdf(exitance, 37.0), eye_area_pdf(UNIFORM_SPHERE_PDF, cos_y, dist)], axis=1)


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_weights_sum_to_one_over_strategies_for_random_paths(beta):
    rng = np.random.default_rng(1)
    pdfs = _random_paths(rng, 100000)
    counts = np.array([256.0, 16.0])  # 256 VPLs, 16 ray-bundle directions a frame
    w = mis_weights(counts, pdfs, beta)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=1e-12)
    assert np.all((w >= 0) & (w <= 1))
    np.testing.assert_array_equal(w[pdfs[:, 0] == 0], [[0.0, 1.0]] * int((pdfs[:, 0] == 0).sum()))
    # the hard cases: y at x (the VPL singularity), huge and tiny densities, one strategy only
    hard = np.array([[1.0, np.inf], [np.inf, 1.0], [np.inf, np.inf], [1e-300, 1e-300], [1e300, 1e-300],
                     [0.0, 3.0], [3.0, 0.0], [1e38, 1e38]])
    w = mis_weights(counts, hard, beta)
    np.testing.assert_allclose(w.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(w[:3], [[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])
    # three strategies (e.g. a second bundle set), random counts
    pdfs3 = rng.exponential(1.0, (1000, 3)) ** rng.uniform(-8, 8, (1000, 1))
    np.testing.assert_allclose(mis_weights(rng.integers(1, 300, 3), pdfs3, beta).sum(axis=1), 1.0, rtol=1e-12)
    assert not mis_weights(counts, np.zeros((1, 2)), beta).any()  # no strategy reaches the path


@pytest.mark.parametrize("beta", [1.0, 2.0])
def test_weights_sum_to_one_for_multi_bounce_eye_paths(beta):
    """Paths of 1..4 eye bounces: one bounce is shared with the VPLs as before; longer
    ones only the eye strategy samples, so it takes weight exactly 1 there."""
    rng = np.random.default_rng(3)
    pdfs = _random_paths(rng, 40000)
    bounces = rng.integers(1, 5, len(pdfs))
    w = mis_weights([256.0, 16.0], path_strategy_pdfs(bounces, pdfs[:, 0], pdfs[:, 1]), beta)
    reachable = (bounces > 1) | (pdfs.sum(1) > 0)
    np.testing.assert_allclose(w[reachable].sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(w[bounces > 1], [[0.0, 1.0]] * int((bounces > 1).sum()))
    one = bounces == 1
    np.testing.assert_array_equal(w[one], mis_weights([256.0, 16.0], pdfs[one], beta))  # unchanged


def test_cosine_selection_among_the_frame_directions_is_unbiased():
    """The continuation weight of glsl/passes/eye_bounce.comp: among the frame's K bundle
    directions (randomly rotated spherical Fibonacci), one chosen with P(j) ~ |n . d_j|,
    used towards n's side, estimates the hemisphere integral of L cos by
    (2 pi / K) L(d_j) sum_i |n . d_i|; for L(w) = 1 + 2 (w . t) + 3 (w . n)^2 (t tangent)
    that is pi + 3 pi / 2."""
    rng = np.random.default_rng(4)
    n, t = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    exact = np.pi + 3.0 * np.pi / 2.0
    for k in (4, 16):
        est = []
        for trial in range(4000):
            d = bundle_directions(k, int(rng.integers(2 ** 31)))
            c = np.abs(d @ n)
            j = rng.choice(k, p=c / c.sum())
            w = d[j] * np.sign(d[j] @ n)
            est.append(2 * np.pi / k * (1 + 2 * (w @ t) + 3 * (w @ n) ** 2) * c.sum())
        est = np.array(est)
        stderr = est.std(ddof=1) / np.sqrt(len(est))
        assert abs(est.mean() - exact) < 4 * stderr, (k, est.mean(), exact, stderr)


def test_mis_combined_estimator_is_unbiased():
    """Irradiance at x from a unit-radiance square 1 m above it, facing it: sampled by
    area with a skewed density (as VPLs follow flux) and by uniform sphere directions;
    the power-heuristic combination matches pi x the closed-form form factor."""
    rng = np.random.default_rng(2)
    half, h = 0.5, 1.0
    x = y = half / h
    exact = 4.0 * (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
                   + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / 2.0

    def area_pdf(p):  # density on the square, linear in u: (1 + 0.8 u / half) / area
        return (1.0 + 0.8 * p[:, 0] / half) / (2 * half) ** 2

    def integrand(p):  # L cos_x cos_y / d^2, x at the origin facing +y, the square facing -y
        d2 = np.einsum("nk,nk->n", p, p)
        return (p[:, 1] / np.sqrt(d2)) ** 2 / d2

    def eye_pdf(p):
        d = np.linalg.norm(p, axis=1)
        return eye_area_pdf(UNIFORM_SPHERE_PDF, p[:, 1] / d, d)

    n_a, n_e, runs = 64, 64, 400
    estimates = []
    for _ in range(runs):
        # strategy A: u by inverting the linear density's CDF, v uniform
        r = rng.random(n_a)
        t = (np.sqrt((1 - 0.8) ** 2 + 4 * 0.8 * r) - (1 - 0.8)) / (2 * 0.8)  # CDF inverse of (1 + 0.8 (2t - 1)) on [0, 1]
        pa = np.stack([half * (2 * t - 1), np.full(n_a, h), rng.uniform(-half, half, n_a)], 1)
        wa = mis_weights([n_a, n_e], np.stack([area_pdf(pa), eye_pdf(pa)], 1))[:, 0]
        sum_a = np.sum(wa * integrand(pa) / area_pdf(pa)) / n_a
        # strategy B: uniform directions, those that hit the square
        w = rng.normal(size=(n_e, 3))
        w /= np.linalg.norm(w, axis=1, keepdims=True)
        up = w[:, 1] > 0
        pb = w[up] * (h / w[up, 1])[:, None]
        inside = (np.abs(pb[:, 0]) <= half) & (np.abs(pb[:, 2]) <= half)
        pb = pb[inside]
        wb = mis_weights([n_a, n_e], np.stack([area_pdf(pb), eye_pdf(pb)], 1))[:, 1]
        sum_b = np.sum(wb * integrand(pb) / eye_pdf(pb)) / n_e
        estimates.append(sum_a + sum_b)
    estimates = np.array(estimates)
    stderr = estimates.std(ddof=1) / math.sqrt(runs)
    assert abs(estimates.mean() - exact) < 4.0 * stderr, (estimates.mean(), exact, stderr)
    assert stderr < 0.01 * exact


@pytest.mark.gpu
def test_glsl_weights_match_numpy(device, commands):
    rng = np.random.default_rng(3)
    n = 256
    q = np.zeros((n, 4), np.float32)
    q[:, 0] = rng.exponential(1.0, n) ** rng.uniform(-4, 4, n)
    q[:, 1] = rng.exponential(1.0, n) ** rng.uniform(-4, 4, n)
    q[:, 2] = np.where(np.arange(n) % 2, 2.0, 1.0)
    q[:4, :2] = [[np.inf, 1.0], [1.0, np.inf], [np.inf, np.inf], [0.0, 2.0]]
    geo = np.zeros((n, 4), np.float32)
    geo[:, 0], geo[:, 1], geo[:, 2] = UNIFORM_SPHERE_PDF, rng.uniform(-1, 1, n), rng.uniform(0.01, 2.0, n)
    out = run_kernel(device, commands, "tests/mis_probe.comp", np.concatenate([q, geo]), np.float32, 4 * n,
                     np.array([n], np.uint32), -(-n // 64)).reshape(n, 4)
    for beta in (1.0, 2.0):
        rows = q[:, 2] == beta
        expected = mis_weights([1.0, 1.0], q[rows, :2].astype(np.float64), beta)
        np.testing.assert_allclose(out[rows, :2], expected, rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(out[:, 2], eye_area_pdf(geo[:, 0], geo[:, 1], geo[:, 2]), rtol=1e-5)
