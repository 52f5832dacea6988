"""The light map's resolution error (rbvk.bake.resolution): the second-difference
estimate of a bilinear lookup's error between texel centres, against the lookup's true
error at random points (numpy), with and without texel noise."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.resolution import chains_variance, resolution_error, second_difference_error
from rbvk.bake.textures import dilate, with_gutter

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
        got = resolution_error(noisy, chains_variance(halves), albedo, emission, weight, solved)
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
    assert chains_variance(x[:2]).mean() == pytest.approx(0.5, rel=0.05)  # two halves: (h0 - h1)^2 / 4


def chart_lookups(field, gutter, m=400_000):
    """A 32 x 32 texel chart in a 40 x 40 atlas, its gutter filled by `gutter`: (mean
    square error of bilinear lookups at random points over the chart's whole surface,
    the texel values, which texels are known)."""
    lo, hi, size = 4, 36, 40
    rng = np.random.default_rng(2)
    x, y = rng.uniform(lo, hi, m), rng.uniform(lo, hi, m)
    cx, cy = np.meshgrid(np.arange(size) + 0.5, np.arange(size) + 0.5)
    known = np.zeros((size, size), bool)
    known[lo:hi, lo:hi] = True
    e = np.where(known, field(cx, cy), 0.0)
    g = gutter(e[..., None], known)[..., 0]
    i, j = np.floor(x - 0.5).astype(int), np.floor(y - 0.5).astype(int)
    t, s = x - 0.5 - i, y - 0.5 - j
    look = (1 - t) * (1 - s) * g[j, i] + t * (1 - s) * g[j, i + 1] + (1 - t) * s * g[j + 1, i] + t * s * g[j + 1, i + 1]
    return float(np.mean((look - field(x, y)) ** 2)), e, known


def linear(x, y):
    return 1 + 0.05 * x + 0.02 * y


def test_the_gutter_continues_a_chart_linearly():
    """Lookups between the outer texel centres and the chart's edge read the gutter: the
    written light map's gutter (with_gutter) continues a linear field exactly, to the
    corners, where a gutter holding the border value (plain dilate) misses its slope."""
    held, _, _ = chart_lookups(linear, lambda e, k: dilate(e, k))
    continued, _, _ = chart_lookups(linear, lambda e, k: with_gutter(e, k))
    assert continued < 1e-24 and held > 1e-6, (continued, held)


def border_spot(width):
    return lambda x, y: spot(width)(x - 4 + 0.3, y - 4 + 0.3)  # its peak on the chart's corner texel


@pytest.mark.parametrize("name,f", [("quadratic", lambda x, y: 1 + 0.01 * x ** 2 + 0.02 * y ** 2),
                                    ("spot at the border", border_spot(3.0)), ("wide spot at the border", border_spot(6.0))])
def test_chart_borders_count_what_the_gutter_misses(name, f):
    """Lookups over the chart's whole surface, border strips included, against the
    estimate with its border term: within 10 % in RMS for a quadratic; a hot spot at
    the border, where the one-sided difference reads the curvature beside the peak,
    within [0.75, 1.35]."""
    truth, e, known = chart_lookups(f, lambda e, k: with_gutter(e, k))
    est = second_difference_error(e[..., None], np.zeros(e.shape + (1,)), known)[known].mean()
    lo_ratio, hi_ratio = (0.9, 1.1) if name == "quadratic" else (0.75, 1.35)
    assert lo_ratio <= np.sqrt(est / truth) <= hi_ratio, (est, truth, np.sqrt(est / truth))
