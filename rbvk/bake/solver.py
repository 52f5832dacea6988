"""The passes and estimators of diffuse light transport into a light-map atlas by
radiance exchange on ray-bundles; the bake's stages that use them, in order, are
rbvk.bake.loop's (over one rbvk.bake.plan.BakePlan), sharing one `Transport` (atlas,
materials, receiving areas, the light-map target and the tracer):

1. **direct light**: each DistantLight by bundles along its direction of travel (spread
   over its angular diameter), whose first hits receive its irradiance; area lights by
   explicit sampling with shadow maps; each with REPLICATES independent estimates (its noise);
2. **exchange**: consecutive fragments of ray-bundles exchange radiance
   (rbvk.passes.radiance_exchange): E = 2 pi a_pixel / (N A_texel) * sum of received
   radiance over N directions (a bundle line serves both +d and -d: each surface
   receives from the side its front faces, so N directions sample 2N of the sphere).
   The loop is stochastic iteration (rbvk.bake.iteration, every bounce at once, the
   default) or Jacobi (`_jacobi`: bounce k gathers the radiance of bounce k - 1);
3. **the maps**: invalid texels filled, outgoing radiance L = L_e + albedo / pi E.

The error estimate (`lookup_error`) is the RMS error of a bilinear lookup of reflected
radiance over the mean outgoing radiance, from independent estimates' covariance.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..bundle.directions import bundle_directions
from ..bundle.tracer import SLOTS
from ..passes.radiance_exchange import LightmapTarget
from ..vk.buffer import zero_for_compute
from .atlas import Atlas
from .resolution import chains_variance

log = logging.getLogger("rbvk.bake")


@dataclass
class BakeResult:
    irradiance: np.ndarray  # (H, W, 3) W m^-2 on each texel's front side, after the last bounce
    radiance: np.ndarray  # (H, W, 3) outgoing radiance including emission
    error: float  # estimated relative RMS error of the last bounce's irradiance
    bounces: int
    directions: int
    seconds: float
    gpu_ms: dict[str, float] = field(default_factory=dict)
    sh: np.ndarray | None = None  # (H, W, (order + 1)^2, 3) SH of incident radiance (Sloan order), when asked
    light_errors: list = field(default_factory=list)  # (area light, samples, estimated relative RMS error)
    solver: str = "jacobi"  # the exchange loop: "iteration" or "jacobi"
    burn_in: int = 0  # iteration: rounds left out of the estimate
    details: dict = field(default_factory=dict)  # iteration: bounce ratio, noise and bias parts of the estimate
    # per mesh, how many times finer its texels should be (rbvk.bake.refinement), the
    # gathered (indirect) irradiance (H, W, 3) to carry over, and the meshes (G,) bool
    # whose gathered light needs the exchange again on their finer texels
    refine: np.ndarray | None = None
    gathered: np.ndarray | None = None
    denoised: str = ""  # what denoised irradiance and SH L0 after the bake (rbvk.bake.denoise); "" for none
    exchange_again: np.ndarray | None = None
    probes: object = None  # rbvk.bake.light_probes.LightProbes, with --probes


def relative_error(estimates: np.ndarray, covered: np.ndarray) -> float:
    """Relative RMS error of the mean of K >= 2 independent estimates (K, ..., 3), over
    the covered texels: the variance of the mean, sum_k (E_k - E)^2 / (K (K - 1)) (for two
    halves RMS(E0 - E1) / 2), relative to RMS(E)."""
    x = estimates[:, covered]
    mean = x.mean(axis=0)
    scale = np.sqrt(np.mean(mean ** 2))
    variance = chains_variance(x)
    return float(np.sqrt(np.mean(variance)) / scale) if scale > 0 else 0.0


@dataclass
class DistantSource:
    """A DistantLight: unit direction *towards* the light, the irradiance it gives a
    surface facing it (W m^-2, rgb), and its angular diameter in degrees."""

    to_light: np.ndarray
    irradiance: np.ndarray
    angle_deg: float = 0.53
    samples: int = 16


@dataclass
class AreaSource:
    """An area light for explicit sampling: `draw(uv)` maps (n, 2) points of the unit
    square to points on its surface (world, (n, 3)) and their emitting normals ((n, 3);
    zero rows emit all ways), optionally with a per-sample factor ((n,) or (n, 3)): the
    ratio of the sample's radiance times its area density to the uniform L A (a
    Jacobian, a texture over its pdf; 1 when omitted, for area-preserving draws);
    `power` is radiance times area, L A (rgb): each of N samples carries factor L A / N.
    `shaping` (usd_io Shaping) scales emission by the direction's angle to the unit
    `axis` (and its IES profile by the direction in the light's world `frame`, usd_io
    Light.frame); `batch` is the samples per half and round (1 for a point light, whose
    samples are all alike)."""

    draw: object
    power: np.ndarray
    name: str = ""
    shaping: object = None
    axis: np.ndarray | None = None
    batch: int | None = None
    frame: np.ndarray | None = None

    def sample(self, uv: np.ndarray):
        """(points, normals, per-sample weight factor x power (n, 3))."""
        drawn = self.draw(uv)
        factor = drawn[2] if len(drawn) > 2 else np.ones(len(uv))
        return drawn[0], drawn[1], np.asarray(factor, float).reshape(len(uv), -1) * np.asarray(self.power, float)


def cone_directions(axis: np.ndarray, angle_deg: float, n: int, seed: int) -> np.ndarray:
    """n directions stratified over the disk of directions within angle_deg / 2 of axis."""
    from ..bundle.frame import basis_for_direction

    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    if angle_deg <= 0 or n == 1:  # a point-like sun: n copies, which the jitter spreads
        return np.repeat(axis[None], n, axis=0)
    u, v = basis_for_direction(axis)
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    r = np.sqrt((k + rng.uniform(size=n)) / n) * np.tan(np.radians(angle_deg / 2))
    phi = k * np.pi * (3 - np.sqrt(5)) + rng.uniform(0, 2 * np.pi)
    dirs = axis + r[:, None] * (np.cos(phi)[:, None] * u + np.sin(phi)[:, None] * v)
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def halton(start: int, n: int, base: int) -> np.ndarray:
    """Radical inverses of start .. start + n - 1 in `base`."""
    i = np.arange(start, start + n, dtype=np.int64)
    out, f = np.zeros(n), 1.0 / base
    while np.any(i > 0):
        out += f * (i % base)
        i //= base
        f /= base
    return out


def light_uv(start: int, n: int, shift: np.ndarray) -> np.ndarray:
    """Points start .. start + n - 1 of the 2-D Halton sequence, rotated by `shift`
    (Cranley-Patterson): consecutive batches keep filling the square evenly, so the
    estimate keeps its stratification as samples are added, and each random shift
    gives an independent estimate."""
    uv = np.stack([halton(start + 1, n, 2), halton(start + 1, n, 3)], axis=1)
    return (uv + shift) % 1.0


def _distant_light(tracer, target, sun, lights, solved, target_error, trace, seed, light_error=None):
    """Direct irradiance of DistantLights: per light, batches of 32 bundles (shadow maps)
    along directions spread over its angular diameter, each with its own sub-pixel
    jitter, until the error estimate from REPLICATES independent estimates (the even and
    odd bundles of successive batches) is below half the target (penumbrae and shadow
    edges are what needs the samples; `light_error` (K, texels, 3) -> error, by default
    relative_error). Returns (E, SH, replicates)."""
    goal = 0.5 * (target_error if target_error is not None else 0.02)
    covered = solved.ravel()
    light_error = light_error or (lambda estimates: relative_error(estimates, covered))
    total, total_sh, total_replicates = 0.0, 0.0, 0.0
    tracer.set_consumers([sun])
    for i, light in enumerate(lights):
        target.clear()
        n, batch, previous, replicates = 0, 0, 0.0, 0.0
        while n < MAX_LIGHT_SAMPLES:
            dirs = -cone_directions(light.to_light, light.angle_deg, DISTANT_BATCH, seed * 1000 + 500 + 7919 * i + n)
            target.set_light_irradiance(np.asarray(light.irradiance))
            trace(dirs)
            n += DISTANT_BATCH
            sums = target.read()[..., :3]
            if not batch:
                replicates = np.zeros((REPLICATES,) + sums.shape[1:])
            for half in (0, 1):  # this batch's even and odd bundles: replicates 2b and 2b + 1 (mod K)
                replicates[(2 * batch + half) % REPLICATES] += sums[half] - (previous[half] if batch else 0.0)
            previous, batch = sums, batch + 1
            if 2 * batch % REPLICATES == 0 \
                    and light_error(replicates.reshape(REPLICATES, -1, 3) / (n / REPLICATES)) <= goal:
                break
        log.debug("distant light %d: %d bundles", i, n)
        replicates /= n / REPLICATES  # each bundle adds E cos to the texels it lights
        total = total + replicates.mean(axis=0)
        total_replicates = total_replicates + replicates
        if target.sh_order:
            total_sh = total_sh + target.read_sh().sum(axis=0) / n
    return total, total_sh, total_replicates


LIGHT_BATCH = 64
MAX_LIGHT_SAMPLES = 8192  # per light: REPLICATES sets of 2048 (a set's QMC error falls faster than 1 / sqrt(n))
# Independent estimates of each light's direct irradiance (randomly shifted QMC sets, or
# bundle subsets), whose spread is its noise: with two, the estimate had one degree of
# freedom over the whole map (one random shift against another) and the stop at the first
# batch where the two happened to agree left errors 6x the estimate (a RectLight on a wall).
REPLICATES = 4
DISTANT_BATCH = LIGHT_BATCH // 2  # bundles: REPLICATES / 2 batches (even and odd bundles) before the first test


@dataclass
class LightSamples:
    """The area lights' samples of one direct pass, so another set of points can be lit
    with the very same ones (rbvk.bake.lookup_probes): per light its replicates' shifts
    (K, 2) and samples per replicate; the shadow maps' face and the texel size."""
    shifts: list = field(default_factory=list)
    counts: list = field(default_factory=list)
    face: int = 0
    texel: float = 0.0


