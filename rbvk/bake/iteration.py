"""Stochastic iteration with global ray-bundles: every bounce in one sweep of directions.

The seed's radiance exchange names Hermes et al. 2010's updating scheme, in which each
direction's exchange updates the texels' outgoing radiance at once and the next
direction carries it further. Its unbiased relative is stochastic iteration
(Szirmay-Kalos, "Stochastic iteration for non-diffuse global illumination", EG 1999):
with T* one batch of random bundle directions (E[T*] = T, the transport operator),

    G_n = T*_n (L_e + albedo / pi (E_direct + G_{n-1})),    G_0 = 0,

and E[G_n] = sum_{k<n} (T albedo / pi)^k T(...) is the solution truncated after n
bounces, so the iterates converge geometrically (ratio r, the spectral radius: about the
albedo in a closed room) and their mean over rounds after a burn-in is the irradiance
with every bounce, its noise falling as 1 / sqrt(directions). Against Jacobi (bounce k
gathers bounce k - 1 over all its directions) every direction serves every bounce, and
no bounce is left out.

Two **independent chains** take alternate batches, each with its own half of the direct
light and its own source radiance: their estimates are independent, so half their RMS
difference is the RMS error of their mean, the noise carried from one round to the next
included (today's Jacobi estimate sees only the last bounce's halves). The burn-in
leaves a bias of about r^m after m rounds; r is measured from the first rounds' energy
increments (successive bounces), m chosen so r^m <= BIAS_GOAL, and what remains enters
the estimate as a bias term.

The stages of a round, in order: **source** (each chain's outgoing radiance), **exchange**
(one batch of directions per chain), **estimate** (the chains' means and their
difference), **stop test** (target error, direction budget, time limit).

The energies of the first rounds underestimate r where a slow mode follows a bright
first bounce (a room lit through a RectLight aimed at a wall: r = 0.65 from them, while
its iterates still climbed 6 % through eleven kept rounds and the image came out 0.9 %
dark). So the burn-in also measures r directly, as power iteration does: the
reflected radiance of the chains' last iterate, which after a few rounds is mostly the
slow mode, is gathered twice more (`reflection_ratio`), and the ratio of the second
bounce's energy to the first's is r for that mode; the burn-in goes on with the larger
of the two.
"""
from __future__ import annotations

import logging
import math

import numpy as np

from ..bundle.directions import bundle_directions
from ..bundle.tracer import SLOTS
from .resolution import chains_variance
from .solver import DirectLight, Exchanged, Transport, direct_share, lookup_error

log = logging.getLogger("rbvk.bake")

# Directions a chain's burn-in batch. The burn-in's last iterates are the kept rounds'
# first sources, so their noise is carried into a short bake's mean (a deficit decays by r a
# round); it is noise, not bias: over seeds the loop is unbiased (tests/unit/
# test_iteration_unbiased.py, on a transport with a known answer) and each chain carries its
# own, so the chains' spread sees it. With 8 the carried noise of indirect at --target-error
# 0.04 (2 kept rounds) spread the image mean over seeds 0-3 by 1.3 % (seed 0, the default:
# 0.972 of the reference, 3.6 %); with 16 by 0.4 %, for 416 more directions of burn-in
# (BENCHMARKS.md sections 30 and 31).
BURN_IN_BATCH = 16
BATCH = SLOTS  # directions a chain's batch after the burn-in: one submission
BIAS_GOAL = 0.005  # r^m, the relative start-up bias left in a chain's iterate after the burn-in
MIN_BURN_IN, MAX_BURN_IN = 3, 64  # rounds
CHAINS = 4  # independent chains: their spread (3 degrees of freedom) is the error estimate
POWER_STEPS = 2  # bounces of the burn-in's reflected light that measure r (reflection_ratio)
TREND_CHECKS = (6, 12, 24)  # kept rounds after which still_climbing is asked (each ask risks a false alarm)
# still_climbing's slope significance (standard errors: a stationary chain is taken for a
# climbing one in 0.13 % of checks) and the least rise over the rounds it acts on
TREND_Z, TREND_LEAST = 3.0, 0.003
MAX_RESTARTS = 2  # times the kept rounds may join the burn-in


