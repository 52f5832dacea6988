"""The light-map bake of one atlas (`bake`), stage by stage over one BakePlan (rbvk.bake.plan):

0. **texels**: which texels this bake solves, their materials and receiving areas; the
   leak test's texel validity and each texel's sample point (rbvk.bake.texel_validity);
1. **direct light**: DistantLights by bundles along their directions, area lights by
   explicit sampling with shadow maps, each with independent replicates (its noise); the
   explicit lights' lookup error measured at probes where the cameras read the map;
2. **resolution**: the direct light's lookup error from the texel grid itself, and where
   finer texels would pay (rbvk.bake.refinement), for the caller to bake again;
3. **exchange**: radiance exchange between consecutive fragments of ray-bundles, by
   stochastic iteration (rbvk.bake.iteration: every bounce at once) or Jacobi bounces,
   until the estimate meets the target;
4. **estimate**: the exchange's noise with the resolution terms of both the direct and
   the gathered light (and where the gathered light wants finer texels too);
3'. **light probes** (with a probe grid): SH of the incident radiance at points in empty
   space, from the exchange's solution and the lights (rbvk.bake.light_probes);
5. **the maps**: invalid texels filled, outgoing radiance L = L_e + albedo / pi E.

The passes' formulas are in rbvk.bake.solver's docstring; the GPU objects one bake owns
are `Passes`, destroyed in reverse order.
"""
from __future__ import annotations

import dataclasses
import logging
import math
import time
from contextlib import ExitStack
from dataclasses import dataclass

import numpy as np

from ..bundle.geometry import BundleGeometry
from ..bundle.tracer import RayBundleTracer
from ..passes.exchange_step import ExchangeStep
from ..passes.radiance_exchange import LightmapTarget, distant_light, radiance_exchange
from .plan import BakePlan
from .resolution import chains_variance, resolution_error
from .solver import (CHAIN_STEPS, ITERATION_DIRECTIONS, JACOBI_DIRECTIONS, REPLICATES, SOLVERS, BakeResult,
                     DirectLight, Exchanged, LightSamples, Transport, _area_light, _distant_light, _jacobi,
                     _lookup_probes, _probe_light, _relative, _sub_texel, direct_share, lookup_error, per_texel)
from .stage_times import stage

log = logging.getLogger("rbvk.bake")


def bake(device, commands, plan: BakePlan, progress=None) -> BakeResult:
    """Bake irradiance and outgoing radiance into `plan.atlas` (see the module's stages).
    `progress(BakeProgress)` is called after every batch. The result holds the meshes'
    texel scales (`refine`) where the plan's refinement finds the resolution error above
    its goal, for the caller to bake again on finer texels (rbvk.bake.refinement.compose)."""
    _check(plan)
    start = time.perf_counter()
    with stage("texels"):
        texels = receiving_texels(plan)                                              # 0. texels
    with stage("passes"), Passes(device, commands, plan) as passes:
        with stage("texels"):
            transport = texel_validity(passes, plan, texels, start, progress)
        with stage("direct light"):
            direct, light_errors = direct_light(passes, plan, transport, progress)     # 1. direct light
        with stage("resolution"):
            coarse = direct_resolution(plan, transport, direct)                        # 2. resolution
        with stage("exchange"):
            exchanged = exchange(plan, transport, direct)                              # 3. exchange
        with stage("light probes"):
            probes = light_probes(passes, plan, transport, exchanged, progress)        # 3'. light probes
    with stage("estimate"):
        exchanged, again = estimate(plan, transport, direct, exchanged, coarse)        # 4. estimate
    with stage("maps"):
        result = light_maps(plan, transport, direct, exchanged, coarse, again, passes.gpu, light_errors,
                            start)                                                     # 5. maps
    result.probes = probes
    return result


def _check(plan: BakePlan) -> None:
    if plan.schedule.method not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {plan.schedule.solver!r}")
    if plan.schedule.chain_step not in CHAIN_STEPS:
        raise ValueError(f"chain_step must be one of {CHAIN_STEPS}, got {plan.schedule.chain_step!r}")


