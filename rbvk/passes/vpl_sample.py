"""VPL sampling on the GPU: the reflective shadow map's flux prefix sum, then a binary
search per VPL (`vpl_scan.comp`, `vpl_sample.comp`; the same estimator as the host's
rbvk/render/gi/vpl.py, without reading the maps back). The VPLs go straight into the
buffer the ISMs and the gather read.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import VPL, VPL_SAMPLE_BINDINGS, VPL_SAMPLE_PUSH
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from ..vk.query import mark_if


class VplSampler:
    """Draws VPLs from `rsm` (a ReflectiveShadowMap, read in its GENERAL layout) into
    `vpls` (a storage Buffer of layouts.VPL)."""

    def __init__(self, device, commands, rsm, vpls: Buffer):
        self.commands, self.rsm, self.vpls = commands, rsm, vpls
        self.texels = rsm.width * rsm.size
        self.set_layout = DescriptorSetLayout(device, VPL_SAMPLE_BINDINGS)
        self.layout = PipelineLayout(device, [self.set_layout], VPL_SAMPLE_PUSH.size, "vpl_sample/layout")
        self.scan = ComputePipeline(device, self.layout, "passes/vpl_scan.comp")
        self.sample = ComputePipeline(device, self.layout, "passes/vpl_sample.comp")
        self.cdf = Buffer(device, 4 * self.texels, buf.STORAGE | buf.TRANSFER_SRC, "vpl_sample/cdf")
        self.descriptors = DescriptorSet(self.set_layout, "vpl_sample/descriptors")
        for name, resource in (("s_sample_position", rsm.position), ("s_sample_normal", rsm.normal),
                               ("s_sample_flux", rsm.flux), ("s_sample_cdf", self.cdf), ("s_sample_vpls", vpls)):
            self.descriptors.write(name, resource)

    def record(self, cmd, count: int, seed: int, offset: int = 0, timer=None) -> None:
        """Record the scan of the RSM's current flux and the draw of `count` VPLs into
        slots offset.. (after the RSM's resolve in the same command buffer)."""
        if (offset + count) * VPL.size > self.vpls.size:
            raise ValueError(f"{offset + count} VPLs do not fit the {self.vpls.size // VPL.size}-slot buffer")
        push = VPL_SAMPLE_PUSH.zeros()
        push["texel_count"], push["width"], push["vpl_count"] = self.texels, self.rsm.width, count
        push["vpl_offset"], push["seed"] = offset, seed & 0xFFFFFFFF
        bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        # the RSM's resolve before the scan; earlier readers of cdf and VPLs before the writes
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER, sync.COMPUTE, sync.SHADER_RW | sync.TRANSFER_RW,
                            sync.SHADER_RW)
        self.layout.bind(cmd, bind, self.descriptors)
        self.layout.push(cmd, push)
        mark_if(timer, cmd, "vpl_scan")
        self.scan.bind(cmd)
        vk.vkCmdDispatch(cmd, 1, 1, 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        mark_if(timer, cmd, "vpl_sample")
        self.sample.bind(cmd)
        vk.vkCmdDispatch(cmd, -(-max(count, 1) // 64), 1, 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def read_cdf(self) -> np.ndarray:
        return self.cdf.read(self.commands, np.float32, self.texels)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.descriptors, self.cdf, self.sample, self.scan, self.layout, self.set_layout):
            r.destroy()