def convergence_rate(energies: list[float]) -> float:
    """Ratio r of successive bounces from a chain's energies after rounds 1, 2, 3, ...
    from a zero start: round 1 holds one bounce, e_1 = b, and the converged energy is
    b / (1 - r) (the dominant mode), so r = 1 - e_1 / e_inf, with e_inf the mean of the
    later half of the rounds (from round 3 on). Unlike the ratio of two increments, this
    uses the large first increment and averages the batches' noise. In [0, 0.99]."""
    if len(energies) < 3 or energies[0] <= 0:
        return 0.0
    late = np.mean(energies[max(2, len(energies) // 2):])
    return float(np.clip(1 - energies[0] / late, 0.0, 0.99)) if late > 0 else 0.0


def burn_in_rounds(rate: float) -> int:
    """Rounds after which r^m <= BIAS_GOAL."""
    if rate <= 0:
        return MIN_BURN_IN
    return int(np.clip(math.ceil(math.log(BIAS_GOAL) / math.log(rate)), MIN_BURN_IN, MAX_BURN_IN))


def reflection_ratio(t: Transport, irradiance: np.ndarray, batches: list[np.ndarray]) -> float:
    """Energy ratio of one more bounce of the light reflected from `irradiance` (H, W, 3),
    after len(batches) - 1 bounces of it (power iteration on albedo / pi times the
    gather, bounce k over the directions batches[k], the DomeLight off): the spectral
    radius r of the transport for the mode it holds. In [0, 0.99]."""
    field, energy, before = t.texel_albedo / np.pi * irradiance, 0.0, 0.0
    for dirs in batches:
        with t.target.without_dome():  # the dome would add its own light to every bounce
            halves = t.gather(t.fill_source(field), dirs)
        bounced = t.texel_albedo / np.pi * (halves[0] + halves[1]) / len(dirs)
        before, energy = t.energy(field), t.energy(bounced)
        field = bounced
    return float(np.clip(energy / before, 0.0, 0.99)) if before > 0 else 0.0


def remaining_bias(rate: float, burn_in: int, rounds: int) -> float:
    """Relative bias of the mean over `rounds` iterates after `burn_in`: the mean of
    r^(m + k), k < rounds (each iterate's start-up error)."""
    if rate <= 0 or rounds <= 0:
        return 0.0
    return rate ** burn_in * (1 - rate ** rounds) / (rounds * (1 - rate))


class _Chain:
    """One chain: its last gathered irradiance and the sum of its gathers after the
    burn-in; every chain sources the same direct light (whose own noise its replicates
    measure)."""

    def __init__(self, transport: Transport, direct: np.ndarray):
        self.t, self.direct = transport, direct
        self.last = np.zeros_like(direct)
        self.sum, self.directions = np.zeros_like(direct), 0

    def source(self) -> np.ndarray:
        """The outgoing radiance this chain's next batch exchanges."""
        return self.t.outgoing(self.t.fill_source(self.direct + self.last))

    def absorb(self, both: np.ndarray, directions: int, keep: bool) -> None:
        """The gathered sum of both halves of a batch of `directions` (a new array): the
        chain's new iterate."""
        if keep:
            self.sum += both
            self.directions += directions
        both /= directions
        self.last = both

    def gathered(self) -> np.ndarray:
        return self.sum / max(self.directions, 1)


def step_chains(t: Transport, chains: list[_Chain], dirs: list[np.ndarray], keep: bool,
                clear_sh: bool = True) -> None:
    """One round: each chain's source, the exchange of each over its own directions (one
    submission for all where they fit one, Transport.gather_chains), each chain's new
    iterate."""
    sources = [chain.source() for chain in chains]                                            # source
    gathered = t.gather_chains(sources, dirs, clear_sh, summed=True)                          # exchange
    for chain, both, d in zip(chains, gathered, dirs):
        chain.absorb(both, len(d), keep)


def stochastic_iteration(t: Transport, direct: DirectLight, directions: int, sh_order: int) -> Exchanged:
    chains = [_Chain(t, direct.total) for _ in range(CHAINS)]

    def dirs(n: int, round_: int, c: int) -> np.ndarray:
        return bundle_directions(n, t.seed * 1_000_003 + 7_919 * round_ + c + 1)

    resumed = t.checkpoint.restore_iteration(t, chains) if t.checkpoint is not None else None
    if resumed is not None:  # --resume: the burn-in and the saved rounds are done (rbvk.bake.checkpoint)
        return _rounds(t, direct, chains, dirs, directions, sh_order, **resumed)

    def burn_in_round(round_: int) -> None:
        step_chains(t, chains, [dirs(BURN_IN_BATCH, round_, c) for c in range(CHAINS)], keep=False)

    # Burn-in: small batches until the chains' start-up bias r^m is below BIAS_GOAL.
    energies, rate, burn_in = [], 0.0, MAX_BURN_IN
    for round_ in range(1, MAX_BURN_IN + 1):
        burn_in_round(round_)
        energies.append(float(np.mean([t.reflected_energy(ch.last) for ch in chains])))
        rate = convergence_rate(energies)
        burn_in = burn_in_rounds(rate) if round_ >= 3 else MAX_BURN_IN
        log.debug("burn-in round %d: energy %.6g, bounce ratio %.3f", round_, energies[-1], rate)
        t.report(round_, 0, float("nan"), "burn-in")
        if round_ >= burn_in or (t.out_of_time() and round_ >= MIN_BURN_IN):
            break
    measured = reflection_ratio(t, np.mean([ch.last for ch in chains], axis=0),
                                [dirs(BATCH, 0, CHAINS + k) for k in range(POWER_STEPS)])
    log.debug("burn-in: bounce ratio %.3f from the energies, %.3f measured", rate, measured)
    from_energies = rate
    if measured > rate:  # a slow mode the energies missed: burn in on
        rate = measured
        while round_ < burn_in_rounds(rate) and not t.out_of_time():
            round_ += 1
            burn_in_round(round_)
            t.report(round_, 0, float("nan"), "burn-in")
    burn_in = round_
    log.info("stochastic iteration: burn-in %d rounds of %d directions a chain, %d chains (bounce ratio r = %.3f, "
             "r^m = %.2g)", burn_in, BURN_IN_BATCH, CHAINS, rate, rate ** burn_in)
    return _rounds(t, direct, chains, dirs, directions, sh_order, rate=rate, burn_in=burn_in,
                   from_energies=from_energies, measured=measured, rounds=0)


def _rounds(t: Transport, direct: DirectLight, chains: list[_Chain], dirs, directions: int, sh_order: int,
            rate: float, burn_in: int, from_energies: float, measured: float, rounds: int,
            kept: list | None = None, kept_var: list | None = None, discarded: int = 0,
            restarts: int = 0, batch: int | None = None) -> Exchanged:
    """The rounds after the burn-in, from round `rounds` on (0, or a checkpoint's); `kept`
    the kept rounds' energies so far, `discarded` the directions of kept rounds dropped by
    `still_climbing` (`restarts` times); `batch` a chain's directions in the next round
    (`next_batch`)."""
    kept, kept_var = list(kept or []), list(kept_var or [])

    # Rounds of one batch a chain, every gather kept, until the estimate meets the target.
    # The direct light's noise and resolution terms are over its own mean outgoing
    # radiance; the estimate's scale is the whole light's (direct + gathered), so they are
    # taken down by the direct light's share of it (from the chains' last iterates here).
    own_noise = lookup_error(direct.replicates, t.texel_albedo, t.texel_emission, t.error_weight, t.solved) \
        if np.any(direct.replicates) else 0.0
    share = _direct_share(t, direct.total, direct.total + np.mean([ch.last for ch in chains], axis=0))
    direct_noise, resolution = own_noise * share, t.resolution * share
    floor = math.hypot(direct_noise, resolution)  # what no direction lowers
    goal = exchange_goal(t.target_error, floor)
    if t.target_error is not None and floor > t.target_error * FLOOR_SHARE:
        log.warning("the direct light's own noise (%.3g) and the light map's resolution (%.3g) leave no room for the "
                    "target error (%.3g): more directions cannot reach it; the exchange stops when its own error is "
                    "%.3g (a smaller --texel-size, or a larger target)", direct_noise, resolution, t.target_error,
                    goal)
    if batch is None:  # a fresh start: the burn-in's last iterates say how large a round to begin with
        last = np.stack([direct.total + ch.last for ch in chains])
        noise = lookup_error(last, t.texel_albedo, t.texel_emission, t.error_weight, t.solved)
        batch = next_batch(_beyond(noise, direct_noise), goal, CHAINS * BURN_IN_BATCH)
    while True:
        t.round_start(chains, dict(rate=rate, burn_in=burn_in, from_energies=from_energies, measured=measured,
                                   rounds=rounds, kept=kept, kept_var=kept_var, discarded=discarded,
                                   restarts=restarts, batch=batch))
        n = min(batch, max(2, (directions - discarded - sum(ch.directions for ch in chains)) // CHAINS))
        n += n % 2
        step_chains(t, chains, [dirs(n, burn_in + 1 + rounds, c) for c in range(CHAINS)], keep=True,
                    clear_sh=rounds == 0)
        rounds += 1
        energy = [t.reflected_energy(ch.last) for ch in chains]
        kept.append(float(np.mean(energy)))
        kept_var.append(float(np.var(energy, ddof=1) / len(energy)))
        if restarts < MAX_RESTARTS and rounds in TREND_CHECKS and still_climbing(kept, kept_var):  # not stationary
            log.info("stochastic iteration: the chains' energy still climbs through %d kept rounds (%.3g to %.3g): "
                     "they join the burn-in, the mean starts again", rounds, kept[0], kept[-1])
            discarded += sum(ch.directions for ch in chains)
            for ch in chains:
                ch.sum[:], ch.directions = 0.0, 0
            burn_in, rounds, kept, kept_var, restarts = burn_in + rounds, 0, [], [], restarts + 1
            continue
        estimates = np.stack([direct.total + ch.gathered() for ch in chains])            # estimate
        share = _direct_share(t, direct.total, estimates.mean(axis=0))
        direct_noise, resolution = own_noise * share, t.resolution * share
        noise = math.hypot(direct_noise, lookup_error(estimates, t.texel_albedo, t.texel_emission, t.error_weight,
                                                      t.solved))
        bias = remaining_bias(rate, burn_in, rounds) * _indirect_share(estimates, direct.total, t)
        error = math.hypot(noise, bias)
        done = discarded + sum(ch.directions for ch in chains)
        t.report(burn_in + rounds, done, math.hypot(error, resolution))
        exchange_error = math.hypot(_beyond(noise, direct_noise), bias)
        if (goal is not None and exchange_error <= goal and rounds >= 2) or done >= directions \
                or t.out_of_time():                                                         # stop test
            break
        batch = max(batch, next_batch(exchange_error, goal, sum(ch.directions for ch in chains)))
    irradiance = estimates.mean(axis=0)
    sh = t.target.read_sh().sum(axis=0) * t.sh_scale(done - discarded) if sh_order else 0.0
    log.info("stochastic iteration: %d rounds, %d directions, estimated error %.3g (direct light's noise %.3g, "
             "all noise %.3g, burn-in bias %.2g)", rounds, done, error, direct_noise, noise, bias)
    log.info("the estimate leaves out: the gathered light's and DomeLight's variation within one texel (the "
             "resolution term sees curvature over a few; the area and distant lights' is measured at probes), and "
             "whatever a renderer adds (edges, its own sampling)")
    gathered_variance = chains_variance(estimates)  # the chains share the direct light's total
    variance = gathered_variance + chains_variance(direct.replicates)  # of the irradiance, per texel
    return Exchanged(irradiance, error, sh, burn_in + rounds, done, burn_in,
                     {"rate": rate, "energy_rate": from_energies, "measured_rate": measured, "noise": noise,
                      "direct_noise": direct_noise, "direct_share": share, "bias": bias, "rounds": rounds, "restarts": restarts,
                      "variance": variance, "gathered_variance": gathered_variance})


def _beyond(noise: float, direct_noise: float) -> float:
    """The exchange's own part of the estimate's noise: what is left of `noise` without
    the direct light's (independent of it)."""
    return math.sqrt(max(noise ** 2 - direct_noise ** 2, 0.0))


def next_batch(error: float, goal: float | None, kept: int) -> int:
    """A chain's directions in the next round: what the estimate `error` of the `kept`
    directions says the goal still needs (the noise falls as 1 / sqrt(directions): kept
    (error / goal)^2 in all), between BURN_IN_BATCH and BATCH; without a goal, BATCH.
    The first kept round is sized from the burn-in's last iterates (a round of
    BURN_IN_BATCH each, stationary to the burn-in's r^m), so a loose target stops after
    two small rounds instead of two full ones (model only what the target needs); the
    rounds never get smaller again (`_rounds` keeps the largest): a round's host work
    costs as much as many directions on a GPU, and a noisy estimate near the goal would
    ask for many small ones."""
    if goal is None or goal <= 0:
        return BATCH
    wanted = kept * max((error / goal) ** 2 - 1.0, 0.0) / CHAINS
    n = int(np.clip(math.ceil(wanted), BURN_IN_BATCH, BATCH))
    return n + n % 2


def still_climbing(energies: list[float], variances: list[float], least: float = TREND_LEAST) -> bool:
    """Whether the kept rounds' energies (per round the chains' mean, and the variance of
    that mean from the chains' spread) still rise: their least-squares slope is more than
    TREND_Z standard errors above zero, the error from the chains' own spread (independent
    of the trend, which would inflate the residuals' scatter), and the rise it gives over
    the rounds is at least `least` of their mean. A rise means the chains were not yet
    stationary when the burn-in ended (a slow mode its ratio missed): their mean over the
    kept rounds then lies below the converged light by about half that rise."""
    e, v = np.asarray(energies, float), np.asarray(variances, float)
    if len(e) < 4 or e.mean() <= 0:
        return False
    x = np.arange(len(e)) - (len(e) - 1) / 2
    slope = float((x * (e - e.mean())).sum() / (x * x).sum())
    se = math.sqrt(max(float((x * x * v).sum()), 1e-300)) / (x * x).sum()
    return slope > TREND_Z * se and slope * (len(e) - 1) > least * e.mean()


def exchange_goal(target: float | None, floor: float) -> float | None:
    """The error the exchange's own part (its noise and bias) must reach for the whole
    estimate, hypot(floor, that part), to meet `target`; `floor` is what more directions
    cannot lower (the direct light's noise, the map's resolution). Where the floor leaves
    the exchange less than target / sqrt(5), the goal is half the floor (the whole then
    12 % above it), but no looser than the target itself: no direction is spent chasing
    the floor, and the indirect light is never worse than the target asks. Continuous."""
    if target is None:
        return None
    if floor < target * FLOOR_SHARE:
        return math.sqrt(target ** 2 - floor ** 2)
    return min(0.5 * floor, target)


FLOOR_SHARE = 2 / math.sqrt(5)  # floor / target beyond which the exchange's goal is half the floor


def _direct_share(t: Transport, direct: np.ndarray, whole: np.ndarray) -> float:
    return direct_share(direct, whole, t.texel_albedo, t.texel_emission, t.error_weight, t.solved)


def _indirect_share(estimates: np.ndarray, direct: np.ndarray, t: Transport) -> float:
    """Mean reflected radiance of the gathered (indirect) light over the mean outgoing
    radiance: the burn-in bias is a fraction of the former, the estimate relative to the
    latter."""
    mean = estimates.mean(axis=0)
    shade = t.error_weight[..., None] * t.texel_albedo / np.pi
    whole = float((shade * mean).sum() + (t.error_weight[..., None] * t.texel_emission).sum())
    return float((shade * (mean - direct)).sum() / whole) if whole > 0 else 0.0
