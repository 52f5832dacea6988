"""The whole stochastic-iteration loop (burn-in length from the measured bounce ratio,
power iteration, the climb test's restarts, the stop test on the estimate) over a
transport with a known answer: statistical tests that its result is unbiased and that
its printed error is the error it makes.

The transport is numpy's: a random form-factor matrix F between texels (rows sum to
REACH, a closed room), and a gather that sends one ray per texel and direction to the
texel F's row draws (or nowhere). Only a small patch is lit directly, as in a room whose
light faces a wall: most rays miss it, so the first bounce's gathers are heavy-tailed,
the case where a stop rule that reads the chains' own spread could stop on the lucky
(dark) draws. The answer is G = (I - A)^-1 A E_direct with A = F albedo.
"""
from __future__ import annotations

import contextlib
import functools
import math
import zlib

import numpy as np
import pytest

from rbvk.bake import iteration
from rbvk.bake.solver import DirectLight, lookup_error

H, W, PATCH, ALBEDO, REACH = 8, 16, 2, 0.73, 0.9
SEEDS = 32


class _Target:
    @contextlib.contextmanager
    def without_dome(self):
        yield

    def read_sh(self):
        return np.zeros(1)


class RandomRoom:
    """What stochastic_iteration asks of a Transport, for the room above."""

    def __init__(self, seed: int, target_error: float):
        rng = np.random.default_rng(1234)  # one room for every seed: the seed picks the directions
        n = H * W
        f = rng.uniform(0.2, 1.0, (n, n))
        np.fill_diagonal(f, 0.0)
        self.form_factors = f / f.sum(axis=1, keepdims=True) * REACH
        self.cumulative = np.cumsum(self.form_factors, axis=1)
        self.texel_albedo = np.full((H, W, 3), ALBEDO)
        self.texel_emission = np.zeros((H, W, 3))
        self.solved = np.ones((H, W), bool)
        self.weight = self.error_weight = np.ones((H, W))
        self.seed, self.target_error, self.resolution = seed, target_error, 0.0
        self.checkpoint, self.target = None, _Target()
        direct = np.zeros((n, 3))
        direct[:PATCH] = 50.0
        self.direct = direct.reshape(H, W, 3)
        a = self.form_factors * ALBEDO  # pi F x albedo / pi
        self.exact = np.linalg.solve(np.eye(n) - a, a @ direct).reshape(H, W, 3)

    def outgoing(self, irradiance):
        return self.texel_emission + self.texel_albedo / np.pi * irradiance

    def fill_source(self, image):
        return image

    def gather(self, radiance, dirs, clear_sh=True):
        """(2, H, W, 3) the summed received radiance x pi of each half of the directions:
        one ray per texel and direction, to the texel its form factors draw."""
        dirs = np.asarray(dirs)
        rng = np.random.default_rng(zlib.crc32(dirs.tobytes()))
        u = rng.uniform(size=(H * W, len(dirs)))
        hit = (self.cumulative[:, None, :] < u[..., None]).sum(axis=-1)  # == n: the ray leaves
        source = np.concatenate([radiance.reshape(-1, 3), np.zeros((1, 3))])
        got = source[hit] * np.pi
        return np.stack([got[:, 0::2].sum(axis=1), got[:, 1::2].sum(axis=1)]).reshape(2, H, W, 3)

    def reflected_energy(self, irradiance):
        return self.energy(self.texel_albedo / np.pi * irradiance)

    def gather_chains(self, sources, dirs, clear_sh=True, summed=False):
        gathered = [self.gather(s, d) for s, d in zip(sources, dirs)]
        return [g[0] + g[1] for g in gathered] if summed else gathered

    def sh_scale(self, directions):
        return 0.0

    def round_start(self, chains, state):
        pass

    def report(self, *args, **kwargs):
        pass

    def out_of_time(self):
        return False

    def energy(self, radiance):
        return abs(float((self.weight[..., None] * radiance).sum()))