# Device memory the stochastic iteration's chains may take to share one batch: each chain
# beyond the first costs a source and two accumulators, 48 bytes a texel (a 233 x 213
# Cornell atlas: 7 MiB for all four); larger atlases take one submission a chain.
SHARED_CHAIN_BYTES = 64 << 20


def _target_chains(plan: BakePlan) -> int:
    """Chains the light-map target holds: the iteration's CHAINS where a round's small
    batches are one submission (fused chain steps) and they fit SHARED_CHAIN_BYTES."""
    from .iteration import CHAINS

    texels = plan.atlas.width * plan.atlas.height
    fits = (CHAINS - 1) * 48 * texels <= SHARED_CHAIN_BYTES
    return CHAINS if plan.schedule.method == "iteration" and plan.schedule.chain_step == "fused" and fits else 1


class Passes:
    """The GPU objects of one bake, owned here and destroyed in reverse order: the bundles'
    geometry and tracer, then (`open_target`, once the sample points are known) the
    light-map target and its passes. `trace(directions)` traces one batch with a sub-pixel
    jitter per bundle from the bake's generator, adding up the passes' GPU times."""

    def __init__(self, device, commands, plan: BakePlan):
        self.device, self.commands, self.plan = device, commands, plan
        self.rng = np.random.default_rng(plan.schedule.seed)
        self.gpu: dict[str, float] = {}
        self.geometry = self.tracer = self.target = self.exchange = self.sun = self.step = None
        self.points: np.ndarray | None = None  # the texels' centre-relative sample points (texel_validity)
        self._owned = ExitStack()

    def __enter__(self) -> "Passes":
        s, res = self.plan.surfaces, self.plan.resolution
        try:  # a pixel of margin on each side, for the sub-pixel jitter of every bundle
            self.geometry = self._owned.enter_context(BundleGeometry(
                self.device, self.commands, s.triangles, s.displacement, margin=2.0 / res, opacity=s.presence,
                opacity_textures=s.opacity_textures))
            self.tracer = self._owned.enter_context(RayBundleTracer(self.device, self.geometry, res))
        except BaseException:
            self._owned.close()
            raise
        if self.plan.sector.focus is not None:
            self.tracer.set_focus(*self.plan.sector.focus)
        return self

    def open_target(self, points: np.ndarray) -> None:
        plan, lights = self.plan, self.plan.lights
        atlas = plan.atlas
        self.target = LightmapTarget(self.device, self.commands, self.tracer, atlas.uvs, atlas.width, atlas.height,
                                     lights.dome_radiance, points, lights.dome_texture, lights.dome_world_to_texture,
                                     plan.sh_order, count_samples=plan.schedule.chain_step == "separate",
                                     chains=_target_chains(plan))
        self._owned.callback(self.target.destroy)
        self.exchange = radiance_exchange(self.target)
        self._owned.callback(self.exchange.destroy)
        self.sun = distant_light(self.target)
        self._owned.callback(self.sun.destroy)
        if plan.schedule.chain_step == "fused":
            self.step = ExchangeStep(self.target, self.exchange)
            self._owned.callback(self.step.destroy)
        self._owned.callback(self.tracer.set_consumers, [])  # first of all at the end

    def trace(self, batch: np.ndarray) -> None:
        for stat in self.tracer.trace_batch(batch, self.rng.uniform(-0.5, 0.5, (len(batch), 2))):
            for k, v in stat.gpu_ms.items():
                self.gpu[k] = self.gpu.get(k, 0.0) + v

    def __exit__(self, *exc) -> None:
        self._owned.close()


@dataclass
class Texels:
    """Stage 0's texels: materials (H, W, 3), receiving area (inf where nothing is
    present), and which texels are absent (cut away), held (a sector's far field) and
    solved (estimated by this bake)."""
    albedo: np.ndarray
    emission: np.ndarray
    area: np.ndarray
    absent: np.ndarray
    held: np.ndarray
    solved: np.ndarray


