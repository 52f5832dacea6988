"""Radiance exchange between consecutive fragments of every bundle ray.

A consumer of `RayBundleTracer`: recorded after each direction's walk, it reads each
texel's outgoing radiance and accumulates, per texel, the radiance its front side
receives along that direction (into one of two half accumulators, by direction parity,
so the bake can estimate its own error). See glsl/passes/radiance_exchange.comp.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import CONSTANTS, EXCHANGE_BINDINGS, EXCHANGE_PARAMS, TILE_PUSH
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

GROUP = CONSTANTS["WALK_GROUP_SIZE"]


class RadianceExchangePass:
    """Owns the exchange's buffers: light-map UVs, radiance in, irradiance accumulators.

    `uvs` is (T, 3, 2) light-map UVs in [0, 1]^2 (u right, v down the atlas rows) for the
    tracer's triangles; the atlas is width x height texels.
    """

    name = "exchange"

    def __init__(self, device, commands, tracer, uvs: np.ndarray, width: int, height: int,
                 dome_radiance=(0.0, 0.0, 0.0)):
        if "shaderBufferFloat32AtomicAdd" not in device.enabled_features:
            from ..vk.errors import RbvkError

            raise RbvkError(f"{device.record.name}: radiance exchange needs shaderBufferFloat32AtomicAdd "
                            "(VK_EXT_shader_atomic_float)")
        self.device, self.commands = device, commands
        self.width, self.height = int(width), int(height)
        self.texels = self.width * self.height
        self.set_layout = DescriptorSetLayout(device, EXCHANGE_BINDINGS)
        self.layout = PipelineLayout(device, [tracer.set_layout, self.set_layout], TILE_PUSH.size, "exchange/layout")
        self.pipeline = ComputePipeline(device, self.layout, "passes/radiance_exchange.comp")
        self.descriptors = DescriptorSet(self.set_layout, "exchange/descriptors")
        self.bundle_descriptors = tracer.descriptors

        params = EXCHANGE_PARAMS.zeros()
        params["dome_radiance"][:3] = dome_radiance
        params["atlas_width"], params["atlas_height"], params["texel_count"] = self.width, self.height, self.texels
        self.params = Buffer(device, EXCHANGE_PARAMS.size, buf.UNIFORM, "exchange/params", host=True)
        self.params.write(params)
        uv32 = np.ascontiguousarray(uvs, dtype=np.float32).reshape(-1, 2)
        self.uvs = Buffer(device, max(uv32.nbytes, 16), buf.STORAGE | buf.TRANSFER_DST, "exchange/lightmap_uvs")
        if uv32.size:
            self.uvs.upload(commands, uv32)
        self.radiance = Buffer(device, 16 * self.texels, buf.STORAGE | buf.TRANSFER_DST, "exchange/radiance")
        self.irradiance = Buffer(device, 2 * 16 * self.texels, buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                                 "exchange/irradiance")
        positions = tracer.geometry.positions
        self._no_positions = None
        if positions is None:  # empty scene: bind a stand-in
            positions = self._no_positions = Buffer(device, 16, buf.STORAGE, "exchange/no_positions")
        for name, resource in (("u_exchange", self.params), ("s_positions", positions), ("s_lightmap_uvs", self.uvs),
                               ("s_radiance", self.radiance), ("s_irradiance", self.irradiance)):
            self.descriptors.write(name, resource)

    def set_radiance(self, radiance: np.ndarray) -> None:
        """Outgoing front-side radiance per texel, (height, width, 3)."""
        data = np.zeros((self.texels, 4), np.float32)
        data[:, :3] = np.asarray(radiance, np.float32).reshape(self.texels, 3)
        self.radiance.upload(self.commands, data)

    def clear(self) -> None:
        with self.commands.one_shot("exchange/clear") as cmd:
            vk.vkCmdFillBuffer(cmd, self.irradiance.handle, 0, self.irradiance.size, 0)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)

    def read(self) -> np.ndarray:
        """(2, height, width, 4): per half, summed received radiance (rgb) and sample count."""
        return self.irradiance.read(self.commands, np.float32).reshape(2, self.height, self.width, 4)

    def record(self, cmd, tile, slot: int) -> None:
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.bundle_descriptors)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
        self.layout.push(cmd, tile_push_values(tile, slot))
        vk.vkCmdDispatch(cmd, -(-tile.width // GROUP), -(-tile.height // GROUP), 1)

    def destroy(self) -> None:
        for r in (self._no_positions, self.irradiance, self.radiance, self.uvs, self.params, self.descriptors,
                  self.pipeline, self.layout, self.set_layout):
            if r is not None:
                r.destroy()
