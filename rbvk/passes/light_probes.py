"""Light probes on ray-bundles: SH L2 of the incident radiance at points in empty space.

Tracer consumers, recorded after each direction's walk, beside the light-map target
whose texels' outgoing radiance they read (glsl/include/light_probe.glsl):
- gather (glsl/passes/light_probe_gather.comp): every probe receives from the surfaces
  just before and after it along its bundle line, or the DomeLight where there is none;
  over N directions that is 2N samples of the sphere;
- sun (glsl/passes/light_probe_sun.comp): a bundle along a DistantLight is its shadow
  map; an unshadowed probe receives the light's irradiance from its direction.
Both add into one of two half sums by direction parity (the bake's error estimate).
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import LIGHT_PROBE_BINDINGS, TILE_PUSH
from ..vk import buffer as buf
from ..vk.buffer import Buffer, zero_for_compute
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

GROUP = 64
COEFFICIENTS = 9  # SH L2
SOURCES = {"gather": "passes/light_probe_gather.comp", "sun": "passes/light_probe_sun.comp"}


class LightProbePass:
    """`points` (M, 3) centre-relative probe positions; `target` the bake's
    LightmapTarget (its radiance, light-map UVs, dome and light irradiance);
    `kind` "gather" or "sun"."""

    def __init__(self, device, commands, tracer, target, points: np.ndarray, kind: str = "gather"):
        self.device, self.commands, self.name = device, commands, f"light_probe_{kind}"
        self.count = len(points)
        self.target = target
        self.set_layout = DescriptorSetLayout(device, LIGHT_PROBE_BINDINGS)
        self.layout = PipelineLayout(device, [tracer.set_layout, target.set_layout, self.set_layout], TILE_PUSH.size,
                                     f"{self.name}/layout")
        self.pipeline = ComputePipeline(device, self.layout, SOURCES[kind])
        self.bundle_descriptors = tracer.descriptors
        data = np.zeros((max(self.count, 1), 4), np.float32)
        data[:self.count, :3], data[:self.count, 3] = points, 1.0
        self.points = Buffer(device, data.nbytes, buf.STORAGE | buf.TRANSFER_DST, f"{self.name}/points")
        self.points.upload(commands, data)
        self.sh = Buffer(device, 4 * 2 * 3 * COEFFICIENTS * max(self.count, 1),
                         buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC, f"{self.name}/sh")
        self.counts = Buffer(device, 4 * 2 * max(self.count, 1), buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                             f"{self.name}/counts")
        self.descriptors = DescriptorSet(self.set_layout, f"{self.name}/descriptors")
        self.descriptors.write("s_light_probe_points", self.points)
        self.descriptors.write("s_light_probe_sh", self.sh)
        self.descriptors.write("s_light_probe_counts", self.counts)
        self.clear()

    def clear(self) -> None:
        zero_for_compute(self.commands, f"{self.name}/clear", self.sh, self.counts)

    def record(self, cmd, tile, slot: int) -> None:
        if self.count == 0:
            return
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.bundle_descriptors)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.target.descriptors)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
        self.layout.push(cmd, tile_push_values(tile, slot))
        vk.vkCmdDispatch(cmd, -(-self.count // GROUP), 1, 1)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(2, M, 9, 3) per half the summed SH samples, and (M, 2) uint the rays through
        each probe and those that met a back side."""
        sh = self.sh.read(self.commands, np.float32, 2 * 3 * COEFFICIENTS * self.count)
        counts = self.counts.read(self.commands, np.uint32, 2 * self.count)
        return sh.reshape(2, self.count, COEFFICIENTS, 3).astype(np.float64), counts.reshape(self.count, 2)

    def destroy(self) -> None:
        for r in (self.descriptors, self.counts, self.sh, self.points, self.pipeline, self.layout, self.set_layout):
            r.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()
