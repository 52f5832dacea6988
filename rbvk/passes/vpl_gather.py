"""Indirect light from VPLs over the G-buffer: split, interleaved gather, filter.

Three compute steps, recorded into one command buffer:
1. **split** (`gbuffer_split.comp`, Segovia et al. 2006): the G-buffer's positions and
   normals are rearranged into n x n blocks, one per interleave class;
2. **gather** (`vpl_gather.comp`): each pixel sums its class's VPLs (1/n^2 of them,
   weighted by n^2) with the geometry term and the ISM visibility; no clamping;
3. **filter** (`gi_filter.comp`): a geometry-aware n x n average removes the interleave
   pattern, then radiance = albedo / pi x irradiance.

The G-buffer (the renderer's frame, see rbvk/render/gi/__init__.py) is read through
samplers with texelFetch, so any float or unorm format serves: `position` (xyz
centre-relative metres, w = 1 on a surface), `normal` (xyz), `albedo` (rgb, linear).
Outputs: `gathered` (irradiance, W/m^2) and `indirect` (radiance), both RGBA32F frame-sized.
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import GATHER_BINDINGS, GATHER_PUSH, ISM_BINDINGS
from ..vk import sync
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import SAMPLED, STORAGE, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import ComputePipeline, PipelineLayout
from ..vk.query import mark_if

FLOAT4 = vk.VK_FORMAT_R32G32B32A32_SFLOAT
READ_ONLY = vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL


class VplGather:
    """The gather of a width x height frame with an n x n interleave (n = 1: every pixel
    gathers every VPL and the filter is the identity)."""

    def __init__(self, device, commands, width: int, height: int, interleave: int = 8,
                 normal_power: float = 8.0, plane_scale: float = 0.05, mis_eye_density: float = 0.0,
                 mis_beta: float = 2.0):
        """`plane_scale` (metres): how far off a pixel's tangent plane a neighbour may lie
        and still be averaged with it (exp(-(distance / plane_scale)^2)).
        `mis_eye_density` > 0 (eye directions a frame x their solid-angle density, e.g.
        16 / (4 pi)) weights every VPL connection by its MIS weight against those eye
        paths (`mis_beta`: 1 balance, 2 power heuristic): the VPL half of the
        bidirectional estimator, whose eye half must add the rest."""
        self.device, self.commands = device, commands
        self.width, self.height, self.interleave = int(width), int(height), int(interleave)
        self.normal_power, self.plane_scale = float(normal_power), float(plane_scale)
        self.mis_eye_density, self.mis_beta = float(mis_eye_density), float(mis_beta)
        n = self.interleave
        split_w, split_h = n * -(-self.width // n), n * -(-self.height // n)
        self.ism_layout = DescriptorSetLayout(device, ISM_BINDINGS, "gather/ism_set_layout")
        self.set_layout = DescriptorSetLayout(device, GATHER_BINDINGS)
        self.layout = PipelineLayout(device, [self.ism_layout, self.set_layout], GATHER_PUSH.size, "gather/layout")
        self.split = ComputePipeline(device, self.layout, "passes/gbuffer_split.comp")
        self.gather = ComputePipeline(device, self.layout, "passes/vpl_gather.comp")
        self.filter = ComputePipeline(device, self.layout, "passes/gi_filter.comp")
        self.sampler = Sampler(device, "gather/nearest", linear=False)
        self.split_position = Image(device, split_w, split_h, FLOAT4, STORAGE, "gather/split_position")
        self.split_normal = Image(device, split_w, split_h, FLOAT4, STORAGE, "gather/split_normal")
        usage = STORAGE | SAMPLED | TRANSFER_SRC
        self.gathered = Image(device, self.width, self.height, FLOAT4, usage, "gather/gathered")
        self.indirect = Image(device, self.width, self.height, FLOAT4, usage, "gather/indirect")
        self.descriptors = DescriptorSet(self.set_layout, "gather/descriptors")
        for name, image in (("s_split_position", self.split_position), ("s_split_normal", self.split_normal),
                            ("s_gathered", self.gathered), ("s_indirect", self.indirect)):
            self.descriptors.write(name, image)
        with commands.one_shot("gather/layouts") as cmd:
            for image in (self.split_position, self.split_normal, self.gathered, self.indirect):
                image.transition(cmd, vk.VK_IMAGE_LAYOUT_GENERAL)

    def set_gbuffer(self, position, normal, albedo, image_layout: int = READ_ONLY) -> None:
        """Point the passes at the G-buffer images (each frame-sized, read in `image_layout`)."""
        for img in (position, normal, albedo):
            if (img.width, img.height) != (self.width, self.height):
                raise ValueError(f"G-buffer image {img.name} is {img.width}x{img.height}, "
                                 f"the gather {self.width}x{self.height}")
        for name, img in (("u_gbuffer_position", position), ("u_gbuffer_normal", normal),
                          ("u_gbuffer_albedo", albedo)):
            self.descriptors.write(name, img, self.sampler, image_layout=image_layout)

    def push(self, ism) -> object:
        push = GATHER_PUSH.zeros()
        push["width"], push["height"], push["interleave"] = self.width, self.height, self.interleave
        push["vpl_count"], push["normal_power"], push["plane_scale"] = ism.vpl_count, self.normal_power, self.plane_scale
        push["ism_bias"], push["ism_size"], push["ism_slope_bias"] = ism.bias, ism.size, ism.slope_bias
        push["mis_eye_density"], push["mis_beta"] = self.mis_eye_density, self.mis_beta
        return push

    def record(self, cmd, ism, timer=None, before_filter=None) -> None:
        """Record split, gather (VPLs and visibility from `ism`, an ImperfectShadowMaps
        whose maps are built) and filter (`timer`, a TimestampPool, gets a mark before each).
        `before_filter(cmd, ism, timer)` records more work into `gathered` before the
        filter (the bidirectional estimator's eye half)."""
        push = self.push(ism)
        bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER | vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                            sync.COMPUTE, sync.SHADER_RW | sync.TRANSFER_RW
                            | vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT, sync.SHADER_RW)
        self.layout.bind(cmd, bind, ism.descriptors)
        self.layout.bind(cmd, bind, self.descriptors)
        self.layout.push(cmd, push)
        mark_if(timer, cmd, "gbuffer_split")
        self.split.bind(cmd)
        vk.vkCmdDispatch(cmd, -(-self.width // 8), -(-self.height // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        mark_if(timer, cmd, "vpl_gather")
        self.gather.bind(cmd)
        vk.vkCmdDispatch(cmd, -(-self.split_position.width // 8), -(-self.split_position.height // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        if before_filter is not None:
            before_filter(cmd, ism, timer)
            self.layout.bind(cmd, bind, ism.descriptors)
            self.layout.bind(cmd, bind, self.descriptors)
            self.layout.push(cmd, push)
        mark_if(timer, cmd, "gi_filter")
        self.filter.bind(cmd)
        vk.vkCmdDispatch(cmd, -(-self.width // 8), -(-self.height // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def run(self, ism) -> None:
        with self.commands.one_shot("gather/run") as cmd:
            self.record(cmd, ism)

    def read(self) -> dict:
        """gathered (irradiance) and indirect (radiance): (H, W, 4) float32, w = 1 on surfaces."""
        return {"gathered": self.gathered.read(self.commands), "indirect": self.indirect.read(self.commands)}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.descriptors, self.indirect, self.gathered, self.split_normal, self.split_position, self.sampler,
                  self.filter, self.gather, self.split, self.layout, self.set_layout, self.ism_layout):
            r.destroy()
