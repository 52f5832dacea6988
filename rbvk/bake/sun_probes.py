"""The DistantLights' light at the lookup probes (rbvk.bake.lookup_probes): what a sun's
hard shadow edge does within one texel, which the light map's bundles average away.

The bake lights a texel by the bundles along the sun at about one bundle pixel a texel
(rbvk.passes.radiance_exchange's distant_light: the texel's point against the first
fragment of its pixel), so a shadow edge across a texel comes out as the texel's mean,
and a bilinear lookup spreads it over two. The probes' own light is taken from bundles
along the same light FINE times finer (a second RayBundleTracer over the same geometry,
read by rbvk.passes.light_probes' sun pass): visibility resolved to an eighth of a texel,
each probe point moved towards the light by what keeps its own surface's fragment behind
it (LIFT_PIXELS of the fine pixel plus the surface's slope across half a pixel, so a
contact leaks no more than that). REPLICATES independent sets of BUNDLES directions over
the light's disk, each bundle with its own sub-pixel jitter: the probes' replicates do not
share the texels' samples (as the area lights' do), so their noise does not cancel, but
rbvk.bake.lookup_probes.probe_squares takes the spread of the difference off either way.
"""
from __future__ import annotations

import logging

import numpy as np

log = logging.getLogger("rbvk.bake")

FINE = 8  # the probes' bundles: pixels this many times smaller than the bake's
MAX_FINE_RESOLUTION = 4096
BUNDLES = 2  # per replicate and light (8 as good on sunsky: the same estimate to 1 %, 6 s more on lavapipe)
LIFT_PIXELS = 0.5  # towards the light, beyond the surface's own slope across half a pixel
MAX_SLOPE = 16.0  # a grazing sun's lift stops here (its light is cos-small there)
Y00 = 0.5 / np.sqrt(np.pi)  # SH L2's constant coefficient: the sun pass adds E Y00 per unshadowed bundle


def fine_resolution(resolution: int, device_limit: int) -> int:
    """The probes' bundle resolution: FINE times the bake's, within MAX_FINE_RESOLUTION
    and the device's viewport, never below the bake's own."""
    return max(int(resolution), min(FINE * int(resolution), MAX_FINE_RESOLUTION, int(device_limit)))


def lifted(points: np.ndarray, to_light: np.ndarray, pixel: float) -> np.ndarray:
    """(M, 3) centre-relative probe positions moved towards the light `to_light` (3,), unit,
    so that their own plane (normals in `points` (M, 2, 4)) at the centre of their fine
    pixel (`pixel` wide, at most half a diagonal away) lies behind them."""
    cos = np.clip(points[:, 1, :3] @ to_light, 1.0 / MAX_SLOPE, 1.0)
    slope = np.minimum(np.sqrt(1.0 - cos ** 2) / cos, MAX_SLOPE)
    return points[:, 0, :3] + to_light * (pixel * (LIFT_PIXELS + np.sqrt(0.5) * slope))[:, None]


def sun_probe_light(passes, lights, points: np.ndarray, seed: int, replicates: int) -> np.ndarray:
    """(replicates, M, 3) irradiance of the DistantLights `lights` at the centre-relative
    probe points (M, 2, 4) (positions, normals), each replicate from its own bundles."""
    from ..bundle.tracer import SLOTS, RayBundleTracer
    from ..passes.light_probes import LightProbePass
    from .solver import cone_directions

    device, geometry, main = passes.device, passes.geometry, passes.tracer
    resolution = fine_resolution(main.resolution, device.limits["maxViewportDimension"])
    rng = np.random.default_rng([seed, 0x5A7])
    out = np.zeros((replicates, len(points), 3))
    with RayBundleTracer(device, geometry, resolution) as tracer:
        if main.plane_radius != geometry.radius or np.any(main.focus_offset):  # a sector's focus
            tracer.set_focus(geometry.center + main.focus_offset, main.plane_radius)
        pixel = 2 * tracer.plane_radius / resolution
        try:
            for i, light in enumerate(lights):
                to_light = np.asarray(light.to_light, float) / np.linalg.norm(light.to_light)
                cos = np.maximum(points[:, 1, :3] @ to_light, 0.0)[:, None]
                travel = -cone_directions(to_light, light.angle_deg, replicates * BUNDLES,
                                          seed * 1000 + 700 + 7919 * i)
                passes.target.set_light_irradiance(np.asarray(light.irradiance))
                with LightProbePass(device, passes.commands, tracer, passes.target, lifted(points, to_light, pixel),
                                    "sun") as sun:
                    tracer.set_consumers([sun])
                    for k in range(replicates):
                        sun.clear()
                        mine = travel[k * BUNDLES:(k + 1) * BUNDLES]
                        for j in range(0, len(mine), SLOTS):
                            chunk = mine[j:j + SLOTS]
                            tracer.trace_batch(chunk, rng.uniform(-0.5, 0.5, (len(chunk), 2)))
                        sums = sun.read()[0].sum(axis=0)  # (M, 9, 3), both halves
                        out[k] += sums[:, 0, :] / (Y00 * len(mine)) * cos
        finally:
            tracer.set_consumers([])
    log.debug("sun probes: %d points, %d^2 bundles (the bake's %d^2), %d a light", len(points), resolution,
              main.resolution, replicates * BUNDLES)
    return out
