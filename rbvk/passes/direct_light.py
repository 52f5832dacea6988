"""Direct light of the dynamic renderer: for each light sample of the frame
(`rbvk.render.light_samples`) its shadow map, then its irradiance at every G-buffer
pixel, added to the frame's irradiance image.

Shadow maps: one depth render pass, two maps kept readable between samples:
- a cube map (six faces side by side, `cube_face` texels each; `cube_shadow.glsl`)
  around point samples (sphere centres, rect/disk/cylinder surface points); faces
  entirely behind a one-sided emitter are not drawn;
- an orthographic map (`ortho_size` texels square) along a DistantLight over the scene's
  bounding sphere.

Shaders `passes/direct_shadow_cube.vert`, `passes/direct_shadow_ortho.vert`,
`passes/direct_light.comp`; push constants `DIRECT_PUSH`; descriptor set
`FRAME_BINDINGS` (reads u_gb_position, u_gb_normal, u_cube_map, u_ortho_map and the IES
profiles of `set_profiles` in s_ies_profiles; read-writes s_frame_irradiance in GENERAL
layout).

Phong-tessellated and displaced meshes (`set_tessellation`) cast their shadows through
tessellation pipelines of both maps (`passes/direct_shadow_tess.vert`,
`direct_shadow.tesc`, `direct_shadow_{ortho,cube}.tese`) with the G-buffer's surface
and level (set 1: `CASTER_BINDINGS`); without such meshes none is built.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import CASTER_BINDINGS, CONSTANTS, DIRECT_PUSH
from ..render.light_samples import KIND_DISTANT, cube_faces_in_front
from ..vk import sync
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import DEPTH_ATTACHMENT, SAMPLED, Image, Sampler
from ..vk.pipeline import ComputePipeline, Framebuffer, GraphicsPipeline, PipelineLayout, RenderPass
from .ies_tables import IesTables

DEPTH = vk.VK_FORMAT_D32_SFLOAT
SHADOW_READ = vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL
GROUP = CONSTANTS["FRAME_GROUP_SIZE"]
assert KIND_DISTANT == CONSTANTS["DIRECT_KIND_DISTANT"]


class DirectLightPass:
    shaders = ("passes/direct_shadow_cube.vert", "passes/direct_shadow_ortho.vert", "passes/direct_light.comp")
    push = DIRECT_PUSH

    def __init__(self, device, commands, frame_set_layout, cube_face: int = 256, ortho_size: int = 1024,
                 bias_floor: float = 1e-4):
        self.cube_face, self.ortho_size, self.bias_floor = int(cube_face), int(ortho_size), float(bias_floor)
        self.layout = PipelineLayout(device, [frame_set_layout], DIRECT_PUSH.size, "direct/layout")
        self.render_pass = RenderPass(device, "direct/shadow_pass", depth_format=DEPTH)
        self.cube = Image(device, 6 * self.cube_face, self.cube_face, DEPTH, DEPTH_ATTACHMENT | SAMPLED,
                          "direct/cube_map")
        self.ortho = Image(device, self.ortho_size, self.ortho_size, DEPTH, DEPTH_ATTACHMENT | SAMPLED,
                           "direct/ortho_map")
        self.cube_fb = Framebuffer(self.render_pass, 6 * self.cube_face, self.cube_face, "direct/cube_fb",
                                   depth=self.cube)
        self.ortho_fb = Framebuffer(self.render_pass, self.ortho_size, self.ortho_size, "direct/ortho_fb",
                                    depth=self.ortho)
        self.cube_raster = GraphicsPipeline(device, self.layout, self.render_pass, [self.shaders[0]], [3],
                                            "direct/cube_raster")
        self.ortho_raster = GraphicsPipeline(device, self.layout, self.render_pass, [self.shaders[1]], [3],
                                             "direct/ortho_raster")
        self.lookup = ComputePipeline(device, self.layout, self.shaders[2])
        self.device, self.frame_set_layout = device, frame_set_layout
        self.profiles = IesTables(device, "direct/ies_profiles")  # the frame's IES profiles (set_profiles)
        self._bound_sets: list = []  # the frame sets bind_maps wrote: a grown profile buffer is written again
        self.tessellation = None  # rbvk.render.tessellation_buffers.TessellationBuffers, when the scene has some
        self._tess: list = []  # the tessellation pipelines and their set, built by set_tessellation
        # Both maps are bound every dispatch, so both start in the layout they are read in.
        with commands.one_shot("direct/map_layouts") as cmd:
            for img in (self.cube, self.ortho):
                img.transition(cmd, SHADOW_READ)

    def set_tessellation(self, tessellation) -> None:
        """Build (or drop, for None) the tessellation pipelines of both shadow maps."""
        for r in reversed(self._tess):
            r.destroy()
        self._tess, self.tessellation = [], tessellation
        if tessellation is None:
            return
        from ..render.tessellation_buffers import STREAMS

        def keep(r):
            self._tess.append(r)
            return r

        try:
            sampler = keep(Sampler(self.device, "direct/caster_heights_linear"))
            set_layout = keep(DescriptorSetLayout(self.device, CASTER_BINDINGS))
            self.tess_set = keep(DescriptorSet(set_layout, "direct/caster_descriptors"))
            self.tess_set.write("u_caster_heights", tessellation.height_map, sampler)
            self.tess_set.write("u_caster_level", tessellation.level_buffer)
            self.tess_layout = keep(PipelineLayout(self.device, [self.frame_set_layout, set_layout], DIRECT_PUSH.size,
                                                   "direct/tess_layout"))
            streams = [3, dict(STREAMS)["normal"], dict(STREAMS)["surface"]]
            self.tess_raster = {
                kind: keep(GraphicsPipeline(self.device, self.tess_layout, self.render_pass,
                                            ["passes/direct_shadow_tess.vert", "passes/direct_shadow.tesc",
                                             f"passes/direct_shadow_{kind}.tese"], streams,
                                            f"direct/{kind}_raster_tess", patch_vertices=3))
                for kind in ("ortho", "cube")}
        except BaseException:
            self.set_tessellation(None)
            raise

    def bind_maps(self, frame_set, sampler) -> None:
        frame_set.write("u_cube_map", self.cube, sampler, image_layout=SHADOW_READ)
        frame_set.write("u_ortho_map", self.ortho, sampler, image_layout=SHADOW_READ)
        frame_set.write("s_ies_profiles", self.profiles.buffer)
        self._bound_sets.append(frame_set)

    def set_profiles(self, values) -> None:
        """The frame's IES profiles (FrameLights.ies), before any command that binds a set
        of `bind_maps` is recorded: a grown buffer rewrites their descriptors."""
        if self.profiles.update(values):
            for frame_set in self._bound_sets:
                frame_set.write("s_ies_profiles", self.profiles.buffer)

    def record(self, cmd, scene_buffers, samples, frame_set, width: int, height: int, scene_radius: float,
               shadows: bool = True) -> None:
        """Record every sample's map and lookup; the irradiance image must be cleared and
        in GENERAL layout before."""
        far = 4.0 * max(scene_radius, 1e-6) + max((float(np.linalg.norm(s.origin)) for s in samples), default=0.0)
        near = 1e-4 * max(scene_radius, 1e-6)
        for s in samples:
            push = DIRECT_PUSH.zeros()
            push["power_bias"] = [*s.power, self.bias_floor * max(scene_radius, 1e-6)]
            if s.kind == KIND_DISTANT:
                push["row0"], push["row1"], push["row2"], push["row3"] = s.ortho_rows
                push["origin_near"][:3] = s.origin
                push["kind_face_size"] = [s.kind, 0, self.ortho_size, int(shadows)]
                if shadows:
                    self._record_ortho(cmd, scene_buffers, push, frame_set)
            else:
                push["origin_near"] = [*s.origin, near]
                push["normal_far"] = [*s.normal, far]
                if s.shaping is not None:  # ShapingAPI cone and focus, per receiver
                    push["row0"], push["row1"], push["row2"] = s.shaping
                push["kind_face_size"] = [s.kind, 0, self.cube_face, int(shadows)]
                if shadows:
                    self._record_cube(cmd, scene_buffers, push, cube_faces_in_front(s.normal), frame_set)
            self.lookup.bind(cmd)
            self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, frame_set)
            self.layout.push(cmd, push)
            vk.vkCmdDispatch(cmd, -(-width // GROUP), -(-height // GROUP), 1)
            # the next sample adds to the same irradiance texels
            sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)

    def _draw(self, cmd, scene_buffers, kind: str, push, frame_set) -> None:
        """Draw the scene into the bound map: in one draw, or with tessellated meshes in
        runs alternating between the plain and the tessellation pipeline."""
        if not scene_buffers.triangle_count:
            return
        plain = self.ortho_raster if kind == "ortho" else self.cube_raster
        if self.tessellation is None:
            vk.vkCmdBindVertexBuffers(cmd, 0, 1, [scene_buffers.positions.handle], [0])
            vk.vkCmdDraw(cmd, 3 * scene_buffers.triangle_count, 1, 0, 0)
            return
        from ..render.tessellation_buffers import STREAMS

        floats = dict(STREAMS)
        own = dict(zip(floats, self.tessellation.streams))
        for run in self.tessellation.ranges:
            if run.displaced:
                self.tess_raster[kind].bind(cmd)
                self.tess_layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, frame_set)
                self.tess_layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, self.tess_set)
                self.tess_layout.push(cmd, push)
                buffers = [scene_buffers.positions, own["normal"], own["surface"]]
                offsets = [36 * run.start, 36 * run.first_displaced, 12 * floats["surface"] * run.first_displaced]
            else:
                plain.bind(cmd)
                self.layout.push(cmd, push)
                buffers, offsets = [scene_buffers.positions], [36 * run.start]
            vk.vkCmdBindVertexBuffers(cmd, 0, len(buffers), [b.handle for b in buffers], offsets)
            vk.vkCmdDraw(cmd, 3 * run.count, 1, 0, 0)

    def _record_ortho(self, cmd, scene_buffers, push, frame_set) -> None:
        self.ortho_fb.begin(cmd)
        self.ortho_raster.bind(cmd)
        self.layout.push(cmd, push)
        self._draw(cmd, scene_buffers, "ortho", push, frame_set)
        self.ortho_fb.end(cmd)

    def _record_cube(self, cmd, scene_buffers, push, faces, frame_set) -> None:
        self.cube_fb.begin(cmd)
        self.cube_raster.bind(cmd)
        f = self.cube_face
        for face in faces:
            vk.vkCmdSetViewport(cmd, 0, 1, [vk.VkViewport(x=float(face * f), y=0.0, width=float(f), height=float(f),
                                                          minDepth=0.0, maxDepth=1.0)])
            vk.vkCmdSetScissor(cmd, 0, 1, [vk.VkRect2D(offset=vk.VkOffset2D(x=face * f, y=0),
                                                       extent=vk.VkExtent2D(width=f, height=f))])
            push["kind_face_size"][1] = face
            self.layout.push(cmd, push)
            self._draw(cmd, scene_buffers, "cube", push, frame_set)
        self.cube_fb.end(cmd)

    def destroy(self) -> None:
        self.set_tessellation(None)
        for r in (self.profiles, self.lookup, self.ortho_raster, self.cube_raster, self.ortho_fb, self.cube_fb,
                  self.ortho, self.cube, self.render_pass, self.layout):
            r.destroy()
        self._bound_sets = []
