"""Reflective shadow maps (Dachsbacher & Stamminger 2005): the scene seen from a light.

Two steps, both recorded into one command buffer:
1. **raster** (`rsm.vert` / `rsm.frag`): depth-tested, the nearest triangle's id per
   texel, one draw per drawn cube face (or one orthographic draw for a DistantLight);
2. **resolve** (`rsm_resolve.comp`): per texel the exact ray-plane hit of that triangle
   (position, centre-relative), its normal turned to the light, and the flux it
   reflects: the power the light sends through the texel onto the surface times the
   triangle's albedo (rbvk/render/gi/rsm_light.py has the radiometry).

The map of a local light is 6 S x S (cube faces side by side), of a distant one S x S.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import RSM_BINDINGS, RSM_PUSH
from ..render.gi.rsm_light import RsmLight, rsm_push
from ..vk import buffer as buf
from .cube_faces import draw_cube_faces
from .ies_tables import IesTables
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, SAMPLED, STORAGE, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import ComputePipeline, Framebuffer, GraphicsPipeline, PipelineLayout, RenderPass
from ..vk.query import mark_if

IDS = vk.VK_FORMAT_R32_UINT
DEPTH = vk.VK_FORMAT_D32_SFLOAT
FLOAT4 = vk.VK_FORMAT_R32G32B32A32_SFLOAT


class ReflectiveShadowMap:
    """RSM of one light at a time over `geometry` (a BundleGeometry, centre-relative) with
    per-triangle `albedo` (T, 3). `size` is the edge S of the map (of each cube face)."""

    def __init__(self, device, commands, geometry, albedo: np.ndarray, size: int = 256, local: bool = True):
        """`local=False` sizes the images for DistantLights only (S x S instead of 6 S x S)."""
        self.device, self.commands, self.geometry, self.size = device, commands, geometry, int(size)
        self.width = 6 * self.size if local else self.size
        self.set_layout = DescriptorSetLayout(device, RSM_BINDINGS)
        self.layout = PipelineLayout(device, [self.set_layout], RSM_PUSH.size, "rsm/layout")
        self.render_pass = RenderPass(device, "rsm/raster_pass", depth_format=DEPTH, color_format=IDS)
        self.ids = Image(device, self.width, self.size, IDS, COLOR_ATTACHMENT | SAMPLED | TRANSFER_SRC, "rsm/ids")
        self.depth = Image(device, self.width, self.size, DEPTH, DEPTH_ATTACHMENT, "rsm/depth")
        self.framebuffer = Framebuffer(self.render_pass, self.width, self.size, "rsm/framebuffer",
                                       depth=self.depth, color=self.ids)
        self.raster = GraphicsPipeline(device, self.layout, self.render_pass, ["passes/rsm.vert", "passes/rsm.frag"],
                                       [3], "rsm/raster")
        self.resolve = ComputePipeline(device, self.layout, "passes/rsm_resolve.comp")
        self.sampler = Sampler(device, "rsm/nearest", linear=False)
        tri_albedo = np.zeros((max(geometry.triangle_count, 1), 4), np.float32)
        tri_albedo[:geometry.triangle_count, :3] = np.asarray(albedo, np.float32).reshape(-1, 3)
        self.albedo = Buffer(device, tri_albedo.nbytes, buf.STORAGE | buf.TRANSFER_DST, "rsm/albedo")
        self.albedo.upload(commands, tri_albedo)
        # an empty scene has no plane buffer; the resolve then only ever sees id 0
        self.no_planes = None if geometry.planes is not None else Buffer(device, 16, buf.STORAGE, "rsm/no_planes")
        usage = STORAGE | SAMPLED | TRANSFER_SRC
        self.position = Image(device, self.width, self.size, FLOAT4, usage, "rsm/position")
        self.normal = Image(device, self.width, self.size, FLOAT4, usage, "rsm/normal")
        self.flux = Image(device, self.width, self.size, FLOAT4, usage, "rsm/flux")
        self.descriptors = DescriptorSet(self.set_layout, "rsm/descriptors")
        self.descriptors.write("u_rsm_ids", self.ids, self.sampler)
        self.descriptors.write("s_rsm_planes", geometry.planes if geometry.planes is not None else self.no_planes)
        self.descriptors.write("s_rsm_albedo", self.albedo)
        for name, image in (("s_rsm_position", self.position), ("s_rsm_normal", self.normal), ("s_rsm_flux", self.flux)):
            self.descriptors.write(name, image)
        self.profile = IesTables(device, "rsm/ies")  # the drawn light's IES profile (record)
        self.descriptors.write("s_rsm_ies", self.profile.buffer)
        with commands.one_shot("rsm/layouts") as cmd:
            for image in (self.position, self.normal, self.flux):
                image.transition(cmd, vk.VK_IMAGE_LAYOUT_GENERAL)

    def record(self, cmd, light: RsmLight, timer=None) -> None:
        """Record the raster and resolve of `light`'s map; the images are then readable by
        compute shaders (GENERAL layout) and by transfers. `timer` (a TimestampPool)
        gets the marks rsm_raster and rsm_resolve. A light's IES profile is written to the
        host-visible s_rsm_ies now, before this command binds the set: one light with a
        profile per submission."""
        if light.ies is not None and self.profile.update(light.ies):
            self.descriptors.write("s_rsm_ies", self.profile.buffer)
        push = rsm_push(light, self.geometry.radius, self.size)
        if light.faces != (0,) and self.width == self.size:
            raise ValueError(f"{light.path}: a local light's cube RSM needs ReflectiveShadowMap(local=True)")
        # the last resolve's reads of the id image before this raster rewrites it
        sync.memory_barrier(cmd, sync.COMPUTE, vk.VK_PIPELINE_STAGE_COLOR_ATTACHMENT_OUTPUT_BIT,
                            vk.VK_ACCESS_SHADER_READ_BIT, vk.VK_ACCESS_COLOR_ATTACHMENT_WRITE_BIT)
        mark_if(timer, cmd, "rsm_raster")
        self.framebuffer.begin(cmd)
        self.raster.bind(cmd)
        if self.geometry.triangle_count:
            vk.vkCmdBindVertexBuffers(cmd, 0, 1, [self.geometry.positions.handle], [0])
        draw_cube_faces(cmd, self.layout, push, ("mode_face_size", 1), light.faces, self.size,
                        self.geometry.triangle_count)
        self.framebuffer.end(cmd)
        self.ids.layout = vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL  # the render pass's final layout
        self.ids.transition(cmd, vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL,
                            src_stage=vk.VK_PIPELINE_STAGE_TRANSFER_BIT, dst_stage=sync.COMPUTE,
                            src_access=0, dst_access=vk.VK_ACCESS_SHADER_READ_BIT)
        # earlier readers of the RSM images (last light's VPL sampling) before this write
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER, sync.COMPUTE,
                            sync.SHADER_RW | sync.TRANSFER_RW, sync.SHADER_RW)
        mark_if(timer, cmd, "rsm_resolve")
        self.resolve.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
        self.layout.push(cmd, push)
        vk.vkCmdDispatch(cmd, -(-self.width // 8), -(-self.size // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def run(self, light: RsmLight) -> None:
        with self.commands.one_shot("rsm/run") as cmd:
            self.record(cmd, light)

    def read(self) -> dict[str, np.ndarray]:
        """position, normal, flux: (S, width, 4) float32 arrays (position w = 1 where hit;
        flux w = the surface area in m^2 the texel covers)."""
        return {name: getattr(self, name).read(self.commands) for name in ("position", "normal", "flux")}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.descriptors, self.profile, self.flux, self.normal, self.position, self.no_planes, self.albedo,
                  self.sampler, self.resolve, self.raster, self.framebuffer, self.depth, self.ids, self.render_pass,
                  self.layout, self.set_layout):
            if r is not None:
                r.destroy()