@functools.lru_cache(maxsize=None)
def _bakes(target_error: float, seeds=tuple(range(SEEDS))):
    """Per seed: (gathered energy / the answer's, the bake's printed error, its actual error
    as the printed one measures it: a bilinear lookup's RMS over the mean outgoing radiance)."""
    rows = []
    for seed in seeds:
        room = RandomRoom(seed, target_error)
        direct = DirectLight(room.direct, np.zeros((4, H, W, 3)), 0.0)
        out = iteration.stochastic_iteration(room, direct, 16384, 0)
        error = out.irradiance - room.direct - room.exact
        truth = room.direct + room.exact
        actual = lookup_error(np.stack([truth + error, truth - error]), room.texel_albedo, room.texel_emission,
                              room.weight, room.solved)
        rows.append(((out.irradiance - room.direct).sum() / room.exact.sum(), out.error, actual))
    rows = np.array(rows)
    rows.flags.writeable = False
    return rows


@pytest.mark.parametrize("target_error", [0.04, 0.02])
def test_the_loop_is_unbiased_where_it_stops_on_its_own_estimate(target_error):
    """Over seeds the gathered light's mean is the answer's, within three standard errors
    and the burn-in's own bias goal; at 0.04 the bake stops after two kept rounds."""
    rows = _bakes(target_error)
    ratio, spread = rows[:, 0].mean(), rows[:, 0].std(ddof=1) / math.sqrt(len(rows))
    assert abs(ratio - 1) < 3 * spread + iteration.BIAS_GOAL, (ratio, spread)


def test_the_printed_error_is_the_error_made():
    """The estimate (four chains' spread: 3 degrees of freedom, so one bake's is off by
    up to 2x) against the actual error, as RMS over seeds: within the accuracy issue's
    factor 1.5."""
    rows = _bakes(0.02)
    printed, actual = math.sqrt(np.mean(rows[:, 1] ** 2)), math.sqrt(np.mean(rows[:, 2] ** 2))
    assert 1 / 1.5 < printed / actual < 1.5, (printed, actual)


def test_a_start_up_bias_is_seen(monkeypatch):
    """The test above has the power to see a bias: with the burn-in cut to one round (the
    chains' start-up error r^1, about 0.66 of the reflected light, enters the first kept
    rounds) the same bakes come out dark by far more than three standard errors."""
    monkeypatch.setattr(iteration, "MAX_BURN_IN", 1)
    monkeypatch.setattr(iteration, "MIN_BURN_IN", 1)
    monkeypatch.setattr(iteration, "MAX_RESTARTS", 0)
    monkeypatch.setattr(iteration, "burn_in_rounds", lambda rate: 1)
    rows = _bakes(0.04, tuple(range(8)))
    ratio, spread = rows[:, 0].mean(), rows[:, 0].std(ddof=1) / math.sqrt(len(rows))
    assert ratio < 1 - 3 * spread - iteration.BIAS_GOAL, (ratio, spread)


def test_the_direct_lights_noise_counts_on_the_whole_lights_scale():
    """The direct light's own noise (its replicates' spread) enters the estimate as an
    error over the mean of the whole light, direct and gathered, as the exchange's does:
    here the lit patch is a small share of the room's light, so an error over the direct
    light's own mean would be several times too large."""
    room = RandomRoom(0, 0.02)
    rng = np.random.default_rng(5)
    replicates = room.direct * (1 + 0.05 * rng.standard_normal((4, H, W, 3)))
    direct = DirectLight(replicates.mean(axis=0), replicates, 0.0)
    out = iteration.stochastic_iteration(room, direct, 16384, 0)
    truth = room.direct + room.exact
    # the replicates' deviations on the whole light: its lookup error over the whole's mean
    whole_scale = lookup_error(truth + (replicates - replicates.mean(axis=0)), room.texel_albedo,
                               room.texel_emission, room.weight, room.solved)
    own_scale = lookup_error(replicates, room.texel_albedo, room.texel_emission, room.weight, room.solved)
    assert own_scale > 2 * whole_scale  # the test can tell the two apart
    assert out.details["direct_noise"] == pytest.approx(whole_scale, rel=0.05)
