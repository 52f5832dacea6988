"""Imperfect shadow maps (Ritschel et al. 2008): low-resolution paraboloid depth maps, one
per VPL, from a point set instead of the triangles.

Steps, recorded into one command buffer: clear the splat buffer to +inf; **splat**
(`ism_splat.comp`) every scene point of a map's subset into that map as one texel,
nearest distance kept; **pull-push** (`ism_pull_push.comp`) fills the holes between
splats. The maps stay in a storage buffer [vpl][y][x] (the atlas, `atlas()` tiles it
into one image); `glsl/include/ism.glsl` has the lookup the gather uses, and
`visibility()` runs it for given (point, VPL) pairs.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import ISM_BINDINGS, ISM_PUSH, VPL
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.pipeline import ComputePipeline, PipelineLayout
from ..vk.query import mark_if

EMPTY_BITS = 0x7F800000  # +inf as float bits: the splat buffer's clear value
MAX_SIZE = 64  # the pull-push keeps a whole map's pyramid in shared memory
DEFAULT_BIAS = 0.04
DEFAULT_SLOPE_BIAS = 1.5


class ImperfectShadowMaps:
    """ISMs of up to `max_vpls` VPLs of size x size texels over `points` (P, 3)
    centre-relative scene points; map v splats points i with i % point_stride == v %
    point_stride (1: every point in every map)."""

    def __init__(self, device, commands, points: np.ndarray, max_vpls: int, size: int = 64, point_stride: int = 1,
                 bias: float = DEFAULT_BIAS, slope_bias: float = DEFAULT_SLOPE_BIAS, point_radius: float = 0.0,
                 footprint: float = 1.0):
        """`point_radius` (m): the disc one point stands for, sqrt(area / (pi points)) for
        points spread over `area`; 0 splats single texels. `footprint` scales it."""
        if size > MAX_SIZE or size & (size - 1):
            raise ValueError(f"ISM size must be a power of two up to {MAX_SIZE}, not {size}")
        self.device, self.commands = device, commands
        self.size, self.max_vpls, self.point_stride = int(size), int(max_vpls), int(point_stride)
        self.bias, self.slope_bias = float(bias), float(slope_bias)
        self.point_radius = float(point_radius) * float(footprint)
        self.point_count = len(points)
        self.set_layout = DescriptorSetLayout(device, ISM_BINDINGS)
        self.layout = PipelineLayout(device, [self.set_layout], ISM_PUSH.size, "ism/layout")
        self.splat = ComputePipeline(device, self.layout, "passes/ism_splat.comp")
        self.pull_push = ComputePipeline(device, self.layout, "passes/ism_pull_push.comp")
        self.query = ComputePipeline(device, self.layout, "passes/ism_query.comp")
        data = np.zeros((max(self.point_count, 1), 4), np.float32)
        data[:self.point_count, :3] = points
        self.points = Buffer(device, data.nbytes, buf.STORAGE | buf.TRANSFER_DST, "ism/points")
        self.points.upload(commands, data)
        self.vpls = Buffer(device, VPL.size * max(self.max_vpls, 1), buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                           "ism/vpls")
        texels = max(self.max_vpls, 1) * self.size * self.size
        self.splats = Buffer(device, 4 * texels, buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC, "ism/splats")
        self.depth = Buffer(device, 4 * texels, buf.STORAGE | buf.TRANSFER_SRC, "ism/depth")
        self.descriptors = DescriptorSet(self.set_layout, "ism/descriptors")
        for name, b in (("s_ism_points", self.points), ("s_ism_vpls", self.vpls), ("s_ism_splat", self.splats),
                        ("s_ism_depth", self.depth)):
            self.descriptors.write(name, b)
        self._queries = self._visible = None
        self.vpl_count = 0

    def push(self, query_count: int = 0) -> np.ndarray:
        push = ISM_PUSH.zeros()
        push["vpl_count"], push["point_count"], push["map_size"] = self.vpl_count, self.point_count, self.size
        push["point_stride"], push["query_count"], push["bias"] = self.point_stride, query_count, self.bias
        push["slope_bias"], push["point_radius"] = self.slope_bias, self.point_radius
        return push

    def set_vpls(self, vpls: np.ndarray) -> None:
        """Upload the VPLs (a layouts.VPL array, at most max_vpls) the next maps are for."""
        if len(vpls) > self.max_vpls:
            raise ValueError(f"{len(vpls)} VPLs exceed the {self.max_vpls} the ISMs were made for")
        self.vpl_count = len(vpls)
        if len(vpls):
            self.vpls.upload(self.commands, np.ascontiguousarray(vpls, VPL.dtype))

    def read_vpls(self) -> np.ndarray:
        """The VPLs the maps are for (as uploaded, or as the GPU sampler drew them)."""
        return self.vpls.read(self.commands, VPL.dtype, self.vpl_count)

    def record(self, cmd, timer=None) -> None:
        """Record clear, splat and pull-push of the current VPLs' maps (`timer`, a
        TimestampPool, gets the marks ism_splat and ism_pull_push)."""
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER, sync.TRANSFER, sync.SHADER_RW | sync.TRANSFER_RW,
                            sync.TRANSFER_W)
        vk.vkCmdFillBuffer(cmd, self.splats.handle, 0, self.splats.size, EMPTY_BITS)
        sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
        if not self.vpl_count:
            return
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
        self.layout.push(cmd, self.push())
        mark_if(timer, cmd, "ism_splat")
        self.splat.bind(cmd)
        vk.vkCmdDispatch(cmd, -(-max(self.point_count, 1) // 64), self.vpl_count, 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        mark_if(timer, cmd, "ism_pull_push")
        self.pull_push.bind(cmd)
        vk.vkCmdDispatch(cmd, self.vpl_count, 1, 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def run(self, vpls: np.ndarray) -> None:
        self.set_vpls(vpls)
        with self.commands.one_shot("ism/run") as cmd:
            self.record(cmd)

    def maps(self) -> np.ndarray:
        """(vpls, size, size) distances after pull-push (+inf where the map is empty)."""
        return self.depth.read(self.commands, np.float32, self.vpl_count * self.size ** 2).reshape(
            self.vpl_count, self.size, self.size)

    def atlas(self, maps_per_row: int = 16) -> np.ndarray:
        """The maps tiled into one image, maps_per_row side by side (unused tiles +inf)."""
        maps = self.maps()
        rows = -(-len(maps) // maps_per_row)
        out = np.full((rows * self.size, maps_per_row * self.size), np.inf, np.float32)
        for v, m in enumerate(maps):
            r, c = divmod(v, maps_per_row)
            out[r * self.size:(r + 1) * self.size, c * self.size:(c + 1) * self.size] = m
        return out

    def visibility(self, points: np.ndarray, normals: np.ndarray, vpl_index: np.ndarray) -> np.ndarray:
        """The gather's ISM lookup for each (point (n, 3), its surface normal (n, 3), VPL
        index (n,)): 1 visible, 0 not."""
        n = len(points)
        queries = np.zeros((max(n, 1), 2, 4), np.float32)
        queries[:n, 0, :3] = points
        queries[:n, 0, 3] = np.asarray(vpl_index, np.uint32).view(np.float32)
        queries[:n, 1, :3] = normals
        if self._queries is None or self._queries.size < queries.nbytes:
            # kept (grown when needed) and destroyed with the maps: a descriptor never
            # points at a freed buffer, even where the shaders bound with it do not read it
            for b in (self._queries, self._visible):
                if b is not None:
                    b.destroy()
            self._queries = Buffer(self.device, queries.nbytes, buf.STORAGE | buf.TRANSFER_DST, "ism/queries")
            self._visible = Buffer(self.device, queries.nbytes // 8, buf.STORAGE | buf.TRANSFER_SRC, "ism/visible")
            self.descriptors.write("s_ism_queries", self._queries)
            self.descriptors.write("s_ism_visible", self._visible)
        self._queries.upload(self.commands, queries)
        with self.commands.one_shot("ism/query") as cmd:
            sync.memory_barrier(cmd, sync.TRANSFER | sync.COMPUTE, sync.COMPUTE,
                                sync.TRANSFER_W | sync.SHADER_RW, sync.SHADER_RW)
            self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.descriptors)
            self.layout.push(cmd, self.push(n))
            self.query.bind(cmd)
            vk.vkCmdDispatch(cmd, -(-max(n, 1) // 64), 1, 1)
            sync.memory_barrier(cmd, sync.COMPUTE, sync.TRANSFER, sync.SHADER_RW, sync.TRANSFER_RW)
        return self._visible.read(self.commands, np.float32, n)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.descriptors, self._visible, self._queries, self.depth, self.splats, self.vpls, self.points,
                  self.query, self.pull_push, self.splat, self.layout, self.set_layout):
            if r is not None:
                r.destroy()
