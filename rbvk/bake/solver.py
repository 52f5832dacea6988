"""Diffuse light transport into a light-map atlas by radiance exchange on ray-bundles.

First the **direct** light of each DistantLight: bundles along its direction of travel
(spread over its angular diameter), whose first hits receive its irradiance.

Then per bounce (Jacobi iteration: bounce k gathers the radiance of bounce k - 1):

1. **upload** the texels' outgoing radiance L_{k-1} (bounce 0: emission only);
2. **gather**: for N stratified directions, trace bundles and exchange radiance between
   consecutive fragments (rbvk.passes.radiance_exchange), in batches;
3. **estimate** irradiance: E = 2 pi a_pixel / (N A_texel) * sum of received radiance,
   separately for the even and odd directions (two independent halves). A bundle line
   serves both +d and -d (each surface receives from the side its front faces), so N
   bundle directions sample 2N directions of the sphere: the weight is 4 pi / 2N;
4. **update** L_k = L_e + albedo / pi * E.

The error estimate is the relative RMS difference of the two halves' irradiance over
covered texels, halved (the mean of two independent estimates has half the variance of
their difference: see `relative_error`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..bundle.directions import bundle_directions
from ..bundle.geometry import BundleGeometry
from ..bundle.tracer import SLOTS, RayBundleTracer
from ..passes.radiance_exchange import LightmapTarget, distant_light, radiance_exchange
from .atlas import Atlas


@dataclass
class BakeResult:
    irradiance: np.ndarray  # (H, W, 3) W m^-2 on each texel's front side, after the last bounce
    radiance: np.ndarray  # (H, W, 3) outgoing radiance including emission
    error: float  # estimated relative RMS error of the last bounce's irradiance
    bounces: int
    directions: int
    seconds: float
    gpu_ms: dict[str, float] = field(default_factory=dict)


def relative_error(halves: np.ndarray, covered: np.ndarray) -> float:
    """Relative RMS error of the mean of two independent half estimates.

    With E = (E0 + E1) / 2 and independent halves, Var(E) = Var(E0 - E1) / 4, so the RMS
    error of E is RMS(E0 - E1) / 2; relative to RMS(E) over covered texels.
    """
    diff = (halves[0] - halves[1])[covered]
    mean = 0.5 * (halves[0] + halves[1])[covered]
    scale = np.sqrt(np.mean(mean ** 2))
    return float(np.sqrt(np.mean(diff ** 2)) / 2 / scale) if scale > 0 else 0.0


@dataclass
class DistantSource:
    """A DistantLight: unit direction *towards* the light, the irradiance it gives a
    surface facing it (W m^-2, rgb), and its angular diameter in degrees."""

    to_light: np.ndarray
    irradiance: np.ndarray
    angle_deg: float = 0.53
    samples: int = 16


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


def bake(device, commands, triangles: np.ndarray, albedo: np.ndarray, emission: np.ndarray, atlas: Atlas,
         directions: int, bounces: int, resolution: int, seed: int = 0,
         dome_radiance=(0.0, 0.0, 0.0), distant: tuple[DistantSource, ...] = ()) -> BakeResult:
    """`albedo`, `emission`: (T, 3) per triangle (emission as outgoing radiance)."""
    if directions % 2:
        directions += 1  # two equal halves
    start = time.perf_counter()
    texel_albedo = np.where(atlas.covered[..., None], np.asarray(albedo)[np.maximum(atlas.texel_triangle, 0)], 0.0)
    texel_emission = np.where(atlas.covered[..., None], np.asarray(emission)[np.maximum(atlas.texel_triangle, 0)], 0.0)
    radiance = texel_emission.copy()
    area = np.where(atlas.covered, atlas.texel_area, 1.0)
    gpu: dict[str, float] = {}
    rng = np.random.default_rng(seed)
    # A pixel of margin on each side, for the sub-pixel jitter of every bundle.
    with BundleGeometry(device, commands, triangles, margin=2.0 / resolution) as geometry, \
            RayBundleTracer(device, geometry, resolution) as tracer:
        target = LightmapTarget(device, commands, tracer, atlas.uvs, atlas.width, atlas.height, dome_radiance)
        exchange, sun = radiance_exchange(target), distant_light(target)
        try:
            pixel_area = (2 * geometry.radius / resolution) ** 2
            direct = np.zeros_like(radiance)
            if distant:
                tracer.set_consumers([sun])
                target.clear()
                for i, light in enumerate(distant):
                    dirs = -cone_directions(light.to_light, light.angle_deg, light.samples, seed * 1000 + 500 + i)
                    target.set_light_irradiance(np.asarray(light.irradiance) / len(dirs))
                    for first in range(0, len(dirs), SLOTS):
                        batch = dirs[first:first + SLOTS]
                        tracer.trace_batch(batch, rng.uniform(-0.5, 0.5, (len(batch), 2)))
                sums = target.read()[..., :3].sum(axis=0)
                direct = sums * (pixel_area / area)[..., None]
            radiance = texel_emission + texel_albedo / np.pi * direct
            tracer.set_consumers([exchange])
            irradiance = direct.copy()
            error = 0.0
            for bounce in range(bounces):
                target.set_radiance(radiance)
                target.clear()
                dirs = bundle_directions(directions, seed * 1000 + bounce)
                for start_index in range(0, directions, SLOTS):
                    batch = dirs[start_index:start_index + SLOTS]
                    for s in tracer.trace_batch(batch, rng.uniform(-0.5, 0.5, (len(batch), 2))):
                        for k, v in s.gpu_ms.items():
                            gpu[k] = gpu.get(k, 0.0) + v
                sums = target.read()[..., :3]
                halves = sums * (2 * np.pi * pixel_area / (directions / 2) / area)[None, ..., None] + direct
                irradiance = 0.5 * (halves[0] + halves[1])
                error = relative_error(halves, atlas.covered)
                radiance = texel_emission + texel_albedo / np.pi * irradiance
        finally:
            tracer.set_consumers([])
            for r in (sun, exchange, target):
                r.destroy()
    return BakeResult(irradiance, radiance, error, bounces, directions, time.perf_counter() - start, gpu)
