"""Rasterize the scene orthographically along the bundle direction.

Variants share one vertex (and optional tessellation) front end and differ in the
fragment stage:

| variant        | fragment stage               | used for                               |
|----------------|------------------------------|----------------------------------------|
| `append`       | linked-list append           | building the bundle (exact ray-plane depth; interpolated when tessellated) |
| `append` (stochastic) | append with probability = opacity | the same, when a surface is not opaque (Enderton et al. 2010) |
| `count`        | per-block atomic counters    | sizing the node buffer, planning tiles |
| `counter_only` | one global atomic            | benchmark: the counter's cost           |
| `empty`        | nothing                      | benchmark: the raster's cost            |
"""
from __future__ import annotations

import vulkan as vk

from ..layouts import TILE_PUSH
from ..vk.pipeline import GraphicsPipeline

FRAGMENT_SOURCES = {
    "append": "passes/bundle_append.frag",
    "count": "passes/bundle_count.frag",
    "counter_only": "passes/bundle_counter_only.frag",
    "empty": "passes/bundle_empty.frag",
}


def tile_push_values(tile, slot: int = 0):
    push = TILE_PUSH.zeros()
    push["x0"], push["y0"], push["width"], push["height"] = tile.x0, tile.y0, tile.width, tile.height
    push["slot"] = slot
    return push


class BundleRasterPass:
    """Pipelines for one geometry layout (flat triangles, or tessellated patches)."""

    def __init__(self, device, layout, render_pass, tessellated: bool, variants=("append", "count"),
                 stochastic: bool = False):
        """`stochastic`: the append variant keeps each fragment with its triangle's
        opacity as probability (the scene has non-opaque surfaces)."""
        self.layout = layout
        self.tessellated = tessellated
        front = (["passes/bundle_tess.vert", "passes/bundle.tesc", "passes/bundle.tese"]
                 if tessellated else ["passes/bundle.vert"])
        streams = [3, 3, 2] if tessellated else [3]
        sources = dict(FRAGMENT_SOURCES)
        if tessellated:  # generated triangles have no stored plane: interpolated depth
            sources["append"] = "passes/bundle_append_tess.frag"
        if stochastic:
            sources["append"] = sources["append"].replace(".frag", "_stochastic.frag")
        self.pipelines = {
            v: GraphicsPipeline(device, layout, render_pass, front + [sources[v]], streams,
                                name=f"bundle/raster_{v}", patch_vertices=3 if tessellated else 0)
            for v in variants
        }

    def record(self, cmd, variant: str, framebuffer, tile, resolution: int, descriptor_set, geometry,
               slot: int = 0) -> None:
        """Draw every triangle into `tile`.

        The viewport is the whole R x R image plane shifted by the tile's origin, so every
        tile sees bit-identical vertex positions and the fill rule decides edge pixels
        exactly as one untiled pass would; the scissor keeps the tile's pixels.
        """
        r = resolution
        framebuffer.begin(cmd, tile.width, tile.height, viewport=(-tile.x0, -tile.y0, r, r))
        self.pipelines[variant].bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, descriptor_set)
        self.layout.push(cmd, tile_push_values(tile, slot))
        if geometry.triangle_count:
            handles = [b.handle for b in geometry.buffers]
            vk.vkCmdBindVertexBuffers(cmd, 0, len(handles), handles, [0] * len(handles))
            vk.vkCmdDraw(cmd, 3 * geometry.triangle_count, 1, 0, 0)
        framebuffer.end(cmd)

    def destroy(self) -> None:
        for p in self.pipelines.values():
            p.destroy()
        self.pipelines = {}
