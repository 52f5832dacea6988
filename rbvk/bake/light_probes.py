"""`rbvk bake --probes`: light probes, SH L2 of the incident radiance at points in empty
space, from the same ray-bundles as the light maps, for what moves through the scene
(every peer bakes them beside its light maps: Unity's light probes, Godot's LightmapGI
probes, Bakery's).

Where: a regular grid over the scene's bounds, cell centres `spacing` apart (`auto`:
the bounds' longest edge / AUTO_CELLS, at most MAX_PROBES probes); a probe that finds
back sides on at least INSIDE_SHARE of its rays is inside geometry and dropped.

What each probe receives, in the bake's units (radiance, W m^-2 sr^-1):
- the surfaces: bundle lines through the probe (rbvk.passes.light_probes, gather), each
  showing the outgoing radiance of the nearest surface on either side (the bake's
  solution: emission plus everything it reflects), or the DomeLight where none;
- DistantLights: bundles along each light (its shadow map), the light's irradiance from
  its direction where unshadowed;
- area lights: the light maps' explicit sampling (rbvk.bake.solver._area_light) at the
  probe, once for each hemisphere (two receivers facing +z and -z), whose SH of
  incident radiance add up to the sphere's.
The coefficients c_k = integral L(w) Y_k(w) dw in glsl/include/sh.glsl's basis (Sloan's
order, world axes); irradiance at normal n is sum_k A_k c_k Y_k(n) (rbvk.bake.sh_maps.
irradiance). The estimate: the even and odd direction slots' halves, and the area
lights' replicates.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
import numpy as np

from ..vk.errors import RbvkError

log = logging.getLogger("rbvk.bake")

AUTO_CELLS = 8  # `auto`: the bounds' longest edge in this many cells
MAX_PROBES = 4096
DIRECTIONS = 512  # gather bundles (2 samples each a probe)
SUN_BUNDLES = 64  # per DistantLight, over its disk
INSIDE_SHARE = 0.5  # back sides on this share of a probe's rays: inside geometry
AXES = np.concatenate([np.eye(3), -np.eye(3)])  # the normals the estimate reads irradiance at


@dataclass
class LightProbes:
    """Probes kept (in empty space): world positions (M, 3, metres), SH L2 of incident
    radiance (M, 9, 3), each one's index in the grid they came from (x-major: (i * ny + j)
    * nz + k), that grid (cell (0, 0, 0)'s centre, spacing, counts along x, y, z), the
    probes dropped (inside geometry or beyond the bundles' reach), the estimated relative
    error of their irradiance and the bundle directions gathered."""

    positions: np.ndarray
    sh: np.ndarray
    index: np.ndarray
    origin: np.ndarray
    spacing: float
    dims: tuple
    dropped: int
    error: float
    directions: int


def parse_probes(value: str | None) -> str | float | None:
    """--probes: none, auto or a spacing in metres (> 0)."""
    if value is None or value == "none":
        return None
    if value == "auto":
        return "auto"
    try:
        spacing = float(value)
    except ValueError:
        spacing = float("nan")
    if not (spacing > 0 and math.isfinite(spacing)):
        raise RbvkError(f"--probes {value!r}: none, auto or a spacing in metres > 0")
    return spacing


def probe_grid(triangles: np.ndarray, probes: str | float) -> tuple[np.ndarray, np.ndarray, float, tuple]:
    """Cell centres of a grid over the triangles' bounds: (positions (M, 3), origin,
    spacing, dims). `probes` is "auto" or the spacing; a spacing that would give more than
    MAX_PROBES probes is widened (with a warning) until they fit."""
    points = np.asarray(triangles, float).reshape(-1, 3)
    lo, hi = points.min(axis=0), points.max(axis=0)
    extent = np.maximum(hi - lo, 1e-9)
    spacing = float(extent.max() / AUTO_CELLS) if probes == "auto" else float(probes)
    asked = spacing
    while np.prod(np.maximum(np.ceil(extent / spacing), 1)) > MAX_PROBES:
        spacing *= 1.1
    if spacing != asked:
        log.warning("--probes %g: more than %d probes over the scene's bounds; spacing %.3g m instead", asked,
                    MAX_PROBES, spacing)
    dims = tuple(int(n) for n in np.maximum(np.ceil(extent / spacing), 1))
    origin = (lo + hi) / 2 - (np.array(dims) - 1) / 2 * spacing  # centred on the bounds
    index = np.stack(np.meshgrid(*[np.arange(n) for n in dims], indexing="ij"), axis=-1).reshape(-1, 3)
    return origin + index * spacing, origin, spacing, dims


def bake_light_probes(passes, plan, transport, radiance: np.ndarray) -> LightProbes:
    """The probes of `plan.probes` (a grid: rbvk.bake.light_probes.probe_grid's tuple) lit
    by the texels' outgoing `radiance` (H, W, 3) and the plan's lights."""
    from ..bundle.directions import bundle_directions
    from ..bundle.tracer import SLOTS
    from ..passes.light_probes import LightProbePass
    from .solver import cone_directions

    positions, origin, spacing, dims = plan.probes
    centred = positions - passes.geometry.center
    tracer, target, seed = passes.tracer, passes.target, plan.schedule.seed
    target.set_radiance(radiance)
    previous = list(tracer.consumers)
    dirs = bundle_directions(DIRECTIONS, seed * 1_000_003 + 424_243)
    try:
        with LightProbePass(passes.device, passes.commands, tracer, target, centred, "gather") as gather:
            tracer.set_consumers([gather])
            for k in range(0, len(dirs), SLOTS):
                passes.trace(dirs[k:k + SLOTS])
            halves, counts = gather.read()
        halves *= 4 * np.pi / len(dirs)  # each half: len(dirs) samples of the sphere
        for i, light in enumerate(plan.lights.distant):
            travel = -cone_directions(light.to_light, light.angle_deg, SUN_BUNDLES, seed * 1000 + 900 + 7919 * i)
            target.set_light_irradiance(np.asarray(light.irradiance))
            with LightProbePass(passes.device, passes.commands, tracer, target, centred, "sun") as sun:
                tracer.set_consumers([sun])
                for k in range(0, len(travel), SLOTS):
                    passes.trace(travel[k:k + SLOTS])
                halves += sun.read()[0] * (2.0 / len(travel))  # each half: half the bundles
    finally:
        tracer.set_consumers(previous)
    sh = halves.mean(axis=0)
    area_error = 0.0
    if plan.lights.area:
        area, area_error = _area_lights(passes, plan, centred)
        sh = sh + area
    # every direction's line through a probe: 2 samples; fewer where it left the bundles'
    # image plane (a probe beyond the scene's bounding sphere), whose light would be lopsided
    beyond = counts[:, 0] < 2 * len(dirs)
    inside = ~beyond & (counts[:, 1] >= INSIDE_SHARE * np.maximum(counts[:, 0], 1))
    keep = ~inside & ~beyond
    if beyond.any():
        log.warning("light probes: %d outside the scene's bounding sphere, which the bundles cover: dropped",
                    int(beyond.sum()))
    error = math.hypot(_halves_error(halves[:, keep]), area_error)
    log.info("light probes: %d of %d on a %dx%dx%d grid of %.3g m (%d inside geometry, dropped), %d directions, "
             "estimated error %.3g (their noise; it leaves out what SH L2 cannot hold: a small light near a probe, "
             "up to ~10 %% of its irradiance)", int(keep.sum()), len(positions), *dims, spacing, int(inside.sum()),
             len(dirs), error)
    return LightProbes(positions[keep], sh[keep], np.flatnonzero(keep), origin, spacing, dims,
                       int(inside.sum() + beyond.sum()), error, len(dirs))


def _area_lights(passes, plan, centred: np.ndarray) -> tuple[np.ndarray, float]:
    """(M, 9, 3) the area lights' SH at the probes, from both hemispheres' receivers, and
    the relative error of their irradiance from the replicates."""
    from .solver import _area_light, points_atlas

    m = len(centred)
    points = np.zeros((2 * m, 2, 4), np.float32)
    points[:, 0, :3] = np.concatenate([centred, centred])
    points[:, 0, 3] = 2.0  # SH order
    points[:m, 1, 2], points[m:, 1, 2], points[:, 1, 3] = 1.0, -1.0, 1.0
    texel = float(np.sqrt(np.median(plan.atlas.texel_area[plan.atlas.covered]))) if plan.atlas.covered.any() else 0.01
    rng = np.random.default_rng(plan.schedule.seed + 5151)
    _, sh, replicates = _area_light(passes.device, passes.commands, passes.geometry, points_atlas(2 * m, texel), points,
                                    plan.lights.area, plan.schedule.target_error, rng, sh_order=2, gpu=passes.gpu)
    sh = np.asarray(sh).reshape(2, m, 9, 3).sum(axis=0)
    e = replicates.reshape(len(replicates), 2, m, 3).sum(axis=1)  # irradiance of both faces: a scale
    mean = e.mean(axis=0)
    spread = np.sqrt(((e - mean) ** 2).sum(axis=0) / (len(e) * (len(e) - 1)))
    scale = float(mean.mean())
    return sh, float(np.sqrt((spread ** 2).mean()) / scale) if scale > 0 else 0.0


def _halves_error(halves: np.ndarray) -> float:
    """Relative RMS error of the probes' irradiance at the six axis normals from two
    independent halves (2, M, 9, 3): RMS(half difference) / 2 over the mean."""
    from .sh_maps import irradiance

    if halves.shape[1] == 0:
        return 0.0
    e = np.stack([irradiance(h[:, None], AXES[None]) for h in halves])  # (2, M, 6, 3)
    mean = float(np.abs(e.mean(axis=0)).mean())
    return float(np.sqrt(np.mean((e[0] - e[1]) ** 2)) / 2 / mean) if mean > 0 else 0.0
