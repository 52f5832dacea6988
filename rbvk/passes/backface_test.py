"""The light-leak test on ray-bundles: which surface points are enclosed by geometry.

A tracer consumer (glsl/passes/backface_test.comp), recorded after each direction's
walk: every probe point, lifted 1.5 bundle pixels off its surface, looks along the
bundle line into its front hemisphere and counts whether the first fragment it meets is
a back face, and whether that back face is near. Over N bundle directions each point
gets N uniformly spread rays of its hemisphere, so `fractions()` estimates the
solid-angle fractions of its front hemisphere that end on back faces (about 1 inside a
closed mesh or under a box standing on the surface, 0 in open space) and on near back
faces (just behind a single-sided wall).
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import BACKFACE_BINDINGS, TILE_PUSH
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

GROUP = 64


class BackfaceTestPass:
    """`points`: (n, 2, 4) centre-relative positions (xyz) and unit normals (xyz, w = 1;
    w = 0 skips the point), as atlas.texel_points lays them out."""

    name = "backface_test"

    def __init__(self, device, commands, tracer, points: np.ndarray):
        self.device, self.commands = device, commands
        self.count = len(points)
        self.set_layout = DescriptorSetLayout(device, BACKFACE_BINDINGS)
        self.layout = PipelineLayout(device, [tracer.set_layout, self.set_layout], TILE_PUSH.size,
                                     "backface_test/layout")
        self.pipeline = ComputePipeline(device, self.layout, "passes/backface_test.comp")
        self.bundle_descriptors = tracer.descriptors
        data = np.ascontiguousarray(points, np.float32).reshape(-1, 4)
        self.points = Buffer(device, max(data.nbytes, 32), buf.STORAGE | buf.TRANSFER_DST, "backface_test/points")
        if data.size:
            self.points.upload(commands, data)
        self.counts = Buffer(device, max(12 * self.count, 12), buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                             "backface_test/counts")
        self.descriptors = DescriptorSet(self.set_layout, "backface_test/descriptors")
        self.descriptors.write("s_probe_points", self.points)
        self.descriptors.write("s_backface_counts", self.counts)
        self.clear()

    def clear(self) -> None:
        with self.commands.one_shot("backface_test/clear") as cmd:
            vk.vkCmdFillBuffer(cmd, self.counts.handle, 0, self.counts.size, 0)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)

    def record(self, cmd, tile, slot: int) -> None:
        if self.count == 0:
            return
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.bundle_descriptors)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
        self.layout.push(cmd, tile_push_values(tile, slot))
        vk.vkCmdDispatch(cmd, -(-self.count // GROUP), 1, 1)

    def read(self) -> np.ndarray:
        """(n, 3) uint: rays tested, rays whose first fragment was a back face, and of
        those the ones within BACKFACE_NEAR_PIXELS bundle pixels."""
        return self.counts.read(self.commands, np.uint32, 3 * self.count).reshape(-1, 3)

    def fractions(self) -> np.ndarray:
        """(n, 2): fractions of the tested rays that first met a back face, at any
        distance and near (0 where none was tested)."""
        c = self.read().astype(np.float64)
        return np.divide(c[:, 1:], c[:, :1], out=np.zeros((len(c), 2)), where=c[:, :1] > 0)

    def destroy(self) -> None:
        for r in (self.descriptors, self.counts, self.points, self.pipeline, self.layout, self.set_layout):
            r.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.destroy()
