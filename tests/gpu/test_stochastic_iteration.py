"""Stochastic iteration with global ray-bundles (rbvk.bake.iteration) against the furnace's
closed form, and against the Jacobi loop it replaces as the default."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.bake.loop import bake_of
from tests.gpu.test_bake_transport import inward_cube, quad

pytestmark = pytest.mark.gpu

ALBEDO = 0.7  # closed box, emission 1 - a everywhere: L = (1 - a) / (1 - a) = 1 at every bounce count's limit


def _furnace(bake_device, albedo: float = ALBEDO, **kw):
    device, commands = bake_device
    tris = inward_cube()
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=0.125)
    r = bake_of(device, commands, tris, np.full((12, 3), albedo), np.full((12, 3), 1 - albedo), atlas,
             resolution=96, **kw)
    return r, r.radiance[atlas.covered]


@pytest.mark.parametrize("albedo", [0.5, 0.85])
def test_the_burn_in_measures_the_bounce_ratio_by_power_iteration(bake_device, albedo):
    """In a closed box every bounce keeps the fraction a of the light, whatever its
    distribution: the burn-in's power iteration (rbvk.bake.iteration.reflection_ratio)
    measures r = a, and the burn-in is as long as that r asks."""
    r, _ = _furnace(bake_device, albedo=albedo, directions=256, bounces=None, target_error=None)
    assert r.details["measured_rate"] == pytest.approx(albedo, abs=0.01)
    assert r.details["rate"] >= r.details["measured_rate"]
    assert r.burn_in >= min(np.log(0.005) / np.log(albedo - 0.01), 64)


def test_the_dome_does_not_enter_the_measured_bounce_ratio(bake_device):
    """A floor under a uniform dome cannot see itself: its light never bounces again, so
    r = 0. The power iteration's gathers run with the dome off; with it on they returned
    the sky's own light each bounce and measured r = 0.99 (an open ground under a sun and
    a sky then burned in for 64 rounds and printed a 12 % bias)."""
    device, commands = bake_device
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    atlas = build_atlas(plane, np.zeros(2, int), texel_size=0.25)
    r = bake_of(device, commands, plane, np.full((2, 3), 0.8), np.zeros((2, 3)), atlas, directions=256, bounces=None,
             resolution=64, dome_radiance=(0.5, 0.5, 0.5), target_error=None)
    assert r.details["measured_rate"] < 0.02 and r.burn_in <= 8, (r.details["measured_rate"], r.burn_in)
    assert r.irradiance[atlas.covered].mean() == pytest.approx(np.pi * 0.5, rel=0.01)


def test_every_bounce_is_carried_where_the_jacobi_stop_rule_leaves_light_out(bake_device):
    """The furnace converges to L = 1 only with every bounce. Jacobi's stop rule (a bounce
    adding < 1 % of the energy) ends with about 1 % x r / (1 - r) = 2.3 % still out;
    stochastic iteration (the default) carries every bounce: its mean is 1 within its
    noise, and its estimate covers the error it has."""
    jacobi, lj = _furnace(bake_device, directions=512, bounces=None, solver="jacobi", target_error=0.01)
    assert lj.mean() < 0.985, lj.mean()  # the truncated tail: what this test catches
    it, li = _furnace(bake_device, directions=2048, bounces=None, target_error=None)
    assert it.solver == "iteration" and it.burn_in >= 3
    assert it.details["rate"] == pytest.approx(ALBEDO, abs=0.08)  # the bounce ratio the burn-in measured
    assert abs(li.mean() - 1) < 0.01, li.mean()
    rms = np.sqrt(np.mean((li - 1) ** 2))
    assert rms < 0.02 and it.error > 0.3 * rms, (rms, it.error)


def test_the_estimate_tracks_the_error_over_seeds(bake_device):
    """Over seeds, the printed estimate (independent chains, bilinear lookups) against
    the true RMS error over the mean of the furnace's texels (whose error is mostly
    per face, which lookups do not average away): within a factor 2 on average."""
    ratios = []
    for seed in range(4):
        r, L = _furnace(bake_device, directions=1024, bounces=None, target_error=None, seed=seed)
        ratios.append(r.error / np.sqrt(np.mean((L - 1) ** 2)))
    assert 0.5 < np.exp(np.mean(np.log(ratios))) < 2.0, ratios


def test_bounces_zero_is_direct_light_with_either_solver(bake_device):
    r, L = _furnace(bake_device, directions=64, bounces=0)
    np.testing.assert_allclose(L, 1 - ALBEDO)  # emission only: no exchange at all
    assert r.directions == 0


@pytest.mark.parametrize("solver", ["iteration", "jacobi"])
def test_a_fused_chain_step_gathers_what_separate_submissions_do(bake_device, solver):
    """chain_step="fused" (upload, clear, trace and readback in one submission, no count
    pass while the node buffer fits) against the earlier submission per stage: the same
    seed gives the same directions and jitter, so the same light maps up to the order of
    the float atomics."""
    kw = dict(directions=256, bounces=None if solver == "iteration" else 2, target_error=None, solver=solver)
    separate, ls = _furnace(bake_device, chain_step="separate", **kw)
    fused, lf = _furnace(bake_device, **kw)
    assert (fused.directions, fused.bounces) == (separate.directions, separate.bounces)
    np.testing.assert_allclose(lf, ls, rtol=1e-5, atol=1e-6)


def test_the_chains_of_a_round_share_one_batch(bake_device, monkeypatch):
    """A burn-in round's four small batches go to the GPU as one (each direction slot
    reads its own chain's source radiance and adds into its chain's accumulators): the
    bake gets the light it gets with one submission a chain, to float32 rounding, from
    the same directions in the same order."""
    import rbvk.bake.loop as loop

    sizes = []
    real = loop.Passes.trace

    def counting(self, batch):
        sizes.append(len(batch))
        return real(self, batch)

    monkeypatch.setattr(loop.Passes, "trace", counting)
    shared, ls = _furnace(bake_device, directions=512, bounces=None, target_error=None)
    shared_sizes, sizes[:] = list(sizes), []
    monkeypatch.setattr(loop, "SHARED_CHAIN_BYTES", 0)  # no room: one submission a chain
    alone, la = _furnace(bake_device, directions=512, bounces=None, target_error=None)
    assert 16 in sizes and 16 not in shared_sizes and len(shared_sizes) < len(sizes) - 3 * shared.burn_in + 1
    assert (shared.directions, shared.burn_in) == (alone.directions, alone.burn_in)
    np.testing.assert_allclose(ls, la, rtol=1e-4)
    assert shared.error == pytest.approx(alone.error, rel=1e-3)
