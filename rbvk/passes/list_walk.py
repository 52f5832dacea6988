"""Walk each pixel's list: sort it by depth (then triangle), relinking it front to back.

After this pass every pixel's list runs front to back, so consecutive nodes are the
fragments that see each other along the ray (glsl/passes/list_walk.comp: lists of up to 8
nodes by a sorting network in registers, longer ones by an insertion sort in place).
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import CONSTANTS
from ..vk.pipeline import ComputePipeline
from .bundle_raster import tile_push_values

GROUP = CONSTANTS["WALK_GROUP_SIZE"]


class ListWalkPass:
    def __init__(self, device, layout):
        self.layout = layout
        self.pipeline = ComputePipeline(device, layout, "passes/list_walk.comp")

    def record(self, cmd, tile, descriptor_set, slot: int = 0) -> None:
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, descriptor_set)
        self.layout.push(cmd, tile_push_values(tile, slot))
        vk.vkCmdDispatch(cmd, -(-tile.width // GROUP), -(-tile.height // GROUP), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()