def _area_light(device, commands, geometry, atlas: Atlas, points: np.ndarray, lights, target_error,
                rng, sh_order: int = 0, gpu: dict | None = None, solved: np.ndarray | None = None,
                errors: list | None = None, light_error=None, record: LightSamples | None = None,
                replay: LightSamples | None = None):
    """Direct irradiance (H, W, 3) of the area lights by explicit sampling at the texels'
    centre-relative sample `points` (atlas.texel_points): per light, REPLICATES
    independently shifted Halton sequences, extended in rounds of 2 x 64 samples until
    the error estimate from their spread of that light's irradiance is below half the
    target (or MAX_LIGHT_SAMPLES). Returns (E, SH of incident radiance or 0, the replicates
    (K, H, W, 3)); `errors` receives (light name, samples, estimated error) per light,
    the error by `light_error` ((K, texels, 3) -> error: the bake's lookup error over the
    mean; by default relative_error). The shadow pass has two accumulators; replicate k
    uses k mod 2, its own part the difference of that accumulator's sums around its run.
    `record` receives the samples taken; with `replay` (an earlier pass's record) the
    points get exactly those samples, and `rng` and `target_error` are not used."""
    from ..passes.area_light import FACE, MIN_FACE, footprint_face

    covered = (atlas.covered if solved is None else solved).ravel()
    light_error = light_error or (lambda estimates: relative_error(estimates, covered))
    texel = float(np.sqrt(np.median(atlas.texel_area[atlas.covered]))) if atlas.covered.any() else 0.01
    goal = 0.5 * (target_error if target_error is not None else 0.02)
    total = np.zeros((atlas.height * atlas.width, 3))
    total_replicates = np.zeros((REPLICATES, atlas.height * atlas.width, 3))
    total_sh = np.zeros((atlas.height * atlas.width, (sh_order + 1) ** 2, 3))
    if replay is not None:
        face, texel = replay.face, replay.texel
    else:
        face = footprint_face(texel, _light_reach(lights, points[covered, 0, :3] + geometry.center), device,
                              MIN_FACE if geometry.opacity is None else FACE)
    shadow = _shadow_pass(device, commands, geometry, points, face, sh_order)
    if record is not None:
        record.face, record.texel = shadow.face, texel
    log.debug("area-light shadow maps: %d^2 a face (light-map texel %.3g m)", shadow.face, texel)
    with shadow:
        for index, light in enumerate(lights):
            shadow.clear()
            shifts = rng.uniform(size=(REPLICATES, 2)) if replay is None else replay.shifts[index]
            point = light.batch == 1  # every sample the same point: one, nothing to average
            runs = 1 if point else REPLICATES
            n, batch = 0, max(1, 2 * (light.batch or LIGHT_BATCH) // REPLICATES)  # samples per replicate
            replicates, sums = np.zeros_like(total_replicates), np.zeros((2,) + total.shape)
            while runs * n < MAX_LIGHT_SAMPLES:
                for k in range(runs):
                    y, normals, weights = light.sample(light_uv(n, batch, shifts[k]))
                    y = y - geometry.center
                    far = float((np.linalg.norm(y, axis=1).max() + geometry.radius) * 1.01)
                    before = sums[k % 2]
                    sums = shadow.run(y, normals, weights, bias=1e-4 * texel, near=1e-4 * geometry.radius,
                                      far=far, half=k % 2, shaping=(light.shaping, light.axis), frame=light.frame)
                    replicates[k] += sums[k % 2] - before
                n += batch
                if point:
                    replicates[1:] = replicates[0]
                if (n >= replay.counts[index]) if replay is not None else light_error(replicates / n) <= goal:
                    break
            if record is not None:
                record.shifts.append(shifts)
                record.counts.append(n)
            estimates = replicates / n
            if errors is not None:
                error = light_error(estimates)
                log.debug("area light %s: %d samples, estimated error %.3g", light.name, runs * n, error)
                errors.append((light.name, runs * n, error))
            total += estimates.mean(axis=0)
            total_replicates += estimates
            if sh_order:
                total_sh += shadow.read_sh().sum(axis=0) / (runs * n)
        if gpu is not None:
            gpu["area_light"] = gpu.get("area_light", 0.0) + shadow.gpu_ms
    shape = (atlas.height, atlas.width)
    return (total.reshape(shape + (3,)), (total_sh.reshape(shape + total_sh.shape[1:]) if sh_order else 0.0),
            total_replicates.reshape((REPLICATES,) + shape + (3,)))


def _shadow_pass(device, commands, geometry, points: np.ndarray, face: int, sh_order: int):
    """The area lights' AreaLightPass with `face`-edge shadow maps or, where device memory
    refuses them, with maps of half the edge (a quarter of the memory), down to MIN_FACE,
    with a warning; below that OutOfDeviceMemory goes on to the bake's sectors. A smaller
    map is not a wrong one: it only nominates the blocker candidates that area_light.comp
    tests exactly, so what changes is the blockers a coarser map's texel can miss (those
    smaller than it), and the time."""
    from ..passes.area_light import MIN_FACE, AreaLightPass
    from ..vk.errors import OutOfDeviceMemory

    while True:
        try:
            with device.released_on_error():  # a pass refused half way frees what it had
                return AreaLightPass(device, commands, geometry, points, face=face, sh_order=sh_order)
        except OutOfDeviceMemory as exc:
            smaller = face // 2 // 8 * 8
            if smaller < MIN_FACE:
                raise
            log.warning("out of device memory for the area lights' %d^2 shadow-map faces (%s): drawing them at "
                        "%d^2 (blockers smaller than a map texel may be missed)", face, exc, smaller)
            face = smaller


def points_atlas(m: int, texel: float):
    """What _area_light reads of an atlas, for `m` receiver points that are not texels (one
    row of covered "texels" of side `texel`, which sets the shadow maps' size and bias)."""
    from types import SimpleNamespace

    return SimpleNamespace(covered=np.ones((1, m), bool), texel_area=np.full((1, m), texel ** 2), height=1, width=m)


def _probe_light(device, commands, geometry, points: np.ndarray, lights, samples: LightSamples,
                 gpu: dict | None = None) -> np.ndarray:
    """(K, M, 3) the replicates' irradiance at the centre-relative `points` (M, 2, 4) from
    exactly the area-light samples of an earlier pass (`samples`)."""
    m = len(points)
    replicates = _area_light(device, commands, geometry, points_atlas(m, samples.texel), points, lights, None, None,
                             gpu=gpu, replay=samples)[2]
    return replicates.reshape(len(replicates), m, 3)


def _relative(sub_texel: SubTexel | None, irradiance: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
              weight: np.ndarray, known: np.ndarray) -> float:
    """The probes' lookup error beyond the curvature term over the mean outgoing radiance
    of `irradiance` (rbvk.bake.solver.lookup_error's scale); 0 without probes."""
    if sub_texel is None or sub_texel.square <= 0:
        return 0.0
    mean = mean_outgoing(irradiance, reflecting(albedo, irradiance, known), emission, weight, known)
    return math.sqrt(sub_texel.square) / mean if mean > 0 else 0.0


def _lookup_probes(atlas: Atlas, triangles: np.ndarray, transport, known: np.ndarray, displacement, seed: int,
                   view, irradiance: np.ndarray):
    """The explicit lights' lookup probes (rbvk.bake.lookup_probes): the error cameras'
    pixels where `view` (rbvk.bake.view_weights.View) has them, drawn more often where the
    lights' reflected light (from their `irradiance` (H, W, 3)) jumps between texels,
    else points over the `known` texels by the estimate's weights; from their own
    generator (the bake's stays as it was)."""
    from .lookup_probes import draw_probes, jumps, pixel_probes

    skip = None if displacement is None else displacement.mask(len(triangles))
    rng = np.random.default_rng([seed, 0x9E37])
    if view is not None and len(view.pixel_weight):
        reflected = transport.fill(irradiance) * transport.texel_albedo / np.pi
        return pixel_probes(atlas, triangles, view.pixels, view.pixel_weight, known, rng, skip,
                            jumps(reflected, atlas.covered))
    return draw_probes(atlas, triangles, transport.error_weight, known, transport.validity.mask, rng, skip)


@dataclass
class SubTexel:
    """What the lookup probes found (rbvk.bake.lookup_probes): `square` the area lights'
    weighted mean square lookup error beyond the curvature term's (at least 0,
    unnormalised), `texel_sums` (H*W,) each probe's squared error (rgb summed) added into
    the texel it was drawn in, scaled so that their sum over any texels estimates those
    texels' sum of weight times squared error (rbvk.bake.refinement.MeshErrors' units)."""
    square: float
    texel_sums: np.ndarray


def _sub_texel(transport, probes, replicates: np.ndarray, lit: np.ndarray, albedo: np.ndarray,
               known: np.ndarray) -> SubTexel:
    """The probes' lookup error of the area lights' replicates (K, H, W, 3) against the
    curvature term's of the same light (rbvk.bake.resolution)."""
    from .lookup_probes import probe_squares
    from .resolution import resolution_square
    from .textures import with_gutter

    covered = transport.atlas.covered
    maps = np.stack([with_gutter(transport.fill(r), covered) for r in replicates])
    squares = probe_squares(maps, lit, probes, albedo)
    measured = float(squares.mean() / 3)
    albedo = reflecting(albedo, replicates.mean(axis=0), known)
    curvature = resolution_square(replicates.mean(axis=0), chains_variance(replicates), albedo,
                                  transport.error_weight, known)
    log.debug("lookup probes: %d of %d points, mean square lookup error %.3g, curvature term's %.3g",
              probes.count, probes.per, measured, curvature)
    weight = float(np.where(known, transport.error_weight, 0.0).sum())
    sums = np.bincount(probes.home, squares, covered.size) * weight / len(squares)
    return SubTexel(max(measured - curvature, 0.0), sums)


def _light_reach(lights, receivers: np.ndarray) -> float:
    """The farthest any receiver (n, 3) lies from any light's surface (from a 4 x 4 grid
    of points on each light and the corners of the receivers' bounding box)."""
    if not len(receivers):
        return 0.0
    lo, hi = receivers.min(axis=0), receivers.max(axis=0)
    corners = np.array([[(lo, hi)[(k >> a) & 1][a] for a in range(3)] for k in range(8)])
    grid = (np.stack(np.meshgrid(np.arange(4), np.arange(4)), -1).reshape(-1, 2) + 0.5) / 4
    reach = 0.0
    for light in lights:
        y = np.asarray(light.draw(grid)[0], float)
        reach = max(reach, float(np.linalg.norm(corners[:, None] - y[None], axis=-1).max()))
    return reach


def per_texel(values, atlas: Atlas) -> np.ndarray:
    """(H, W, 3) per-texel values from per-triangle (T, 3) or per-texel (H, W, 3) ones."""
    values = np.asarray(values, float)
    if values.ndim == 2:
        values = values[np.maximum(atlas.texel_triangle, 0)]
    return np.where(atlas.covered[..., None], values, 0.0)


@dataclass
class BakeProgress:
    bounce: int  # Jacobi: the bounce; stochastic iteration: the round (one batch per chain)
    directions: int
    error: float
    elapsed: float
    stage: str = "exchange"  # stochastic iteration's "burn-in" or "exchange" (a round), Jacobi's "bounce"


@dataclass
class Transport:
    """What every exchange loop shares, built once per bake: the texels it solves, their
    materials and receiving areas, the light-map target and the tracer behind it.

    `gather(radiance, dirs)` uploads the texels' outgoing radiance, traces one batch of
    directions and returns each half's summed received radiance times 2 pi a_pixel /
    A_texel, (2, H, W, 3): divided by the directions of a half it is that half's
    irradiance estimate (a bundle line serves +d and -d, so N directions sample 2N of the
    sphere: weight 4 pi / 2N)."""

    atlas: Atlas
    target: LightmapTarget
    trace: object
    validity: object
    texel_albedo: np.ndarray
    texel_emission: np.ndarray
    area: np.ndarray  # receiving area of each texel (visible, present part); inf where none
    solved: np.ndarray  # (H, W) the texels this bake estimates
    held: np.ndarray
    held_radiance: np.ndarray | None
    pixel_area: float
    seed: int
    start: float
    progress: object = None
    target_error: float | None = None
    time_limit: float | None = None
    _fill_from: tuple | None = None  # fill_source's (invalid texels, the valid texel each takes)
    _weight: np.ndarray | None = None  # `weight`, computed once
    _scale: np.ndarray | None = None  # `_gather_scale`, computed once
    _reflectance: np.ndarray | None = None  # `reflectance`, computed once
    _any_held: bool | None = None  # `any_held`, computed once
    step: object = None  # the tracer's ExchangeStep (rbvk.passes.exchange_step); None: separate submissions
    resolution: float = 0.0  # the direct light's resolution error (rbvk.bake.resolution): no direction lowers it
    sub_texel: SubTexel | None = None  # what the lookup probes found (rbvk.bake.lookup_probes)
    view_weight: np.ndarray | None = None  # (H, W) the texels' share of the cameras' images (rbvk.bake.view_weights)
    checkpoint: object = None  # rbvk.bake.checkpoint.Part: what --resume restores; None: nothing saved

    @property
    def reflectance(self) -> np.ndarray:
        """(H, W, 3) albedo / pi: reflected radiance per irradiance (computed once)."""
        if self._reflectance is None:
            self._reflectance = self.texel_albedo / np.pi
        return self._reflectance

    def outgoing(self, irradiance: np.ndarray) -> np.ndarray:
        """Outgoing radiance L = L_e + albedo / pi E (diffuse), far-field texels held."""
        radiance = self.reflectance * irradiance
        radiance += self.texel_emission
        return np.where(self.held[..., None], self.held_radiance, radiance) if self.any_held else radiance

    @property
    def any_held(self) -> bool:
        if self._any_held is None:
            self._any_held = bool(self.held.any())
        return self._any_held

    def fill(self, image: np.ndarray) -> np.ndarray:
        from .texel_validity import fill_invalid

        return fill_invalid(image, self.validity, self.atlas.covered)

    def fill_source(self, image: np.ndarray) -> np.ndarray:
        """`fill` for an iteration's source radiance, at the cost of one gather: each
        invalid texel takes the valid texel that `fill` chose for it the first time (the
        darkest-neighbour choice of the first image, kept), not a new ring-by-ring
        dilation every batch."""
        todo = self.atlas.covered & ~self.validity.valid
        if not todo.any():
            return image
        if self._fill_from is None:
            index = np.arange(todo.size, dtype=float).reshape(todo.shape + (1,))
            chosen = self.fill(np.concatenate([image, index], axis=-1))[..., -1]
            self._fill_from = (np.flatnonzero(todo), chosen[todo].astype(np.int64))
        out = image.reshape(-1, image.shape[-1]).copy()
        out[self._fill_from[0]] = out[self._fill_from[1]]
        return out.reshape(image.shape)

    def gather(self, radiance: np.ndarray, dirs: np.ndarray, clear_sh: bool = True,
               summed: bool = False) -> np.ndarray:
        """`summed`: the two halves' sum (H, W, 3) instead of the halves (gather_chains)."""
        if self.step is None:  # chain_step="separate": upload, clear, trace, read back
            self.target.set_radiance(radiance)
            self.target.clear(sh=clear_sh)
            self.trace(dirs)
            halves = self.target.read()[..., :3] * self._gather_scale()
            return halves[0] + halves[1] if summed else halves
        return self._gather_batch([radiance], [dirs], clear_sh, summed)[0]

    def gather_chains(self, sources: list[np.ndarray], dirs: list[np.ndarray], clear_sh: bool = True,
                      summed: bool = False) -> list:
        """`gather` of each chain's source radiance over its own directions (equal
        counts), in one batch where the target holds that many chains and the batch
        fits one submission (the burn-in's small batches: one submission a round instead
        of one a chain, the host's wait and the GPU's idle start paid once); else chain
        by chain. A list of (2, H, W, 3); `summed`: of (H, W, 3), the two halves' sum
        (what stochastic iteration keeps), added in the readback's float32 before the
        scale (half the host's work on it)."""
        n = len(dirs[0])
        if self.step is None or len(sources) > self.target.chains or n * len(dirs) > SLOTS \
                or any(len(d) != n for d in dirs):
            return [self.gather(s, d, clear_sh and c == 0, summed) for c, (s, d) in enumerate(zip(sources, dirs))]
        return self._gather_batch(sources, dirs, clear_sh, summed)

    def _gather_batch(self, sources: list[np.ndarray], dirs: list[np.ndarray], clear_sh: bool,
                      summed: bool = False) -> list:
        """One submission of the step (it uploads, clears and reads back around the
        batch): chain c's source and directions in slots c n .. c n + n - 1."""
        for c, source in enumerate(sources):
            self.step.set_source(source, c)
        if clear_sh and self.target.sh is not None:
            zero_for_compute(self.target.commands, "exchange/clear_sh", self.target.sh)
        self.target.set_chain_slots(len(dirs[0]) if len(sources) > 1 else 0)
        try:
            self.trace(np.concatenate(dirs))
        finally:
            self.target.set_chain_slots(0)
        # new arrays: the readback is the next batch's
        received = self.step.received(len(sources))[..., :3]
        if summed:
            return list((received[:, 0] + received[:, 1]) * self._gather_scale()[0])
        return list(received * self._gather_scale())

    def _gather_scale(self) -> np.ndarray:
        """(1, H, W, 1) 2 pi a_pixel / A_texel (the class docstring), computed once."""
        if self._scale is None:
            self._scale = (2 * np.pi * self.pixel_area / self.area)[None, ..., None]
        return self._scale

    def sh_scale(self, directions: int) -> np.ndarray:
        """Factor (H, W, 1, 1) turning the SH accumulators' sum over both halves into the
        SH of incident radiance after `directions` directions."""
        return (2 * np.pi * self.pixel_area / directions / self.area)[..., None, None]

    def round_start(self, chains, state: dict) -> None:
        """Stochastic iteration's hook before each round after the burn-in: the state to
        resume from (saved at the first, then every few seconds), and the test suite's
        interruption point (rbvk.bake.interrupt)."""
        from .interrupt import reached

        if self.checkpoint is not None:
            self.checkpoint.save_iteration(self, chains, state, force=state["rounds"] == 0)
        reached("exchange")

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def out_of_time(self) -> bool:
        return self.time_limit is not None and self.elapsed() >= self.time_limit

    def report(self, bounce: int, directions: int, error: float, stage: str = "exchange") -> None:
        if self.progress is not None:
            self.progress(BakeProgress(bounce, directions, error, self.elapsed(), stage))

    @property
    def known(self) -> np.ndarray:
        """(H, W) the texels whose light this bake knows: solved here and valid (not inside
        geometry, where the light is filled from neighbours)."""
        return self.solved & self.validity.valid

    @property
    def weight(self) -> np.ndarray:
        """(H, W) texel area over the solved texels, 0 elsewhere: the estimates' weights."""
        if self._weight is None:
            self._weight = np.where(self.solved, self.atlas.texel_area, 0.0)
        return self._weight

    @property
    def error_weight(self) -> np.ndarray:
        """(H, W) the error estimates' texel weights: the cameras' view (`view_weight`)
        where the bake has one that sees a solved texel, else `weight` (area)."""
        if self.view_weight is not None and np.any(np.where(self.solved, self.view_weight, 0.0) > 0):
            return np.where(self.solved, self.view_weight, 0.0)
        return self.weight

    def energy(self, radiance: np.ndarray) -> float:
        """Area-weighted radiance sum over the solved texels (a bounce's energy)."""
        return abs(float(np.einsum("hw,hwc->", self.weight, radiance)))

    def reflected_energy(self, irradiance: np.ndarray) -> float:
        """`energy` of the radiance albedo / pi E reflects, without building it."""
        return abs(float(np.einsum("hw,hwc,hwc->", self.weight, self.reflectance, irradiance)))


@dataclass
class DirectLight:
    """Direct irradiance of the explicitly sampled lights: total (H, W, 3), REPLICATES
    independent estimates (K, H, W, 3) whose spread is its noise, and its SH."""

    total: np.ndarray
    replicates: np.ndarray
    sh: np.ndarray | float

    def halves(self) -> np.ndarray:
        """(2, H, W, 3): the means of the even and of the odd replicates (for Jacobi's
        two-halves estimate, which adds them to each bounce's halves)."""
        return np.stack([self.replicates[0::2].mean(axis=0), self.replicates[1::2].mean(axis=0)])


@dataclass
class Exchanged:
    """What an exchange loop hands back: irradiance (unfilled), the error estimate, SH of
    the gathered light (or 0), bounces or rounds, directions, burn-in rounds and the
    estimate's parts."""

    irradiance: np.ndarray
    error: float
    sh: np.ndarray | float
    bounces: int
    directions: int
    burn_in: int = 0
    details: dict = field(default_factory=dict)


SOLVERS = ("iteration", "jacobi")
CHAIN_STEPS = ("fused", "separate")


ITERATION_DIRECTIONS = 16384
JACOBI_DIRECTIONS = 4096


def _jacobi(transport: Transport, direct: DirectLight, directions: int, bounces: int | None,
            bounce_threshold: float, sh_order: int) -> Exchanged:
    """Jacobi iteration (kept for comparison, and for an exact bounce count): bounce k
    gathers L_{k-1} over batches of up to 64 directions until it has `directions`, its
    two-halves estimate is below the target, or time is up; L_k = L_e + albedo / pi E_k.
    Without `bounces`, until a bounce adds less than `bounce_threshold` of the energy.

    The estimate is the last bounce's two halves (lookup_error) and the light not yet
    gathered: after bounce k, about what bounce k added times r / (1 - r), r the ratio
    of the last two bounces' energies (with a bounce ratio near 0.7, a 1 % step leaves
    over 2 % out); the noise carried over from earlier bounces is not in it."""
    t = transport

    def noise(halves):
        return lookup_error(halves, t.texel_albedo, t.texel_emission, t.error_weight, t.solved)

    radiance = t.outgoing(t.fill(direct.total))
    direct_halves = direct.halves()
    error = noise(direct_halves) if np.any(direct_halves) else 0.0
    irradiance, sh, done, bounce, steps, tail = direct.total, 0.0, 0, 0, [], 0.0
    for bounce in range(1, (bounces if bounces is not None else 32) + 1):
        sums, done, batch = 0.0, 0, 0
        while done < directions:
            n = min(SLOTS, directions - done)
            n += n % 2  # equal halves
            sums = sums + t.gather(radiance, bundle_directions(n, t.seed * 1_000_003 + bounce * 10_007 + batch),
                                   clear_sh=batch == 0)  # SH sums over the bounce's batches
            done, batch = done + n, batch + 1
            halves = sums / (done / 2) + direct_halves
            error = math.hypot(noise(halves), tail)
            t.report(bounce, done, error, "bounce")
            if (t.target_error is not None and error <= t.target_error) or t.out_of_time():
                break
        irradiance = 0.5 * (halves[0] + halves[1])
        if sh_order:
            sh = t.target.read_sh().sum(axis=0) * t.sh_scale(done)
        previous, radiance = radiance, t.outgoing(t.fill(irradiance))
        # Energy a bounce adds (area-weighted radiance sums), not per-texel change,
        # which the gathering noise keeps above any small threshold.
        change, total = t.energy(radiance - previous), t.energy(radiance)
        steps.append(change)
        if len(steps) >= 3 and steps[-2] > 0 and total > 0:  # (bounce 1 adds the direct light's reflection)
            r = min(steps[-1] / steps[-2], 0.99)
            tail = change * r / (1 - r) / total
        error = math.hypot(noise(halves), tail)
        if t.out_of_time():
            break
        if bounces is None and (total == 0 or change <= bounce_threshold * total):
            break
    return Exchanged(irradiance, error, sh, bounce, done, details={"tail": tail})


def lookup_error(estimates: np.ndarray, albedo: np.ndarray, emission: np.ndarray, weight: np.ndarray,
                 solved: np.ndarray) -> float:
    """The error of the light map as a renderer sees it: RMS over the surfaces (texel
    `weight`, e.g. area) of the error of a bilinear lookup of reflected radiance
    albedo / pi E at a uniformly random point, over the mean outgoing radiance of the
    non-emitting texels (the headline metric's normalisation: RMSE over the mean).

    `estimates` (K, H, W, 3), K >= 2, are independent estimates of E; their mean's error
    covariance is estimated by cov_ij = sum_k (x_ki - m_i)(x_kj - m_j) / (K (K - 1)). A
    lookup at (u, v) in a cell of corners i weighs them w_i(u, v) (bilinear), and
    E_uv[(sum w_i e_i)^2] = sum_ij E[w_i w_j] cov_ij, with E[w_i w_j] = (1/3 or 1/6
    along u) x (1/3 or 1/6 along v): 1/9 for i = j, 1/18 for edge neighbours, 1/36
    diagonal ones. Noise independent from texel to texel is thus averaged down
    (variance x 4/9) and noise correlated over neighbours (a direction's streak) is not.
    Cells with an unsolved corner (chart borders) count their texels alone. Where
    nothing reflects (albedo 0), the error of the irradiance itself."""
    k = len(estimates)
    mean_e = estimates.mean(axis=0)
    albedo = reflecting(albedo, mean_e, solved)
    # (H, W, K * 3): each texel's deviations contiguous, so the dot products below run
    # over one short inner axis (strided chains-first views cost einsum 3x); float32, as
    # the estimates come from the GPU: an error estimate needs no more digits, and the
    # dots over half the bytes take 0.6 of the time
    scale = (albedo / (np.pi * np.sqrt(k * (k - 1)))).astype(np.float32)
    dev = np.empty(mean_e.shape[:2] + (k, mean_e.shape[-1]), np.float32)
    for c in range(k):
        np.multiply(estimates[c] - mean_e, scale, out=dev[:, :, c], casting="same_kind")
    dev = dev.reshape(mean_e.shape[:2] + (-1,))

    def dot(a, b):  # over chains and channels, without the product's temporary
        return np.einsum("...j,...j->...", a, b)

    var = dot(dev, dev)  # single texels: the fallback
    cell = solved[:-1, :-1] & solved[1:, :-1] & solved[:-1, 1:] & solved[1:, 1:]
    c00, c01, c10, c11 = dev[:-1, :-1], dev[:-1, 1:], dev[1:, :-1], dev[1:, 1:]
    bilinear = ((dot(c00, c00) + dot(c01, c01) + dot(c10, c10) + dot(c11, c11)) / 9
                + (dot(c00, c01) + dot(c10, c11) + dot(c00, c10) + dot(c01, c11)) / 9
                + (dot(c00, c11) + dot(c01, c10)) / 18)
    var[:-1, :-1] = np.where(cell, bilinear, var[:-1, :-1])
    w = np.where(solved, weight, 0.0)
    mean = mean_outgoing(mean_e, albedo, emission, weight, solved)
    if mean <= 0 or w.sum() <= 0:
        return 0.0
    return float(np.sqrt(max((w * var).sum(dtype=np.float64) / (3 * w.sum()), 0.0)) / mean)


def reflecting(albedo: np.ndarray, irradiance: np.ndarray, solved: np.ndarray) -> np.ndarray:
    """`albedo`, or ones where nothing reflects (the estimates are then of the irradiance
    itself)."""
    return albedo if np.any((albedo * irradiance)[solved] > 0) else np.ones_like(albedo)


def direct_share(direct: np.ndarray, whole: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
                 weight: np.ndarray, solved: np.ndarray) -> float:
    """The direct light's mean outgoing radiance over the whole light's (`whole`, direct +
    gathered, (H, W, 3)), weighed as `mean_outgoing` weighs them: what turns an error over
    the direct light's own mean (its noise, its resolution term) into one over the whole
    light's, the estimate's scale."""
    albedo = reflecting(albedo, whole, solved)
    mean = mean_outgoing(whole, albedo, emission, weight, solved)
    return float(mean_outgoing(direct, albedo, emission, weight, solved) / mean) if mean > 0 else 1.0


def mean_outgoing(irradiance: np.ndarray, albedo: np.ndarray, emission: np.ndarray, weight: np.ndarray,
                  solved: np.ndarray) -> float:
    """Area-weighted mean outgoing radiance albedo / pi E + L_e over the solved texels
    that do not emit (emitters seen directly are not in the headline metric; all of them
    if everything emits): the scale of every error estimate."""
    lit = solved & ~np.any(emission > 0, axis=-1)
    lit = lit if lit.any() else solved
    wl = np.where(lit, weight, 0.0)
    return float((wl[..., None] * (albedo / np.pi * irradiance + emission)).sum() / max(3 * wl.sum(), 1e-30))
