"""The stochastic iteration's burn-in schedule and its error estimate's arithmetic,
against geometric series and sampled covariances (no GPU)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.bake.iteration import BIAS_GOAL, burn_in_rounds, convergence_rate, remaining_bias
from rbvk.bake.solver import lookup_error


@pytest.mark.parametrize("r", [0.3, 0.6, 0.9])
def test_convergence_rate_of_a_geometric_series(r):
    """From a zero start round k holds bounces 1..k: e_k = b (1 - r^k) / (1 - r)."""
    energies = [2.0 * (1 - r ** k) / (1 - r) for k in range(1, 80)]
    assert convergence_rate(energies) == pytest.approx(r, abs=0.01)


def test_convergence_rate_is_robust_to_batch_noise():
    """Increment ratios of noisy late rounds swing widely; the estimate from the first
    round and the late mean does not (5 % noise per round, r = 0.6)."""
    rng = np.random.default_rng(1)
    r, b = 0.6, 1.0
    rates = []
    for _ in range(50):
        e = [b * (1 - r ** k) / (1 - r) * (1 + 0.05 * rng.standard_normal()) for k in range(1, 16)]
        rates.append(convergence_rate(e))
    assert abs(np.mean(rates) - r) < 0.03 and np.std(rates) < 0.05, (np.mean(rates), np.std(rates))


def test_burn_in_leaves_the_bias_goal():
    for r in (0.2, 0.5, 0.8, 0.9):
        m = burn_in_rounds(r)
        assert r ** m <= BIAS_GOAL * 1.0001 or m == 64
        assert m == 3 or r ** (m - 1) > BIAS_GOAL


def test_remaining_bias_is_the_mean_start_up_error():
    """Iterate k after the burn-in m carries r^(m + k) of the start-up error."""
    r, m, n = 0.7, 5, 9
    assert remaining_bias(r, m, n) == pytest.approx(np.mean([r ** (m + k) for k in range(n)]))
    assert remaining_bias(0.0, 3, 4) == 0.0


def _estimates(rng, k, shape, sigma, correlated):
    """k independent estimates of E = 1 whose errors are white (independent texels) or
    constant along rows (a streak)."""
    if correlated:
        noise = rng.standard_normal((k, shape[0], 1, 1)) * np.ones((1, 1, shape[1], 3))
    else:
        noise = rng.standard_normal((k,) + shape + (3,))
    return 1.0 + sigma * noise


@pytest.mark.parametrize("correlated", [False, True])
def test_lookup_error_predicts_the_bilinear_lookups_error(correlated):
    """The estimate from K samples against the error of bilinear lookups at random
    points of their mean, measured against the known answer E = 1: white noise is
    averaged down by the lookup (RMS x 2/3), a streak along rows is not."""
    rng = np.random.default_rng(7)
    shape, k, sigma = (64, 64), 4, 0.1
    albedo = np.full(shape + (3,), np.pi)  # reflected radiance = E
    solved = np.ones(shape, bool)
    ratios, factors = [], []
    for _ in range(20):
        est = _estimates(rng, k, shape, sigma, correlated)
        predicted = lookup_error(est, albedo, np.zeros_like(albedo), np.ones(shape), solved)
        mean = est.mean(axis=0)
        y, x = rng.uniform(0, shape[0] - 1, 4000), rng.uniform(0, shape[1] - 1, 4000)
        y0, x0 = np.minimum(y.astype(int), shape[0] - 2), np.minimum(x.astype(int), shape[1] - 2)
        u, v = (x - x0)[:, None], (y - y0)[:, None]
        look = ((1 - u) * (1 - v) * mean[y0, x0] + u * (1 - v) * mean[y0, x0 + 1] + (1 - u) * v * mean[y0 + 1, x0]
                + u * v * mean[y0 + 1, x0 + 1])
        measured = np.sqrt(np.mean((look - 1.0) ** 2))
        ratios.append(predicted / measured)
        factors.append(measured / (sigma / np.sqrt(k)))
    assert 0.85 < np.mean(ratios) < 1.15, np.mean(ratios)
    # white noise: lookups average four texels (RMS x 2/3); a streak along rows: about x 0.8 (only v blends)
    assert np.mean(factors) == pytest.approx(0.82 if correlated else 2 / 3, abs=0.06)


def test_lookup_error_normalises_by_the_mean_of_non_emitters():
    shape = (8, 8)
    est = np.stack([np.full(shape + (3,), 1.1), np.full(shape + (3,), 0.9)])
    albedo = np.full(shape + (3,), np.pi)
    emission = np.zeros(shape + (3,))
    emission[:4] = 100.0  # emitters: left out of the mean
    err = lookup_error(est, albedo, emission, np.ones(shape), np.ones(shape, bool))
    assert err == pytest.approx(0.1, rel=1e-6)


def test_the_source_fill_repeats_the_first_fills_choices():
    """Transport.fill_source: on the image that made its map it equals the exact
    darkest-neighbour fill; on later images each invalid texel keeps its source texel."""
    from types import SimpleNamespace

    from rbvk.bake.solver import Transport
    from rbvk.bake.texel_validity import TexelValidity

    rng = np.random.default_rng(3)
    covered = np.ones((12, 10), bool)
    covered[:, 7:] = False  # a second chart: never a source
    valid = covered & (rng.uniform(size=covered.shape) > 0.3)
    validity = TexelValidity(np.zeros((covered.size, 2, 4)), valid, np.zeros(covered.shape, int),
                             np.zeros(covered.shape))
    t = Transport(SimpleNamespace(covered=covered), *([None] * 2), validity, *([None] * 10))
    first = rng.uniform(size=covered.shape + (3,))
    np.testing.assert_array_equal(t.fill_source(first), t.fill(first))
    later = rng.uniform(size=covered.shape + (3,))
    filled = t.fill_source(later)
    todo, src = t._fill_from
    np.testing.assert_array_equal(filled.reshape(-1, 3)[todo], later.reshape(-1, 3)[src])
    assert np.all(valid.ravel()[src])  # every source a valid texel of the same chart
    np.testing.assert_array_equal(filled[valid], later[valid])


def test_exchange_goal_meets_the_target_or_stops_where_the_floor_rules():
    """The exchange's goal g makes hypot(floor, g) the target while the floor (direct
    light's noise, the map's resolution) leaves room; where it is near or above the
    target (more directions cannot help: luxtest sphere.usda's capped light samples, 2.9 %
    against 1 %, ran all 16384 directions) the goal is half the floor, but never looser
    than the target (spherewall's 6.3 % resolution floor let the indirect light stop at
    3.2 %, and it measured 6.7 %); continuous; none without a target."""
    from rbvk.bake.iteration import FLOOR_SHARE, exchange_goal

    assert exchange_goal(None, 0.5) is None
    for target, floor in ((0.01, 0.0), (0.01, 0.006), (0.02, 0.015)):
        assert math.isclose(math.hypot(floor, exchange_goal(target, floor)), target)
    assert math.isclose(exchange_goal(0.01, 0.019), 0.0095)
    assert math.isclose(exchange_goal(0.01, 0.0634), 0.01)
    edge = 0.01 * FLOOR_SHARE
    assert math.isclose(exchange_goal(0.01, edge * (1 - 1e-9)), exchange_goal(0.01, edge * (1 + 1e-9)), rel_tol=1e-6)


def test_still_climbing_sees_a_transient_and_not_noise():
    """The kept rounds' energies, the mean of four chains each scattering by 0.4: a
    geometric approach to the converged value (what `indirect`'s chains showed, 41.0 to
    43.7 over eleven rounds) is a climb after six rounds; stationary rounds are one in
    well under 1 % of trials, and a rise below TREND_LEAST of the mean is not acted on."""
    from rbvk.bake.iteration import still_climbing

    rng = np.random.default_rng(1)
    k = np.arange(6)

    def rounds(mean):  # per round: the chains' mean and the variance of that mean from their spread
        chains = mean[:, None] + rng.normal(0, 0.4, (len(mean), 4))
        return list(chains.mean(axis=1)), list(chains.var(axis=1, ddof=1) / 4)

    assert np.mean([still_climbing(*rounds(43.7 - 2.7 * 0.55 ** k)) for _ in range(200)]) > 0.95
    assert np.mean([still_climbing(*rounds(np.full(n, 43.7))) for n in (6, 12, 24) for _ in range(1000)]) < 0.01
    assert not still_climbing(list(43.7 + 0.01 * k), [1e-8] * 6)  # significant, but 0.1 % of the mean: not acted on


def test_a_round_holds_what_the_goal_still_needs_between_the_burn_in_batch_and_a_full_one():
    from rbvk.bake.iteration import BATCH, BURN_IN_BATCH, CHAINS, next_batch

    assert next_batch(0.05, None, 256) == BATCH  # no goal: full rounds
    assert next_batch(0.005, 0.15, 64) == BURN_IN_BATCH  # a loose target: the goal is met already
    # error 2x the goal after 64 directions: 4x as many in all, 192 more over the chains
    assert next_batch(0.02, 0.01, 64) == 192 // CHAINS
    assert next_batch(0.2, 0.01, 64) == BATCH  # far from it: never more than a full round
    assert all(next_batch(e, 0.01, 100) % 2 == 0 for e in (0.0101, 0.0123, 0.0150))  # even: two halves
