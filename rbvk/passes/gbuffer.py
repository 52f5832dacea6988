"""G-buffer pass of the dynamic renderer: one depth-tested raster of the scene into the
targets of `rbvk.render.gbuffer` (position, normal, albedo, emission, motion, depth).

Shaders `passes/gbuffer.vert` + `passes/gbuffer.frag`; push constants `GBUFFER_PUSH`
(centre-relative world-to-clip rows and the eye); vertex streams from
`rbvk.render.scene_buffers.SceneBuffers` (position, normal, albedo, emission: three
floats each; previous position and object id: four; three vertices a triangle). No culling: single-sided surfaces are seen from
both sides, with the normal turned towards the eye.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import GBUFFER_PUSH
from ..render.gbuffer import DEPTH, TARGETS
from ..vk.pipeline import GraphicsPipeline, PipelineLayout
from ..vk.render_targets import MultiTargetFramebuffer, MultiTargetRenderPass


class GBufferPass:
    shaders = ("passes/gbuffer.vert", "passes/gbuffer.frag")
    push = GBUFFER_PUSH
    outputs = tuple(name for name, _ in TARGETS) + ("depth",)

    def __init__(self, device, gbuffer):
        self.gbuffer = gbuffer
        self.render_pass = MultiTargetRenderPass(device, "gbuffer/pass", tuple(f for _, f in TARGETS), DEPTH)
        self.framebuffer = MultiTargetFramebuffer(self.render_pass, gbuffer.colors, gbuffer.depth, "gbuffer/fb")
        self.layout = PipelineLayout(device, [], GBUFFER_PUSH.size, "gbuffer/layout")
        self.pipeline = GraphicsPipeline(device, self.layout, self.render_pass, list(self.shaders), [3, 3, 3, 3, 4],
                                         "gbuffer/raster")

    def record(self, cmd, scene_buffers, world_to_clip: np.ndarray, eye: np.ndarray) -> None:
        """`world_to_clip` (4, 4) and `eye` (3,) centre-relative."""
        push = GBUFFER_PUSH.zeros()
        push["row0"], push["row1"], push["row2"], push["row3"] = world_to_clip
        push["eye"][:3] = eye
        self.framebuffer.begin(cmd)
        self.pipeline.bind(cmd)
        self.layout.push(cmd, push)
        if scene_buffers.triangle_count:
            streams = scene_buffers.streams
            vk.vkCmdBindVertexBuffers(cmd, 0, len(streams), [s.handle for s in streams], [0] * len(streams))
            vk.vkCmdDraw(cmd, 3 * scene_buffers.triangle_count, 1, 0, 0)
        self.framebuffer.end(cmd)
        self.gbuffer.written()

    def destroy(self) -> None:
        for r in (self.pipeline, self.layout, self.framebuffer, self.render_pass):
            r.destroy()
