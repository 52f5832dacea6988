"""Diffuse light transport into a light-map atlas by radiance exchange on ray-bundles.

Per bounce (Jacobi iteration: bounce k gathers the radiance of bounce k - 1):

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
from ..passes.radiance_exchange import RadianceExchangePass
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


def bake(device, commands, triangles: np.ndarray, albedo: np.ndarray, emission: np.ndarray, atlas: Atlas,
         directions: int, bounces: int, resolution: int, seed: int = 0,
         dome_radiance=(0.0, 0.0, 0.0)) -> BakeResult:
    """`albedo`, `emission`: (T, 3) per triangle (emission as outgoing radiance)."""
    if directions % 2:
        directions += 1  # two equal halves
    start = time.perf_counter()
    texel_albedo = np.where(atlas.covered[..., None], np.asarray(albedo)[np.maximum(atlas.texel_triangle, 0)], 0.0)
    texel_emission = np.where(atlas.covered[..., None], np.asarray(emission)[np.maximum(atlas.texel_triangle, 0)], 0.0)
    radiance = texel_emission.copy()
    area = np.where(atlas.covered, atlas.texel_area, 1.0)
    gpu: dict[str, float] = {}
    with BundleGeometry(device, commands, triangles) as geometry, \
            RayBundleTracer(device, geometry, resolution) as tracer:
        exchange = RadianceExchangePass(device, commands, tracer, atlas.uvs, atlas.width, atlas.height, dome_radiance)
        try:
            tracer.add_consumer(exchange)
            pixel_area = (2 * geometry.radius / resolution) ** 2
            irradiance = np.zeros_like(radiance)
            error = 0.0
            for bounce in range(bounces):
                exchange.set_radiance(radiance)
                exchange.clear()
                dirs = bundle_directions(directions, seed * 1000 + bounce)
                for start_index in range(0, directions, SLOTS):
                    for s in tracer.trace_batch(dirs[start_index:start_index + SLOTS]):
                        for k, v in s.gpu_ms.items():
                            gpu[k] = gpu.get(k, 0.0) + v
                sums = exchange.read()[..., :3]
                halves = sums * (2 * np.pi * pixel_area / (directions / 2) / area)[None, ..., None]
                irradiance = 0.5 * (halves[0] + halves[1])
                error = relative_error(halves, atlas.covered)
                radiance = texel_emission + texel_albedo / np.pi * irradiance
        finally:
            exchange.destroy()
    return BakeResult(irradiance, radiance, error, bounces, directions, time.perf_counter() - start, gpu)