def receiving_texels(plan: BakePlan) -> Texels:
    """A surface of opacity a is present with probability a: it receives only where
    present, so its gathered sums are divided by a (its irradiance is the surface's own,
    what a renderer shades and then blends with opacity a); a texel with nothing present
    (under a cutout's cut-away part) is absent: no deposits, filled from its neighbours."""
    atlas, s = plan.atlas, plan.surfaces
    area = np.where(atlas.covered, atlas.texel_area, 1.0)
    absent = np.zeros(atlas.covered.shape, bool)
    if s.presence is not None:
        present = s.texel_presence
        if present is None:
            present = np.asarray(s.presence, float)[np.maximum(atlas.texel_triangle, 0)]
        absent = atlas.covered & (present <= 0)
        area = np.where(atlas.covered & ~absent, area * present, np.inf)
    held = np.zeros(atlas.covered.shape, bool) if plan.sector.held is None else np.asarray(plan.sector.held, bool)
    return Texels(per_texel(s.albedo, atlas), per_texel(s.emission, atlas), area, absent, held,
                  atlas.covered & ~held & ~absent)


def texel_validity(passes: Passes, plan: BakePlan, texels: Texels, start: float, progress) -> Transport:
    """The leak test's valid texels and sample points (rbvk.bake.texel_validity), then the
    light-map target at those points and the Transport every later stage shares."""
    from .progress import announce
    from .texel_validity import NEAR_PIXELS, bundle_backface_test, classify_texels, log_counts

    announce(progress, "texel validity")
    atlas, tracer, res, schedule = plan.atlas, passes.tracer, plan.resolution, plan.schedule
    if tracer.tess_level:
        log.info("tessellation level %g (longest displaced micro-edge %.3g m, bundle pixel %.3g m)",
                 tracer.tess_level, tracer.micro_edge or 0.0, 2 * passes.geometry.radius / res)
    near = NEAR_PIXELS * 2 * passes.geometry.radius / res  # the leak test's near distance
    validity = classify_texels(atlas, plan.surfaces.triangles,                          # leaks
                               bundle_backface_test(passes.device, passes.commands, tracer, schedule.seed),
                               plan.surfaces.displacement, near=near).without(texels.absent)  # and cut-away texels
    log_counts(validity, int(atlas.covered.sum()))
    area = texels.area * np.divide(validity.visible_area, atlas.texel_area, out=np.ones(texels.area.shape),
                                   where=validity.valid & (atlas.texel_area > 0))  # visible part only
    points = validity.sample_points()
    points[:, 0, :3] -= passes.geometry.center
    # each texel's own SH order in its sample point's w (the passes project onto its
    # (order + 1)^2 coefficients only): a mesh that needs less pays less
    orders = np.full(len(plan.surfaces.triangles), plan.sh_order) if plan.triangle_sh_order is None \
        else plan.triangle_sh_order
    points[:, 0, 3] = np.where(atlas.texel_triangle >= 0, np.asarray(orders)[np.maximum(atlas.texel_triangle, 0)],
                               0).ravel()
    passes.open_target(points)
    passes.points = points
    checkpoint = plan.checkpoint.part(passes.rng, passes.target) if plan.checkpoint is not None else None
    return Transport(atlas, passes.target, passes.trace, validity, texels.albedo, texels.emission, area,
                     texels.solved, texels.held, plan.sector.held_radiance, (2 * tracer.plane_radius / res) ** 2,
                     schedule.seed, start, progress, schedule.target_error, schedule.time_limit, step=passes.step,
                     view_weight=plan.view_weight, checkpoint=checkpoint)


def light_error(transport: Transport, estimates: np.ndarray) -> float:
    """A light's own lookup error from its replicates (K, ...): what the estimate will carry."""
    return lookup_error(estimates.reshape((len(estimates),) + transport.texel_emission.shape), transport.texel_albedo,
                        transport.texel_emission, transport.error_weight, transport.solved)


