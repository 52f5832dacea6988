"""Imperfect ray-bundle tracing: fill a bundle's per-pixel lists from point splats.

The seed (Tokuyoshi & Sekine 2012, "imperfect ray-bundle tracing") approximates the
scene's geometry by points, as imperfect shadow maps do, and so inherits their pros and
cons: the cost scales with the point count, not with the triangles, but a surface has
holes where no disc covers a pixel, and discs reach past a surface's edges.

`SplatPoints.sample` draws N points uniform over the surface area
(rbvk/render/gi/points.py), each on one triangle. Each stands for a disc in its
triangle's plane of area `coverage` x (surface area / N): r = sqrt(coverage A / (pi N)).
Points uniform over the area are a Poisson process, so a pixel centre on a flat surface
away from its edges is covered by no disc with probability exp(-coverage), whatever N
(the Boolean model): coverage 3 (the default) leaves 5 % holes, and puts on average 3
fragments of a surface into each pixel it covers. N sets the disc radius, hence how far
splats bleed past edges and corners (proportional to 1 / sqrt(N)). A splat reaches at
most SPLAT_MAX_REACH pixels from its centre, so N is raised to at least
coverage A / (pi (SPLAT_MAX_REACH pixel)^2), where a disc just fits
(`SplatPoints.count_for`); larger discs would be cut and leave more holes.

`BundleSplatPass` replaces the triangle raster (rbvk/passes/bundle_raster.py) in a
`RayBundleTracer(raster=splat_raster(points))`: the same variants (per-block count,
total count, append) as compute dispatches, one invocation per point
(glsl/include/bundle_splat.glsl says what each covered pixel gets: the triangle path's
exact plane depth, triangle id and facing bit). The lists' format is unchanged, so the
walk and every consumer (the eye connection) read them as they read the triangles'.
Overlapping discs of one surface would put it into a pixel about `coverage` times, and
the walk costs O(k^2) in a list's length k: the append merges a splat into the last one
splatted at its pixel when both face the ray alike and their planes meet it within
SPLAT_MERGE_PIXELS pixels (one node per surface; the points are sorted by triangle,
then in Z-order, so a surface's splats follow each other), so the count is an upper
bound of the lists (`count_bounds`). Which of two merged triangles keeps the node may
differ from run to run (the order of atomics); a pixel's lists are otherwise the same.
Not supported: displaced (tessellated) and non-opaque geometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import vulkan as vk

from ..layouts import CONSTANTS, SPLAT_BINDINGS, SPLAT_POINT, TILE_PUSH
from ..render.gi.points import sample_surface_points
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.errors import RbvkError
from ..vk.image import STORAGE, TRANSFER_DST, Image
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

MAX_REACH = CONSTANTS["SPLAT_MAX_REACH"]
NODE_NONE = CONSTANTS["NODE_NONE"]
GROUP = 64  # bundle_splat.glsl's local_size_x
SOURCES = {
    "append": "passes/bundle_splat_append.comp",
    "count": "passes/bundle_splat_count.comp",
    "counter_only": "passes/bundle_splat_counter_only.comp",
}


def morton_codes(positions: np.ndarray, bits: int = 10) -> np.ndarray:
    """Z-order codes of points quantized to 2^bits cells a side of their bounding box."""
    lo, hi = positions.min(0), positions.max(0)
    cells = np.clip(((positions - lo) / np.maximum(hi - lo, 1e-30) * (1 << bits)).astype(np.int64), 0, (1 << bits) - 1)
    code = np.zeros(len(positions), np.int64)
    for bit in range(bits):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return code


def triangle_areas(local: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0]), axis=1)


@dataclass
class SplatPoints:
    """Points (N, 3) relative to the bundle geometry's centre, their triangles (N,) and
    the one disc radius (m) they share."""

    positions: np.ndarray
    triangles: np.ndarray
    radius: float
    requested: int

    @staticmethod
    def count_for(requested: int, area: float, pixel_size: float, coverage: float) -> int:
        """`requested`, raised until a disc of coverage x area / N fits SPLAT_MAX_REACH pixels."""
        fit = coverage * area / (math.pi * (MAX_REACH * pixel_size) ** 2)
        return max(int(requested), math.ceil(fit))

    @classmethod
    def sample(cls, local_triangles: np.ndarray, requested: int, pixel_size: float, rng: np.random.Generator,
               coverage: float = 3.0) -> "SplatPoints":
        """Points on `local_triangles` ((T, 3, 3), centre-relative) for bundles of pixels
        `pixel_size` (m): see the module docstring for the count and radius."""
        if not coverage > 0:
            raise ValueError(f"splat coverage must be > 0, got {coverage!r}")
        tris = np.asarray(local_triangles, np.float64).reshape(-1, 3, 3)
        area = float(triangle_areas(tris).sum())
        if area <= 0.0:
            return cls(np.zeros((0, 3)), np.zeros(0, np.int64), 0.0, int(requested))
        n = cls.count_for(requested, area, pixel_size, coverage)
        positions, which = sample_surface_points(tris, n, rng, return_triangles=True)
        order = np.lexsort((morton_codes(positions), which))  # by triangle, nearby points one after another
        return cls(positions[order], which[order], math.sqrt(coverage * area / (math.pi * n)), int(requested))

    def __len__(self) -> int:
        return len(self.positions)

    def packed(self) -> np.ndarray:
        out = SPLAT_POINT.zeros(max(len(self), 1))
        out["position"][: len(self), :3] = self.positions
        out["position"][: len(self), 3] = self.radius
        out["prim"][: len(self), 0] = self.triangles
        return out


class BundleSplatPass:
    """The tracer's raster stage from point splats (`RayBundleTracer(raster=splat_raster(points))`)."""

    tessellated = False
    count_bounds = True  # the append skips repeated fragments the count includes

    def __init__(self, tracer, points: SplatPoints, variants):
        geometry, device = tracer.geometry, tracer.device
        if geometry.has_tessellated:
            raise RbvkError("imperfect ray-bundle tracing (point splats) does not support displaced meshes")
        if geometry.opacity is not None:
            raise RbvkError("imperfect ray-bundle tracing (point splats) does not support non-opaque surfaces")
        unknown = set(variants) - set(SOURCES)
        if unknown:
            raise ValueError(f"point splats have no {sorted(unknown)} variant (only {sorted(SOURCES)})")
        self.points = points
        self.count = len(points)
        self.pipelines: dict[str, ComputePipeline] = {}
        self._owned = []
        try:
            self.set_layout = DescriptorSetLayout(device, SPLAT_BINDINGS)
            self._owned.append(self.set_layout)
            self.layout = PipelineLayout(device, [tracer.set_layout, self.set_layout], TILE_PUSH.size, "splat/layout")
            self._owned.append(self.layout)
            packed = points.packed()
            self.buffer = Buffer(device, packed.nbytes, buf.STORAGE | buf.TRANSFER_DST, "splat/points")
            self._owned.append(self.buffer)
            self.buffer.upload(tracer.commands, packed)
            self.descriptors = DescriptorSet(self.set_layout, "splat/descriptors")
            self._owned.append(self.descriptors)
            self.descriptors.write("s_splat_points", self.buffer)
            edge = min(tracer.resolution, tracer.max_edge)  # no tile is larger
            self.last = Image(device, edge, edge, vk.VK_FORMAT_R32_UINT, STORAGE | TRANSFER_DST, "splat/last")
            self._owned.append(self.last)
            with tracer.commands.one_shot("splat/last_layout") as cmd:
                self.last.transition(cmd, vk.VK_IMAGE_LAYOUT_GENERAL)
            self.descriptors.write("s_splat_last", self.last)
            for v in variants:
                self.pipelines[v] = ComputePipeline(device, self.layout, SOURCES[v])
        except BaseException:
            self.destroy()
            raise

    def record(self, cmd, variant: str, framebuffer, tile, resolution: int, descriptor_set, geometry,
               slot: int = 0) -> None:
        """Splat every point into `tile` (BundleRasterPass.record's signature; the
        framebuffer is not used: this is compute)."""
        # The tracer's barriers name the fragment stage around its raster: widen them to compute.
        sync.memory_barrier(cmd, sync.TRANSFER | sync.FRAGMENT | sync.COMPUTE, sync.COMPUTE | sync.TRANSFER,
                            sync.TRANSFER_W | sync.SHADER_RW, sync.SHADER_RW | sync.TRANSFER_W)
        if variant == "append":
            self.last.clear_uint(cmd, NODE_NONE)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
        if self.count:
            bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
            self.pipelines[variant].bind(cmd)
            self.layout.bind(cmd, bind, descriptor_set)
            self.layout.bind(cmd, bind, self.descriptors)
            self.layout.push(cmd, tile_push_values(tile, slot))
            vk.vkCmdDispatch(cmd, -(-self.count // GROUP), 1, 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.FRAGMENT | sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def destroy(self) -> None:
        for p in self.pipelines.values():
            p.destroy()
        self.pipelines = {}
        for r in reversed(self._owned):
            r.destroy()
        self._owned = []


def splat_raster(points: SplatPoints):
    """The `raster` argument of RayBundleTracer that splats `points` instead of drawing triangles."""
    return lambda tracer, variants: BundleSplatPass(tracer, points, variants)
