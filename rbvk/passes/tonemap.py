"""Tone mapping of the dynamic renderer: exposed linear radiance, clamped to [0, 1] or
through the ACES curve (rbvk.render.tonemap mirrors both), sRGB-encoded, into the 8-bit
display image (what the window shows and PNG frames hold).

Shader `passes/tonemap.comp` or `passes/tonemap_aces.comp`; no push constants; descriptor set `FRAME_BINDINGS`
(reads s_frame_radiance, writes s_display, both in GENERAL layout).
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import CONSTANTS
from ..vk.pipeline import ComputePipeline, PipelineLayout

GROUP = CONSTANTS["FRAME_GROUP_SIZE"]


class TonemapPass:
    shaders = ("passes/tonemap.comp", "passes/tonemap_aces.comp")

    def __init__(self, device, frame_set_layout, operator: str = "clamp"):
        self.layout = PipelineLayout(device, [frame_set_layout], 0, "tonemap/layout")
        self.pipeline = ComputePipeline(device, self.layout, self.shaders[("clamp", "aces").index(operator)])

    def record(self, cmd, frame_set, width: int, height: int) -> None:
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, frame_set)
        vk.vkCmdDispatch(cmd, -(-width // GROUP), -(-height // GROUP), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()
        self.layout.destroy()