def direct_light(passes: Passes, plan: BakePlan, transport: Transport, progress) -> tuple[DirectLight, list]:
    """The explicitly sampled lights' irradiance with REPLICATES independent estimates
    (restored as saved with --resume), and the lookup probes of both."""
    from .interrupt import reached
    from .progress import announce

    lights, schedule, sh_order = plan.lights, plan.schedule, plan.sh_order
    shape = transport.texel_emission.shape
    direct = DirectLight(np.zeros(shape), np.zeros((REPLICATES,) + shape),
                         np.zeros(shape[:2] + ((sh_order + 1) ** 2, 3)))
    light_errors: list = []
    restored = transport.checkpoint.restore_direct() if transport.checkpoint is not None else None
    if restored is not None:  # --resume: the direct light (and the RNG after it) as saved
        direct, light_errors[:] = DirectLight(*restored[:3]), restored[3]
    elif lights.explicit:
        announce(progress, "direct light")
        errors = (lambda estimates: light_error(transport, estimates))
        if lights.distant:
            e, sh, h = _distant_light(passes.tracer, passes.target, passes.sun, lights.distant, transport.solved,
                                      schedule.target_error, passes.trace, schedule.seed, errors)
            direct = DirectLight(direct.total + e, direct.replicates + h, direct.sh + sh)
        taken = LightSamples()
        if lights.area:
            e, sh, h = _area_light(passes.device, passes.commands, passes.geometry, plan.atlas, passes.points,
                                   lights.area, schedule.target_error, passes.rng, sh_order, passes.gpu,
                                   transport.solved, light_errors, errors, record=taken)
            direct = DirectLight(direct.total + e, direct.replicates + h, direct.sh + sh)
        probe_direct_light(passes, plan, transport, taken if lights.area else None, direct)
    if transport.checkpoint is not None and restored is None:
        transport.checkpoint.save_direct(direct, light_errors)
    reached("direct")
    passes.tracer.set_consumers([passes.step or passes.exchange])
    return direct, light_errors


def probe_direct_light(passes: Passes, plan: BakePlan, transport: Transport, taken: LightSamples | None,
                       direct: DirectLight) -> None:
    """The explicitly sampled lights' lookup error where the cameras read the map
    (rbvk.bake.lookup_probes), into `transport.sub_texel`: the probes lit by the area
    lights with the texels' own samples (`taken`), and by the DistantLights with finer
    bundles along them (rbvk.bake.sun_probes)."""
    from .sun_probes import sun_probe_light

    known = transport.known
    probes = _lookup_probes(plan.atlas, plan.surfaces.triangles, transport, known, plan.surfaces.displacement,
                            plan.schedule.seed, plan.view, direct.total)
    if probes is None:
        return
    points = probes.centred(passes.geometry.center)
    lit = np.zeros((len(direct.replicates), len(points), 3))
    if taken is not None:
        lit += _probe_light(passes.device, passes.commands, passes.geometry, points, plan.lights.area, taken,
                            passes.gpu)
    if plan.lights.distant:
        lit += sun_probe_light(passes, plan.lights.distant, points, plan.schedule.seed, len(direct.replicates))
    transport.sub_texel = _sub_texel(transport, probes, direct.replicates, lit, transport.texel_albedo, known)


@dataclass
class Coarse:
    """Stage 2: the direct light's variance over its replicates, and where the plan's
    refinement wants finer texels: the meshes' patch scales (None: nowhere) and the
    resolution error at the default texels (`transport.resolution` then holds the figure
    predicted on the finer ones)."""
    variance: np.ndarray
    scales: np.ndarray | None = None
    resolution: float | None = None


def direct_resolution(plan: BakePlan, transport: Transport, direct: DirectLight) -> Coarse:
    """The direct light's lookup error from the texel grid (rbvk.bake.resolution) and the
    probes' excess; above the refinement's goal, finer texels where the curvature and the
    probes say (rbvk.bake.refinement.group_scales)."""
    known = transport.known
    variance = chains_variance(direct.replicates)
    transport.resolution = resolution_error(direct.total, variance, transport.texel_albedo, transport.texel_emission,
                                            transport.error_weight, known)
    refine, probed = plan.refine, transport.sub_texel
    if refine is None or math.hypot(transport.resolution, _relative(
            probed, direct.total, transport.texel_albedo, transport.texel_emission, transport.error_weight,
            known)) <= refine.goal:
        return Coarse(variance)
    from .refinement import group_scales

    scales, predicted = group_scales(direct.total, variance, transport.texel_albedo, transport.texel_emission,
                                     transport.error_weight, known, refine,
                                     probed=None if probed is None else probed.texel_sums)
    if not np.any(scales > 1):
        return Coarse(variance)
    coarse = Coarse(variance, scales, transport.resolution)  # the caller bakes the direct light again on finer texels
    transport.resolution = predicted
    return coarse


