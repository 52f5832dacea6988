"""The light map's resolution error (rbvk.bake.resolution): the second-difference
estimate of a bilinear lookup's error between texel centres, against the lookup's true
error at random points (numpy), with and without texel noise."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.resolution import chains_variance, halves_variance, resolution_error, second_difference_error

N = 64


def true_lookup_error(f, rng, m=200_000):
    """Mean square error of bilinear lookups between texel centres (i + 0.5) of f at
    uniformly random points of the interior cells, and the texel values."""
    x, y = rng.uniform(1.5, N - 1.5, m), rng.uniform(1.5, N - 1.5, m)
    i, j = np.floor(x - 0.5).astype(int), np.floor(y - 0.5).astype(int)
    t, s = x - 0.5 - i, y - 0.5 - j
    cx, cy = np.meshgrid(np.arange(N) + 0.5, np.arange(N) + 0.5)  # columns, rows
    e = f(cx, cy)
    look = (1 - t) * (1 - s) * e[j, i] + t * (1 - s) * e[j, i + 1] + (1 - t) * s * e[j + 1, i] + t * s * e[j + 1, i + 1]
    return float(np.mean((look - f(x, y)) ** 2)), e


def spot(width):
    return lambda x, y: 1 + 50 * np.exp(-((x - 32.3) ** 2 + (y - 31.8) ** 2) / (2 * width ** 2))


@pytest.mark.parametrize("name,f", [("quadratic", lambda x, y: 1 + 0.01 * x ** 2 + 0.02 * y ** 2),
                                    ("spot 6 texels", spot(6.0)), ("spot 3", spot(3.0)), ("spot 1.5", spot(1.5))])
def test_estimate_matches_the_lookups_true_error(name, f):
    """Exact for a quadratic (cross term included), within 5 % in RMS for hot spots down
    to a Gaussian of 1.5 texels."""
    truth, e = true_lookup_error(f, np.random.default_rng(0))
    est = second_difference_error(e[..., None], np.zeros((N, N, 1)), np.ones((N, N), bool))[2:-2, 2:-2].mean()
    assert np.sqrt(est / truth) == pytest.approx(1.0, abs=0.05 if name != "quadratic" else 1e-3)


def test_texel_noise_is_taken_off_not_counted():
    """A flat map with 5 % texel noise of known variance (two halves) has no resolution
    error: the estimate from the noisy texels stays near 0 (where ignoring the noise
    would report 0.05 sqrt(12 / 120 + 4 / 72) = 2.0 %); on a spot it stays the noiseless
    figure within 10 %."""
    rng = np.random.default_rng(3)
    albedo, emission = np.full((N, N, 3), 0.5), np.zeros((N, N, 3))
    weight, solved = np.ones((N, N)), np.ones((N, N), bool)
    for f, want in ((lambda x, y: np.ones_like(x), 0.0), (spot(3.0), None)):
        cx, cy = np.meshgrid(np.arange(N) + 0.5, np.arange(N) + 0.5)
        clean = np.repeat(f(cx, cy)[..., None], 3, axis=2)
        halves = clean[None] * (1 + 0.05 * np.sqrt(2) * rng.standard_normal((2, N, N, 3)))
        noisy = halves.mean(axis=0)
        got = resolution_error(noisy, halves_variance(halves), albedo, emission, weight, solved)
        blind = resolution_error(noisy, np.zeros_like(noisy), albedo, emission, weight, solved)
        ideal = resolution_error(clean, np.zeros_like(clean), albedo, emission, weight, solved)
        if want == 0.0:
            assert ideal == 0.0 and got < 0.006 and blind > 0.017, (got, blind)
        else:
            assert got == pytest.approx(ideal, rel=0.1), (got, ideal)


def test_resolution_error_scale_and_variances():
    """Relative to the mean outgoing radiance like lookup_error: a quadratic field E of
    mean m and albedo a gives sqrt(mean square) / m, independent of a; the variance
    helpers are those of a mean of 2 and of K estimates."""
    cx, cy = np.meshgrid(np.arange(N) + 0.5, np.arange(N) + 0.5)
    e = np.repeat((1 + 0.001 * cx ** 2)[..., None], 3, axis=2)
    ones = np.ones((N, N), bool)
    errs = [resolution_error(e, np.zeros_like(e), np.full_like(e, a), np.zeros_like(e), np.ones((N, N)), ones)
            for a in (0.2, 0.8)]
    # D_u = 0.002 everywhere inside, so the mean square is 0.002^2 / 120 over the interior columns
    inner = (N - 2) / N
    want = np.sqrt(0.002 ** 2 / 120 * inner) / e[..., 0].mean()
    assert errs[0] == pytest.approx(want, rel=1e-6) and errs[1] == pytest.approx(want, rel=1e-6)
    rng = np.random.default_rng(5)
    x = rng.standard_normal((4, 20000, 1, 1))
    assert chains_variance(x).mean() == pytest.approx(0.25, rel=0.05)
    assert halves_variance(x[:2]).mean() == pytest.approx(0.5, rel=0.05)


@pytest.mark.parametrize("name,f", [("linear", lambda x, y: 1 + 0.05 * x + 0.02 * y), ("spot at the border", spot(3.0))])
def test_chart_borders_count_the_clamped_half_texel(name, f):
    """A 32 x 32 texel chart in a 40 x 40 atlas: lookups over its whole surface, which
    beyond the outer texel centres hold the border value (the dilated gutter), against
    the estimate with its border term; a linear field has no curvature, so before the
    border term the estimate was 0: within 10 % in RMS. A hot spot on the border: the
    one-sided difference reads the slope beside the peak, 1.3x high in RMS; within
    [0.75, 1.35]."""
    lo, hi, size = 4, 36, 40
    rng = np.random.default_rng(2)
    x, y = rng.uniform(lo, hi, 400_000), rng.uniform(lo, hi, 400_000)
    cx, cy = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    shift = (lambda g: (lambda x, y: g(x - lo + 0.3, y - lo + 0.3))) if name != "linear" else (lambda g: g)
    field = shift(f)
    e = field(cx, cy)
    known = np.zeros((size, size), bool)
    known[lo:hi, lo:hi] = True
    gx, gy = np.clip(x - 0.5, lo, hi - 1), np.clip(y - 0.5, lo, hi - 1)  # clamped to the outer centres
    i, j = np.minimum(np.floor(gx).astype(int), hi - 2), np.minimum(np.floor(gy).astype(int), hi - 2)
    t, s = gx - i, gy - j
    look = (1 - t) * (1 - s) * e[j, i] + t * (1 - s) * e[j, i + 1] + (1 - t) * s * e[j + 1, i] + t * s * e[j + 1, i + 1]
    truth = np.mean((look - field(x, y)) ** 2)
    est = second_difference_error(e[..., None], np.zeros((size, size, 1)), known)[known].mean()
    lo_ratio, hi_ratio = (0.9, 1.1) if name == "linear" else (0.75, 1.35)
    assert lo_ratio <= np.sqrt(est / truth) <= hi_ratio, (est, truth)
