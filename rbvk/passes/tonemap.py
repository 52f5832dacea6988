"""Tone mapping of the dynamic renderer: exposed linear radiance, clamped to [0, 1] and
sRGB-encoded, into the 8-bit display image (what the window shows and PNG frames hold).

Shader `passes/tonemap.comp`; no push constants; descriptor set `FRAME_BINDINGS`
(reads s_frame_radiance, writes s_display, both in GENERAL layout).
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import CONSTANTS
from ..vk.pipeline import ComputePipeline, PipelineLayout

GROUP = CONSTANTS["FRAME_GROUP_SIZE"]


class TonemapPass:
    shaders = ("passes/tonemap.comp",)

    def __init__(self, device, frame_set_layout):
        self.layout = PipelineLayout(device, [frame_set_layout], 0, "tonemap/layout")
        self.pipeline = ComputePipeline(device, self.layout, self.shaders[0])

    def record(self, cmd, frame_set, width: int, height: int) -> None:
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, frame_set)
        vk.vkCmdDispatch(cmd, -(-width // GROUP), -(-height // GROUP), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()
        self.layout.destroy()