def exchange(plan: BakePlan, transport: Transport, direct: DirectLight) -> Exchanged:
    """The exchange loop of the plan's schedule (none with bounces=0: the estimate is then
    the direct light's lookup error, the full bake's metric)."""
    schedule = plan.schedule
    flat = schedule.bounces != 0 and nothing_to_exchange(plan, transport)
    if flat:
        log.info("nothing to exchange: every surface lies in one plane and no DomeLight lights it, so no surface "
                 "sees another; the light map is the direct light")
    if schedule.bounces == 0 or flat:
        noise = light_error(transport, direct.replicates) if plan.lights.explicit else 0.0
        return Exchanged(direct.total, noise, 0.0, 0, 0, details={"direct_noise": noise})
    if schedule.method == "iteration":
        from .iteration import stochastic_iteration

        directions = ITERATION_DIRECTIONS if schedule.directions is None else schedule.directions
        return stochastic_iteration(transport, direct, directions, plan.sh_order)
    directions = JACOBI_DIRECTIONS if schedule.directions is None else schedule.directions
    return _jacobi(transport, direct, directions, schedule.bounces, schedule.bounce_threshold, plan.sh_order)


def nothing_to_exchange(plan: BakePlan, transport: Transport) -> bool:
    """Whether the exchange would gather exactly nothing (model only what the scene
    needs): every triangle in one plane, nothing displaced, no far field held and no
    DomeLight (whose light the exchange gathers): no surface can see another, so every
    bundle line meets one fragment and exchanges with none."""
    lights, triangles = plan.lights, np.asarray(plan.surfaces.triangles, float)
    if any(lights.dome_radiance) or lights.dome_texture is not None or plan.surfaces.displacement is not None \
            or transport.held.any() or not len(triangles):
        return False
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    lengths = np.linalg.norm(normals, axis=1)
    if not np.any(lengths > 0):
        return False
    n = normals[np.argmax(lengths)] / lengths.max()
    offsets = triangles.reshape(-1, 3) @ n
    size = float(np.ptp(triangles.reshape(-1, 3), axis=0).max())
    return bool(np.ptp(offsets) <= 1e-6 * max(size, 1e-30))


def light_probes(passes: Passes, plan: BakePlan, transport: Transport, out: Exchanged, progress):
    """With the plan's probe grid: the probes lit by the exchange's solution (the texels'
    outgoing radiance) and the lights (rbvk.bake.light_probes); else None."""
    if plan.probes is None:
        return None
    from .light_probes import bake_light_probes
    from .progress import announce

    announce(progress, "light probes")
    return bake_light_probes(passes, plan, transport, transport.outgoing(transport.fill(out.irradiance)))


