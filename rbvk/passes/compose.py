"""Compose pass of the dynamic renderer: outgoing radiance from the G-buffer, the frame's
direct irradiance and (with a GI stage) its indirect radiance, times the exposure.

Shader `passes/compose.comp`; push constants `COMPOSE_PUSH` (unoccluded DomeLight
ambient, background radiance, exposure, whether to add indirect light, the camera rays in
the dome texture's frame); descriptor set `FRAME_BINDINGS` (reads u_gb_position,
u_gb_albedo, u_gb_emission, s_frame_irradiance, u_indirect, u_sky; writes
s_frame_radiance).
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import COMPOSE_PUSH, CONSTANTS
from ..vk.pipeline import ComputePipeline, PipelineLayout

GROUP = CONSTANTS["FRAME_GROUP_SIZE"]


class ComposePass:
    shaders = ("passes/compose.comp",)
    push = COMPOSE_PUSH

    def __init__(self, device, frame_set_layout):
        self.layout = PipelineLayout(device, [frame_set_layout], COMPOSE_PUSH.size, "compose/layout")
        self.pipeline = ComputePipeline(device, self.layout, self.shaders[0])

    def record(self, cmd, frame_set, width: int, height: int, ambient: np.ndarray, background: np.ndarray,
               exposure: float, indirect: bool = False, sky: np.ndarray | None = None) -> None:
        """`indirect`: add the GI stage's radiance (u_indirect). `sky` (3, 3): the camera
        rays in the dome texture's frame (rbvk.render.dome_background.ray_basis) when the
        background is `background` times u_sky along each pixel's ray; None: constant."""
        push = COMPOSE_PUSH.zeros()
        push["ambient"][:3], push["background"][:3], push["exposure"][0] = ambient, background, exposure
        push["flags"][0] = int(indirect)
        if sky is not None:
            push["background"][3] = 1.0
            push["sky_origin"][:3], push["sky_x"][:3], push["sky_y"][:3] = sky
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, frame_set)
        self.layout.push(cmd, push)
        vk.vkCmdDispatch(cmd, -(-width // GROUP), -(-height // GROUP), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()
        self.layout.destroy()
