"""Rasterize the scene orthographically along the bundle direction.

Variants share one vertex (and optional tessellation) front end and differ in the
fragment stage:

| variant        | fragment stage               | used for                               |
|----------------|------------------------------|----------------------------------------|
| `append`       | linked-list append           | building the bundle (exact ray-plane depth; interpolated when tessellated) |
| `append` (stochastic) | append with probability = opacity | the same, when a surface is not opaque (Enderton et al. 2010) |
| `append` (textured) | append where an opacity texture keeps it | the same, when a material's opacity is a texture: the vertex or tessellation-evaluation stage passes its st |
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
    """Pipelines for the geometry's kinds of triangles: plain (flat) and, only when some
    are displaced, tessellated patches; each variant draws every triangle."""

    def __init__(self, device, layout, render_pass, geometry, variants=("append", "count")):
        """Pipelines for the kinds of triangles `geometry` has (flat, displaced); where it
        has non-opaque surfaces (geometry.opacity), the append variant keeps each fragment
        with its triangle's opacity as probability (stochastic transparency), and where
        some opacity is a texture (geometry.opacity_textures) it looks the texture up at
        the fragment's st, with a front end that passes st (only for this variant: the
        others consume no st)."""
        self.layout = layout
        self.pipelines: dict[tuple[str, bool], GraphicsPipeline] = {}
        kinds = ([False] if geometry.has_flat else []) + ([True] if geometry.has_tessellated else [])
        for tessellated in kinds:
            front = (["passes/bundle_tess.vert", "passes/bundle.tesc", "passes/bundle.tese"]
                     if tessellated else ["passes/bundle.vert"])
            sources = dict(FRAGMENT_SOURCES)
            if tessellated:  # generated triangles have no stored plane: interpolated depth
                sources["append"] = "passes/bundle_append_tess.frag"
            textured = geometry.opacity_textures is not None
            if geometry.opacity is not None:
                sources["append"] = sources["append"].replace(".frag", "_textured.frag" if textured
                                                              else "_stochastic.frag")
            for v in variants:
                stages = front
                if textured and v == "append":
                    stages = [s.replace("bundle.vert", "bundle_textured.vert").replace("bundle.tese", "bundle_textured.tese")
                              for s in front]
                self.pipelines[v, tessellated] = GraphicsPipeline(
                    device, layout, render_pass, stages + [sources[v]], [3, 3, 2] if tessellated else [3],
                    name=f"bundle/raster_{v}" + ("_tess" if tessellated else ""),
                    patch_vertices=3 if tessellated else 0)

    @property
    def tessellated(self) -> bool:
        return any(t for _, t in self.pipelines)

    def record(self, cmd, variant: str, framebuffer, tile, resolution: int, descriptor_set, geometry,
               slot: int = 0) -> None:
        """Draw every triangle into `tile`.

        The viewport is the whole R x R image plane shifted by the tile's origin, so every
        tile sees bit-identical vertex positions and the fill rule decides edge pixels
        exactly as one untiled pass would; the scissor keeps the tile's pixels.
        Displaced runs bind their streams at the run's first row and pass the run's first
        triangle id as firstInstance (bundle_tess.vert adds it); plain runs keep
        gl_VertexIndex / 3 as the id through firstVertex.
        """
        r = resolution
        framebuffer.begin(cmd, tile.width, tile.height, viewport=(-tile.x0, -tile.y0, r, r))
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, descriptor_set)
        self.layout.push(cmd, tile_push_values(tile, slot))
        bound = None
        for run in geometry.ranges:
            if bound != run.displaced:
                self.pipelines[variant, run.displaced].bind(cmd)
                bound = run.displaced
            if run.displaced:
                handles = [b.handle for b in geometry.buffers[:3]]
                offsets = [36 * run.start, 36 * run.first_displaced, 24 * run.first_displaced]
                vk.vkCmdBindVertexBuffers(cmd, 0, 3, handles, offsets)
                vk.vkCmdDraw(cmd, 3 * run.count, 1, 0, run.start)
            else:
                vk.vkCmdBindVertexBuffers(cmd, 0, 1, [geometry.buffers[0].handle], [0])
                vk.vkCmdDraw(cmd, 3 * run.count, 1, 3 * run.start, 0)
        framebuffer.end(cmd)

    def destroy(self) -> None:
        for p in self.pipelines.values():
            p.destroy()
        self.pipelines = {}