def estimate(plan: BakePlan, transport: Transport, direct: DirectLight, out: Exchanged,
             coarse: Coarse) -> tuple[Exchanged, np.ndarray | None]:
    """The exchange's estimate with both resolution terms: the iteration's gathered light
    read at the texel centres, the light map's lookup error from the texel grid, the
    probes' excess, and (with a refinement) the gathered light's own texel scales, merged
    into `coarse.scales`. Returns the exchange with its full error and where the exchange
    should run again on finer texels (or None)."""
    known = transport.known
    albedo, emission, weight = transport.texel_albedo, transport.texel_emission, transport.error_weight
    details = dict(out.details or {})
    variance = details.pop("variance", None)
    variance = coarse.variance if variance is None else variance
    iterated = details.pop("gathered_variance", None)  # the iteration's per-texel noise of its gathered light
    gathered_variance = variance if iterated is None else iterated
    if iterated is not None:
        # the iteration's gathered light, deposited per bundle hit, read at the texel centres
        from .texel_centres import at_texel_centres, centroid_offsets

        offsets = centroid_offsets(plan.atlas.subsample_triangle, plan.atlas.covered)
        out = dataclasses.replace(out, irradiance=direct.total + at_texel_centres(
            out.irradiance - direct.total, offsets, known, gathered_variance))
    resolution = resolution_error(out.irradiance, variance, albedo, emission, weight, known)
    sub_texel = _relative(transport.sub_texel, out.irradiance, albedo, emission, weight, known)
    if sub_texel > 0:  # what the probes found beyond the curvature term
        details["sub_texel"] = sub_texel
        log.info("the lights' light within a texel, measured at lookup probes: estimated lookup error %.3g "
                 "beyond the resolution term's", sub_texel)
        resolution = math.hypot(resolution, sub_texel)
    again = None
    if plan.refine is not None and plan.schedule.bounces != 0:  # the gathered light's own texel scales
        from .refinement import gathered_scales

        again, gathered_scale, gathered, gathered_default = gathered_scales(
            out.irradiance - direct.total, gathered_variance, out.irradiance, albedo, emission, weight, known,
            plan.refine)
        log.info("the gathered light's resolution: estimated lookup error %.3g at the default texels (goal %.3g)%s",
                 gathered_default, plan.refine.goal,
                 "; the exchange again on finer texels where it varies" if again.any() else "")
        if again.any():
            if coarse.scales is None:
                coarse.resolution, coarse.scales = transport.resolution, np.ones_like(gathered_scale)
            coarse.scales = np.maximum(coarse.scales, np.where(again, gathered_scale, 1.0))
        else:
            again = None
    if coarse.scales is not None:  # baked again on finer texels: the direct light's predicted figure (over
        # its own mean: taken to the whole light's), and the gathered light's: the default texels where it
        # is carried over, the finer ones where the exchange runs again (rbvk.bake.refinement.compose,
        # rbvk.bake.pipeline)
        share = direct_share(direct.total, out.irradiance, albedo, emission, weight, known)
        resolution = math.hypot(transport.resolution * share, gathered)
        details.update(coarse_resolution=coarse.resolution, predicted=transport.resolution,
                       gathered_resolution=gathered)
    elif resolution > 0:
        log.info("the light map's resolution: estimated lookup error %.3g (light varying within a few texels; "
                 "halving --texel-size quarters it)", resolution)
    viewed = plan.view_weight is not None and bool(np.any(np.where(transport.solved, plan.view_weight, 0.0) > 0))
    return dataclasses.replace(out, error=math.hypot(out.error, resolution),
                               details={**details, "resolution": resolution, "view_weighted": viewed}), again


def light_maps(plan: BakePlan, transport: Transport, direct: DirectLight, out: Exchanged, coarse: Coarse,
               again: np.ndarray | None, gpu: dict, light_errors: list, start: float) -> BakeResult:
    """Irradiance with the invalid texels filled, outgoing radiance, SH; with finer texels
    wanted, their scales and the gathered light alone (for rbvk.bake.refinement.compose)."""
    irradiance = transport.fill(out.irradiance)
    sh = transport.fill(direct.sh + out.sh) if plan.sh_order else None
    result = BakeResult(irradiance, transport.outgoing(irradiance), out.error, out.bounces, out.directions,
                        time.perf_counter() - start, gpu, sh, light_errors, plan.schedule.method, out.burn_in, out.details)
    if coarse.scales is not None:
        result.refine, result.gathered = coarse.scales, transport.fill(out.irradiance - direct.total)
        result.exchange_again = again
    return result


def bake_of(device, commands, *args, progress=None, **keywords) -> BakeResult:
    """`bake` of `BakePlan.of(*args, **keywords)`: the flat keyword form, for tests,
    benchmarks and one-off bakes of a bare atlas."""
    return bake(device, commands, BakePlan.of(*args, **keywords), progress)
