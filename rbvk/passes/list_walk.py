"""Walk each pixel's list: sort by depth, relink front to back, record neighbours.

After this pass, for every node: `neighbours[i].front` is the nearest fragment towards
the ray origin and `.behind` the nearest further along d (NODE_NONE where the ray
leaves the scene), and the pixel's list runs front to back. Cost per pixel is O(k^2)
node reads in its list length k (every node scans its list once).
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
