"""G-buffer pass of the dynamic renderer: one depth-tested raster of the scene into the
targets of `rbvk.render.gbuffer` (position, normal, albedo, emission, motion, depth).

Shaders `passes/gbuffer.vert` + `passes/gbuffer.frag`; push constants `GBUFFER_PUSH`
(centre-relative world-to-clip rows and the eye); vertex streams from
`rbvk.render.scene_buffers.SceneBuffers` (position, normal, albedo, emission: three
floats each; previous position and object id: four; three vertices a triangle). No culling: single-sided surfaces are seen from
both sides, with the normal turned towards the eye.

Phong-tessellated and displaced meshes (rbvk.bake.displacement.load_tessellation) are
drawn through a second pipeline, `passes/gbuffer_tess.vert` + `gbuffer.tesc` +
`gbuffer.tese` + the same fragment shader, with the bake's surface functions
(glsl/include/tessellation.glsl) and the streams of rbvk.render.tessellation_buffers; the
two pipelines draw alternating runs of triangles. A scene without such meshes builds
neither the tessellation pipeline nor its descriptor set.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import GBUFFER_BINDINGS, GBUFFER_PUSH
from ..render.gbuffer import DEPTH, TARGETS
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import Sampler
from ..vk.pipeline import GraphicsPipeline, PipelineLayout
from ..vk.render_targets import MultiTargetFramebuffer, MultiTargetRenderPass


class GBufferPass:
    shaders = ("passes/gbuffer.vert", "passes/gbuffer.frag")
    push = GBUFFER_PUSH
    outputs = tuple(name for name, _ in TARGETS) + ("depth",)

    tess_shaders = ("passes/gbuffer_tess.vert", "passes/gbuffer.tesc", "passes/gbuffer.tese", "passes/gbuffer.frag")
    #: the scene's streams the tessellation pipeline reads (SceneBuffers.streams indices: position, albedo,
    #: emission, previous), then the TessellationBuffers streams
    tess_scene_streams = (0, 2, 3, 4)

    def __init__(self, device, gbuffer, tessellation=None):
        """`tessellation`: the scene's rbvk.render.tessellation_buffers.TessellationBuffers, or None."""
        self.gbuffer, self.tessellation = gbuffer, tessellation
        self.tess_pipeline = self.tess_layout = self.tess_set_layout = self.tess_set = self.sampler = None
        self.tess_level = None  # the level of the last frame's tessellated draw
        self.render_pass = MultiTargetRenderPass(device, "gbuffer/pass", tuple(f for _, f in TARGETS), DEPTH)
        self.framebuffer = MultiTargetFramebuffer(self.render_pass, gbuffer.colors, gbuffer.depth, "gbuffer/fb")
        self.layout = PipelineLayout(device, [], GBUFFER_PUSH.size, "gbuffer/layout")
        self.pipeline = GraphicsPipeline(device, self.layout, self.render_pass, list(self.shaders), [3, 3, 3, 3, 4],
                                         "gbuffer/raster")
        if tessellation is not None:
            try:
                self._build_tessellation(device, tessellation)
            except BaseException:
                self.destroy()
                raise

    def _build_tessellation(self, device, tessellation) -> None:
        from ..render.tessellation_buffers import STREAMS
        from ..vk.errors import RbvkError

        if not device.has_tessellation:
            raise RbvkError(f"{device.record.name}: the scene has Phong-tessellated or displaced meshes but the "
                            "device lacks tessellationShader (use --tessellation off)")
        self.sampler = Sampler(device, "gbuffer/heights_linear")
        self.tess_set_layout = DescriptorSetLayout(device, GBUFFER_BINDINGS)
        self.tess_set = DescriptorSet(self.tess_set_layout, "gbuffer/tess_descriptors")
        self.tess_set.write("u_surface_heights", tessellation.height_map, self.sampler)
        self.tess_layout = PipelineLayout(device, [self.tess_set_layout], GBUFFER_PUSH.size, "gbuffer/tess_layout")
        self.tess_pipeline = GraphicsPipeline(device, self.tess_layout, self.render_pass, list(self.tess_shaders),
                                              [3, 3, 3, 4] + [n for _, n in STREAMS], "gbuffer/raster_tess",
                                              patch_vertices=3)

    def record(self, cmd, scene_buffers, world_to_clip: np.ndarray, eye: np.ndarray, tess_level: float = 1.0) -> None:
        """`world_to_clip` (4, 4) and `eye` (3,) centre-relative; `tess_level` the
        tessellated meshes' level this frame (TessellationBuffers.level)."""
        push = GBUFFER_PUSH.zeros()
        push["row0"], push["row1"], push["row2"], push["row3"] = world_to_clip
        push["eye"][:3] = eye
        push["tessellation"][0] = tess_level
        self.framebuffer.begin(cmd)
        if scene_buffers.triangle_count and self.tessellation is None:
            self.pipeline.bind(cmd)
            self.layout.push(cmd, push)
            streams = scene_buffers.streams
            vk.vkCmdBindVertexBuffers(cmd, 0, len(streams), [s.handle for s in streams], [0] * len(streams))
            vk.vkCmdDraw(cmd, 3 * scene_buffers.triangle_count, 1, 0, 0)
        elif scene_buffers.triangle_count:
            self._record_runs(cmd, scene_buffers, push)
            self.tess_level = tess_level
        self.framebuffer.end(cmd)
        self.gbuffer.written()

    def _record_runs(self, cmd, scene_buffers, push) -> None:
        from ..render.scene_buffers import FLOATS, STREAMS
        from ..render.tessellation_buffers import STREAMS as TESS_STREAMS

        for run in self.tessellation.ranges:
            if run.displaced:
                self.tess_pipeline.bind(cmd)
                self.tess_layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, self.tess_set)
                self.tess_layout.push(cmd, push)
                scene = [scene_buffers.streams[i] for i in self.tess_scene_streams]
                offsets = [12 * FLOATS[STREAMS[i]] * run.start for i in self.tess_scene_streams]
                offsets += [12 * n * run.first_displaced for _, n in TESS_STREAMS]
                buffers = scene + self.tessellation.streams
            else:
                self.pipeline.bind(cmd)
                self.layout.push(cmd, push)
                buffers = scene_buffers.streams
                offsets = [12 * FLOATS[name] * run.start for name in STREAMS]
            vk.vkCmdBindVertexBuffers(cmd, 0, len(buffers), [b.handle for b in buffers], offsets)
            vk.vkCmdDraw(cmd, 3 * run.count, 1, 0, 0)

    def destroy(self) -> None:
        for r in (self.tess_pipeline, self.tess_layout, self.tess_set, self.tess_set_layout, self.sampler,
                  self.pipeline, self.layout, self.framebuffer, self.render_pass):
            if r is not None:
                r.destroy()
