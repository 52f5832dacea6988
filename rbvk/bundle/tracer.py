"""The ray-bundle primitive: per-pixel linked lists of every fragment along a direction.

For each direction the tracer runs, in order:

1. **count** (when the node buffer's size is not known to suffice): rasterize with a
   fragment stage that only counts fragments per 16x16 block; plan tiles so the
   fullest tile fits one storage-buffer binding, and size the node buffer exactly;
2. per tile, **build**: clear the head image, rasterize every triangle appending
   fragments to per-pixel lists, then **walk** the lists (sort each front to back in
   place: consecutive nodes of a list are then neighbours along the ray).

Command buffers are recorded once per tile plan and reused across directions: the
direction reaches the shaders through a host-mapped uniform buffer.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np
import vulkan as vk

from ..layouts import (BUNDLE_BINDINGS, BUNDLE_COUNTERS, BUNDLE_NODE, BUNDLE_PARAMS, CONSTANTS,
                       TILE_PUSH)
from ..passes.bundle_raster import BundleRasterPass
from ..passes.list_walk import ListWalkPass
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.commands import CommandPool
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.errors import OutOfDeviceMemory, RbvkError
from ..vk.image import SAMPLED, STORAGE, TRANSFER_DST, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import Framebuffer, PipelineLayout, RenderPass
from ..vk.query import TimestampPool
from .frame import BundleFrame, basis_for_direction, make_frame
from .geometry import BundleGeometry
from .tiling import Tile, TilePlan, grid_tiles, plan_tiles

NODE_NONE = CONSTANTS["NODE_NONE"]
SLOTS = CONSTANTS["BATCH_SLOTS"]
OVERFLOW_HEADROOM = 1.25  # node-buffer growth after a speculative batch overflowed (trace_batch)
BLOCK = 16  # counting-block edge: tiles are whole blocks, so small blocks plan tight tiles
log = logging.getLogger("rbvk.bundle")
ALL_SHADERS = sync.FRAGMENT | sync.COMPUTE | vk.VK_PIPELINE_STAGE_VERTEX_SHADER_BIT


class _ListsDoNotFit(Exception):
    """Internal: a plan's lists were refused device memory; the limits are lowered, plan again."""


@dataclass
class DirectionStats:
    direction: np.ndarray
    fragments: int
    tiles: int
    counted: bool
    gpu_ms: dict[str, float]
    wall_ms: float

    @property
    def host_ms(self) -> float:
        """Wall time not covered by GPU work: Python, submission and waiting overhead."""
        return max(self.wall_ms - sum(self.gpu_ms.values()), 0.0)


@dataclass
class BundleTile:
    """One finished tile; its lists live in the tracer's buffers until the next tile."""

    tracer: "RayBundleTracer"
    frame: BundleFrame
    tile: Tile
    fragments: int
    max_list: int
    gpu_ms: dict[str, float] = field(default_factory=dict)

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(heads (h, w) uint32, nodes) copied to the host."""
        t = self.tracer
        heads = t.heads.read(t.commands)[: self.tile.height, : self.tile.width]
        nodes = t.nodes.read(t.commands, BUNDLE_NODE.dtype, self.fragments)
        return heads, nodes


class RayBundleTracer:
    """Traces ray-bundles of `geometry` at R x R.

    max_nodes caps the nodes of one tile (default: what one storage-buffer binding and
    one allocation can hold); lowering it forces tiling. recount="always" runs the
    counting pass for every direction; the default reuses the last plan while it fits
    (overflow is detected and repaired by counting then). `raster(tracer, variants)`
    builds another fill of the same lists in place of the triangle raster: the point
    splats of imperfect ray-bundle tracing (rbvk.passes.bundle_splat.splat_raster).
    """

    def __init__(self, device, geometry: BundleGeometry, resolution: int, max_nodes: int | None = None,
                 recount: str = "on_overflow", benchmark_variants: bool = False, raster=None):
        self.device, self.geometry, self.resolution = device, geometry, int(resolution)
        limits = device.limits
        binding_bytes = min(limits["maxStorageBufferRange"], limits["maxMemoryAllocationSize"])
        self.max_nodes = min(max_nodes or binding_bytes // BUNDLE_NODE.size, binding_bytes // BUNDLE_NODE.size)
        self.max_edge = min(limits["maxFramebufferWidth"], limits["maxFramebufferHeight"], limits["maxImageDimension2D"])
        if not limits.get("computeSubgroupArithmetic", True):
            raise RbvkError(f"{device.record.name}: ray-bundle tracing needs subgroup arithmetic in compute shaders "
                            "(VK_SUBGROUP_FEATURE_ARITHMETIC_BIT), which this device lacks")
        if self.resolution > limits["maxViewportDimension"] or self.resolution < 1:
            raise RbvkError(f"bundle resolution {self.resolution} outside 1..{limits['maxViewportDimension']} "
                            f"(the viewport limit of {device.record.name})")
        self.recount = recount
        self.memory_limited = False  # max_nodes or max_edge lowered because device memory refused the lists
        self.block_shift = BLOCK.bit_length() - 1
        self.blocks_per_row = -(-self.resolution // BLOCK)
        tessellated = geometry.has_tessellated
        if tessellated and not device.has_tessellation:
            raise RbvkError(f"{device.record.name}: the scene has displacement but the device lacks tessellationShader")

        self.commands = CommandPool(device, "bundle/commands")
        self.set_layout = DescriptorSetLayout(device, BUNDLE_BINDINGS)
        self.layout = PipelineLayout(device, [self.set_layout], TILE_PUSH.size, "bundle/layout")
        self.render_pass = RenderPass(device, "bundle/render_pass")
        variants = ("append", "count", "counter_only") + (("empty",) if benchmark_variants else ())
        self.raster = (BundleRasterPass(device, self.layout, self.render_pass, geometry, variants) if raster is None
                       else raster(self, variants))
        self.micro_edge: float | None = None  # longest displaced micro-triangle edge, when chosen here
        self.tess_level = self._tess_level(limits) if tessellated else 0.0
        self.walk = ListWalkPass(device, self.layout)
        self.descriptors = DescriptorSet(self.set_layout, "bundle/descriptors")

        self.params = Buffer(device, SLOTS * BUNDLE_PARAMS.size, buf.UNIFORM, "bundle/params", host=True)
        self.counters = Buffer(device, SLOTS * BUNDLE_COUNTERS.size,
                               buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC, "bundle/counters")
        self.counters_host = Buffer(device, SLOTS * BUNDLE_COUNTERS.size, buf.TRANSFER_DST, "bundle/counters_host",
                                    host=True, readback=True)
        n_blocks = self.blocks_per_row ** 2
        self.block_counts = Buffer(device, 4 * n_blocks, buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                                   "bundle/block_counts")
        self.block_counts_host = Buffer(device, 4 * n_blocks, buf.TRANSFER_DST, "bundle/block_counts_host",
                                        host=True, readback=True)
        self.descriptors.write("u_params", self.params)
        self.descriptors.write("s_counters", self.counters)
        self.descriptors.write("s_block_counts", self.block_counts)
        # Every binding must point at a live resource before any pass runs (lavapipe reads
        # the whole set at bind time): the scene's height map and planes, or stand-ins.
        self._stand_ins = []
        planes = geometry.planes
        if planes is None:  # empty scene
            planes = Buffer(device, 16, buf.STORAGE, "bundle/no_planes")
            self._stand_ins.append(planes)
        self.descriptors.write("s_planes", planes)
        opacity = geometry.opacity
        if opacity is None:  # all opaque: the plain append variant never reads it
            opacity = Buffer(device, 16, buf.STORAGE, "bundle/no_opacity")
            self._stand_ins.append(opacity)
        self.descriptors.write("s_opacity", opacity)
        for key, b in geometry.opacity_texture_bindings(device, self._stand_ins, "bundle").items():
            self.descriptors.write(f"s_opacity_{key}", b)
        self.direction_serial = 0  # seeds the stochastic-transparency hash, one per direction
        if tessellated:
            self.descriptors.write("u_height_map", geometry.height_image, geometry.sampler)
        else:
            flat = Image(device, 1, 1, vk.VK_FORMAT_R32_SFLOAT, SAMPLED | TRANSFER_DST, "bundle/no_height_map")
            flat.upload(self.commands, np.zeros((1, 1), np.float32))
            sampler = Sampler(device, "bundle/no_height_sampler")
            self._stand_ins += [sampler, flat]
            self.descriptors.write("u_height_map", flat, sampler)

        self.count_edge = min(self.resolution, self.max_edge)
        self.count_framebuffer = Framebuffer(self.render_pass, self.count_edge, self.count_edge, "bundle/count_fb")
        self.count_cmd = self.commands.allocate("bundle/count")
        self.count_timer = TimestampPool(device, 2, "bundle/count_timer")

        # The image plane: the scene's bounding disk, or a sector's (set_focus).
        self.focus_offset, self.plane_radius = np.zeros(3), float(geometry.radius)
        self.plan: TilePlan | None = None
        self.heads: Image | None = None
        self.nodes: Buffer | None = None
        self.build_framebuffer: Framebuffer | None = None
        self.capacity = 0
        self._tile_cmds: list = []
        self._tile_timers: list[TimestampPool] = []
        self._variant_cmds: dict[str, tuple] = {}
        self._batch_cmds: dict[tuple[str, int], tuple] = {}
        self.stats: list[DirectionStats] = []
        self.frame: BundleFrame | None = None
        self.consumers: list = []
        # Minimal lists until the first count sizes them.
        self._apply_plan(TilePlan(self.resolution, 1, (Tile(0, 0, 1, 1),), 1, 0))
        self.plan = None

    def _tess_level(self, limits) -> float:
        """The displacement's own level, or (None) the smallest at which a displaced
        micro-triangle is no larger than a bundle pixel and a Phong patch's flat
        micro-triangles stay within one (rbvk.bundle.tessellation.surface_level)."""
        from .tessellation import surface_level

        disp = self.geometry.displacement
        if disp.tess_level is not None:
            return float(disp.tess_level)
        pixel = 2 * self.geometry.radius / self.resolution
        p, n, uv = self.geometry.displaced_patches
        level, self.micro_edge = surface_level(p, n, uv, disp, pixel, float(limits["maxTessellationGenerationLevel"]))
        return level

    def set_consumers(self, consumers) -> None:
        """Record each `consumer.record(cmd, tile, slot)` after every walk, in every tile
        and batch command buffer: GPU passes that use a direction's lists before the next
        direction overwrites them (radiance exchange). Re-records the command buffers.

        A consumer may also have `record_before(cmd)` / `record_after(cmd)`, recorded once
        per `trace_batch` before the first build and after the last walk (a chain step's
        upload and clear, its readback), and `rerunnable = True` when those reset what it
        accumulates, so that a batch may be built again after an overflow (see
        `trace_batch`)."""
        self.device.wait_idle()
        self.consumers = list(consumers)
        if self.plan is not None:
            self._apply_plan(self.plan, force=True)

    # ------------------------------------------------------------------ per direction
    def set_focus(self, center=None, radius: float | None = None) -> None:
        """Aim every following bundle's image plane at the sphere (`center` world,
        `radius`) instead of the whole scene: the seed's dense bundles for one sector of a
        vast scene. Rays still cross all geometry along them (depth is never clipped), so
        the sector's surfaces see the whole scene. No arguments: the whole scene again."""
        if center is None:
            self.focus_offset, self.plane_radius = np.zeros(3), float(self.geometry.radius)
        else:
            if not (radius is not None and np.isfinite(radius) and radius > 0):
                raise ValueError(f"focus radius must be finite and > 0, got {radius!r}")
            self.focus_offset = np.asarray(center, np.float64) - self.geometry.center
            self.plane_radius = float(radius)
        self.plan = None  # lists of another region: plan anew

    def frame_for(self, direction) -> BundleFrame:
        """The projection frame of the bundle along `direction` (unjittered): centred on
        the focus, moved along the direction to the scene centre's depth."""
        d = np.asarray(direction, np.float64)
        d = d / np.linalg.norm(d)
        centre = self.geometry.center + self.focus_offset - (self.focus_offset @ d) * d
        return make_frame(d, centre, self.plane_radius, self.resolution)

    def set_direction(self, direction, jitter=None) -> BundleFrame:
        """Write `direction`'s parameters into slot 0 (the per-direction path)."""
        self.frame = self.frame_for(direction)
        self.set_directions(self.frame.direction[None], None if jitter is None else np.reshape(jitter, (1, 2)))
        return self.frame

    def set_directions(self, directions: np.ndarray, jitter: np.ndarray | None = None) -> None:
        """Write the parameters of unit `directions` (K, 3) into slots 0..K-1 at once;
        `jitter` (K, 2) shifts each image plane by that fraction of a pixel."""
        u, v = basis_for_direction(directions)
        p = BUNDLE_PARAMS.zeros(len(directions))
        p["jitter"] = np.stack([u @ self.focus_offset, v @ self.focus_offset], axis=1)
        if jitter is not None:
            p["jitter"] += np.asarray(jitter) * (2 * self.plane_radius / self.resolution)
        p["axis_u"][:, :3], p["axis_v"][:, :3], p["axis_d"][:, :3] = u, v, directions
        p["radius"], p["resolution"] = self.plane_radius, self.resolution
        p["depth_radius"] = self.geometry.radius
        p["seed"] = self.direction_serial + np.arange(len(directions))
        self.direction_serial += len(directions)
        p["node_capacity"] = self.capacity
        p["block_shift"], p["blocks_per_row"] = self.block_shift, self.blocks_per_row
        disp = self.geometry.displacement
        if self.tess_level:
            p["tess_level"], p["phong_alpha"], p["displacement_scale"] = self.tess_level, disp.phong_alpha, disp.scale
        self.params.write(p)

    def slot_counters(self, count: int = 1) -> np.ndarray:
        """The counters of the first `count` slots, as last copied back to the host."""
        return self.counters_host.view(BUNDLE_COUNTERS.dtype, count).copy()

    def trace(self, direction, jitter=None):
        """Yield a BundleTile per tile of the bundle along `direction` (unit 3-vector),
        its pixel grid shifted by `jitter` (2,) pixels when given."""
        start = time.perf_counter()
        frame = self.set_direction(direction, jitter)
        gpu: dict[str, float] = {}
        counted = False
        if self.plan is None or self.plan.count > 1 or self.recount == "always":
            self._count_and_plan(gpu)
            counted = True
        fragments = 0
        i = 0
        while i < len(self.plan.tiles):
            tile = self.plan.tiles[i]
            self._tile_cmds[i].submit()
            counters = self.slot_counters(1)[0]
            appended, max_list = int(counters["appended"]), int(counters["max_list"])
            timing = self._tile_timers[i].intervals()
            if appended > self.capacity:
                # Only a reused plan can overflow (a fresh count is exact): count now and
                # start this direction again; nothing has been handed out yet.
                assert not counted and i == 0, "overflow after an exact count"
                self._count_and_plan(gpu)
                counted = True
                continue
            for k, v in timing.items():
                gpu[k] = gpu.get(k, 0.0) + v
            fragments += appended
            yield BundleTile(self, frame, tile, appended, max_list, timing)
            i += 1
        self.stats.append(DirectionStats(np.asarray(frame.direction), fragments, self.plan.count, counted, gpu,
                                         (time.perf_counter() - start) * 1e3))

    def trace_all(self, direction) -> list[BundleTile]:
        """Trace and return the tiles (only the last one's buffers stay readable)."""
        return list(self.trace(direction))

    def trace_batch(self, directions, jitter: np.ndarray | None = None) -> list[DirectionStats]:
        """Trace up to BATCH_SLOTS directions: every direction's build and walk back to back
        in one command buffer, recorded once per batch size and reused, with the consumers'
        `record_before` / `record_after` commands (a chain step's upload, clear and
        readback) at its ends. Host work per direction is writing its parameter slot.
        Afterwards the lists of the last direction remain readable.

        The node buffer is sized from an exact count of every direction (a second
        submission, before the build) unless the lists may be built speculatively: a plan
        exists and every consumer is `rerunnable` (its own first commands reset what it
        accumulates; no consumers: the lists alone). The build then runs with the node
        buffer as it is and the counters tell afterwards whether any direction overflowed
        it; only then are the directions counted, the buffer grown and the batch built
        again. Either way the lists are exact.

        `jitter` (K, 2) in [-0.5, 0.5) shifts each bundle's pixel grid by a fraction of a
        pixel (anti-aliasing for estimators that count hits per texel); the geometry's
        radius must then leave a pixel of margin (BundleGeometry(margin_pixels=...)).
        Bundles whose lists need tiling (the seed's multi-pass tiling: a resolution
        beyond one binding or framebuffer) go through `trace()` one direction at a time,
        tile by tile, with the same jitter.
        """
        dirs = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        k = len(dirs)
        if not 1 <= k <= SLOTS:
            raise ValueError(f"a batch holds 1..{SLOTS} directions, got {k}")
        start = time.perf_counter()
        dirs = dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
        self.set_directions(dirs, jitter)
        if not (self.resolution <= self.max_edge and (self.plan is None or self.plan.count == 1)):
            return self._trace_each(dirs, jitter)
        speculate = self.plan is not None and self.recount != "always" and \
            all(getattr(c, "rerunnable", False) for c in self.consumers)
        totals, count_ms = (None, 0.0) if speculate else self._count_batch(k)
        if totals is not None and not self._fit(totals):
            return self._trace_each(dirs, jitter)
        counters, timer = self._build_batch(k)
        if totals is None and int(counters["appended"].max()) > self.capacity:
            # Overflow: the lists are incomplete. Count, grow, build again (the seeds of
            # the parameter slots are unchanged, so stochastic transparency repeats). The
            # buffer grows with headroom: a rebuilt batch costs a whole batch, and with
            # exact sizes every new largest direction of a bake would overflow again.
            totals, count_ms = self._count_batch(k)
            if not self._fit(totals, OVERFLOW_HEADROOM):
                return self._trace_each(dirs, jitter)
            counters, timer = self._build_batch(k)
        built = counters["appended"]
        counted = totals is not None
        if not counted:
            totals = built.astype(np.int64)  # no overflow: every fragment is in the lists
        else:
            # The count sees every fragment; with stochastic transparency the build keeps
            # a subset, so the count is an upper bound (the node buffer never overflows).
            # So does a raster whose count is an upper bound (count_bounds: the splats).
            bound = self.geometry.opacity is not None or getattr(self.raster, "count_bounds", False)
            if not (np.all(built <= totals) if bound else np.array_equal(built, totals)):
                raise RuntimeError(f"rasterization is not deterministic: counted {totals}, built {built}")
        per_slot = self._slot_intervals(timer)
        wall = (time.perf_counter() - start) * 1e3
        stats = []
        for slot in range(k):
            gpu = dict(per_slot.get(slot, {}))
            gpu["count"] = count_ms / k
            stats.append(DirectionStats(dirs[slot], int(totals[slot]), 1, counted, gpu, wall / k))
        self.frame = self.frame_for(dirs[-1])
        self.stats += stats
        return stats

    def _count_batch(self, k: int) -> tuple[np.ndarray, float]:
        """Every slot's exact fragment count, and the count pass's GPU ms."""
        cmd, timer = self._batch_command("count", k)
        cmd.submit()
        return self.slot_counters(k)["appended"].astype(np.int64), sum(timer.intervals().values())

    def _fit(self, totals: np.ndarray, headroom: float = 1.0) -> bool:
        """Grow the node buffer to the fullest of `totals` (times `headroom`, within one
        binding); False if one binding cannot hold the fullest."""
        need = int(totals.max())
        if need > self.max_nodes:
            return False
        if self.plan is None or need > self.capacity:
            capacity = min(max(int(np.ceil(need * headroom)), need, 1), self.max_nodes)
            try:
                self._apply_plan(TilePlan(self.resolution, self.resolution,
                                          grid_tiles(self.resolution, self.resolution), capacity, need))
            except _ListsDoNotFit:  # max_nodes is lowered: the caller traces these tile by tile
                return False
        return True

    def _build_batch(self, k: int):
        cmd, timer = self._batch_command("build", k)
        cmd.submit()
        return self.slot_counters(k), timer

    def _trace_each(self, dirs, jitter=None) -> list[DirectionStats]:
        self._run_hooks("record_before")
        for i, d in enumerate(dirs):
            for _ in self.trace(d, None if jitter is None else jitter[i]):
                pass
        self._run_hooks("record_after")
        return self.stats[-len(dirs):]

    def _run_hooks(self, hook: str) -> None:
        """The consumers' batch-level commands (`hook`) in a submission of their own."""
        if any(hasattr(c, hook) for c in self.consumers):
            with self.commands.one_shot(f"bundle/{hook}") as cmd:
                self._record_hooks(cmd, hook)

    @staticmethod
    def _slot_intervals(timer: TimestampPool) -> dict[int, dict[str, float]]:
        out: dict[int, dict[str, float]] = {}
        for label, ms in timer.intervals().items():
            slot, name = label.split(":", 1)
            out.setdefault(int(slot), {})[name] = ms
        return out

    def _batch_command(self, kind: str, k: int):
        """The recorded command buffer counting ("count") or building ("build") k slots."""
        key = (kind, k)
        if key not in self._batch_cmds:
            cmd = self.commands.allocate(f"bundle/batch_{kind}{k}")
            marks = 3 + len(self.consumers)
            timer = TimestampPool(self.device, marks * k + 2, f"bundle/batch_{kind}{k}_timer")
            with cmd.record() as c:
                self._begin(c, timer)
                if kind == "build":
                    self._record_hooks(c, "record_before")
                vk.vkCmdFillBuffer(c, self.counters.handle, 0, k * BUNDLE_COUNTERS.size, 0)
                sync.memory_barrier(c, sync.TRANSFER, sync.FRAGMENT | sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
                for slot in range(k):
                    if kind == "count":
                        timer.mark(c, f"{slot}:count")
                        for tile in grid_tiles(self.resolution, self.count_edge):
                            self.raster.record(c, "counter_only", self.count_framebuffer, tile, self.resolution,
                                               self.descriptors, self.geometry, slot)
                    else:
                        self._record_slot_build(c, timer, slot)
                timer.mark(c, f"{k - 1}:end")
                if kind == "build":
                    self._record_hooks(c, "record_after")
                self._to_host(c, self.counters, self.counters_host, sync.FRAGMENT | sync.COMPUTE)
            self._batch_cmds[key] = (cmd, timer)
        return self._batch_cmds[key]

    def _record_slot_build(self, cmd, timer: TimestampPool, slot: int) -> None:
        tile = self.plan.tiles[0]
        timer.mark(cmd, f"{slot}:clear")
        self.heads.clear_uint(cmd, NODE_NONE)
        sync.memory_barrier(cmd, sync.TRANSFER, sync.FRAGMENT | sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
        timer.mark(cmd, f"{slot}:raster_append")
        self.raster.record(cmd, "append", self.build_framebuffer, tile, self.resolution, self.descriptors,
                           self.geometry, slot)
        sync.memory_barrier(cmd, sync.FRAGMENT, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        timer.mark(cmd, f"{slot}:walk")
        self.walk.record(cmd, tile, self.descriptors, slot)
        self._record_consumers(cmd, timer, tile, slot, f"{slot}:")
        # The next slot clears the heads and rewrites the nodes this walk touched.
        sync.memory_barrier(cmd, sync.COMPUTE, sync.TRANSFER | sync.FRAGMENT | sync.COMPUTE, sync.SHADER_RW,
                            sync.TRANSFER_RW | sync.SHADER_RW)

    # ------------------------------------------------------------------ counting & planning
    def count_blocks(self) -> np.ndarray:
        """Run the counting pass for the current direction: (by, bx) fragments per block."""
        self.count_cmd.submit()
        n = self.blocks_per_row
        return self.block_counts_host.view(np.uint32, n * n).reshape(n, n).copy()

    def _count_and_plan(self, gpu: dict[str, float]) -> None:
        counts = self.count_blocks()
        for k, v in self.count_timer.intervals().items():
            gpu[k] = gpu.get(k, 0.0) + v
        while True:  # smaller tiles each time the lists do not fit in device memory
            try:
                plan = plan_tiles(counts, self.resolution, BLOCK, self.max_nodes, self.max_edge)
            except RbvkError as exc:
                if self.memory_limited:  # what the driver refused made the tiles this small
                    raise RbvkError(f"out of device memory for the ray-bundle lists: {exc}") from None
                raise
            try:
                self._apply_plan(plan)
                return
            except _ListsDoNotFit:
                continue

    def _apply_plan(self, plan: TilePlan, force: bool = False) -> None:
        same_grid = self.plan is not None and self.plan.tile_edge == plan.tile_edge and self.plan.tiles == plan.tiles
        grow = plan.node_capacity > self.capacity
        self.plan = plan
        if same_grid and not grow and not force:
            return
        self.device.wait_idle()
        if self.heads is None or self.heads.width != plan.tile_edge:
            for r in (self.heads, self.build_framebuffer):
                if r is not None:
                    r.destroy()
            self.heads = self.build_framebuffer = None
            try:
                self.heads = Image(self.device, plan.tile_edge, plan.tile_edge, vk.VK_FORMAT_R32_UINT,
                                   STORAGE | TRANSFER_DST | TRANSFER_SRC, "bundle/heads")
            except OutOfDeviceMemory as exc:
                self._lists_do_not_fit(plan, exc, "heads")
            with self.commands.one_shot("bundle/heads_layout") as cmd:
                self.heads.transition(cmd, vk.VK_IMAGE_LAYOUT_GENERAL)
            self.build_framebuffer = Framebuffer(self.render_pass, plan.tile_edge, plan.tile_edge, "bundle/build_fb")
            self.descriptors.write("s_heads", self.heads)
        if grow:
            # Sized from the count, never guessed: exactly the fullest tile's fragments.
            if self.nodes is not None:
                self.nodes.destroy()
            self.nodes = None
            self.capacity = 0
            usage = buf.STORAGE | buf.TRANSFER_SRC
            try:
                self.nodes = Buffer(self.device, plan.node_capacity * BUNDLE_NODE.size, usage, "bundle/nodes")
            except OutOfDeviceMemory as exc:
                self._lists_do_not_fit(plan, exc, "nodes")
            self.capacity = plan.node_capacity
            self.descriptors.write("s_nodes", self.nodes)
            self.params.view(BUNDLE_PARAMS.dtype, SLOTS)["node_capacity"] = self.capacity
        # Re-pointed descriptors invalidate every command buffer that bound the set.
        self._record_count()
        self._record_tiles()
        for cmd, timer in list(self._variant_cmds.values()) + list(self._batch_cmds.values()):
            cmd.free()
            timer.destroy()
        self._variant_cmds, self._batch_cmds = {}, {}

    def _lists_do_not_fit(self, plan: TilePlan, exc, what: str) -> None:
        """Device memory cannot hold `plan`'s lists (`what`: the "nodes" or the "heads"
        image): halve the nodes (or the tile edge) a tile may take, so the next plan
        tiles the bundle (the seed's multi-pass tiling), put minimal lists in place (every
        binding must point at a live buffer before the next submission, the count) and
        raise _ListsDoNotFit for the planner to plan again. No fragment is dropped: the
        lists are only ever built into a buffer their count fits."""
        for r in (self.nodes, self.heads, self.build_framebuffer):
            if r is not None:
                r.destroy()
        self.nodes = self.heads = self.build_framebuffer = None
        self.capacity = 0
        self.memory_limited = True
        if what == "nodes":
            if plan.node_capacity <= 1:
                raise RbvkError(f"out of device memory: not even one bundle list node fits ({exc})") from None
            self.max_nodes = min(self.max_nodes, max(plan.node_capacity // 2, 1))
            log.warning("device memory: the bundle lists of %d nodes (%.1f MiB) do not fit (%s): traced in tiles "
                        "of at most %d nodes", plan.node_capacity,
                        plan.node_capacity * BUNDLE_NODE.size / 2 ** 20, exc, self.max_nodes)
        else:
            if plan.tile_edge <= BLOCK:
                raise RbvkError(f"out of device memory: not even a {BLOCK}x{BLOCK} bundle tile fits ({exc})") from None
            self.max_edge = min(self.max_edge, BLOCK * max(plan.tile_edge // (2 * BLOCK), 1))
            log.warning("device memory: the bundle's %d^2 head image does not fit (%s): traced in tiles of at most "
                        "%d^2 pixels", plan.tile_edge, exc, self.max_edge)
        self.plan = None
        self._apply_plan(TilePlan(self.resolution, 1, (Tile(0, 0, 1, 1),), 1, 0))
        self.plan = None
        raise _ListsDoNotFit() from None

    # ------------------------------------------------------------------ recording
    def _begin(self, cmd, timer: TimestampPool) -> None:
        # Orders this submission after the previous one's shader and copy work.
        sync.memory_barrier(cmd, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.TRANSFER,
                            vk.VK_ACCESS_MEMORY_WRITE_BIT | vk.VK_ACCESS_MEMORY_READ_BIT, sync.TRANSFER_RW)
        timer.reset(cmd)

    def _to_host(self, cmd, src: Buffer, dst: Buffer, after_stage: int) -> None:
        sync.memory_barrier(cmd, after_stage, sync.TRANSFER | ALL_SHADERS, sync.SHADER_RW,
                            sync.TRANSFER_RW | sync.SHADER_RW)
        vk.vkCmdCopyBuffer(cmd, src.handle, dst.handle, 1, [vk.VkBufferCopy(srcOffset=0, dstOffset=0, size=src.size)])
        sync.memory_barrier(cmd, sync.TRANSFER, sync.HOST, sync.TRANSFER_W, sync.HOST_R)

    def _record_count(self) -> None:
        vk.vkResetCommandBuffer(self.count_cmd.handle, 0)
        with self.count_cmd.record() as cmd:
            self._begin(cmd, self.count_timer)
            self.count_timer.mark(cmd, "count")
            vk.vkCmdFillBuffer(cmd, self.block_counts.handle, 0, self.block_counts.size, 0)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.FRAGMENT, sync.TRANSFER_W, sync.SHADER_RW)
            for tile in grid_tiles(self.resolution, self.count_edge):
                self.raster.record(cmd, "count", self.count_framebuffer, tile, self.resolution, self.descriptors,
                                   self.geometry)
            self._to_host(cmd, self.block_counts, self.block_counts_host, sync.FRAGMENT)
            self.count_timer.mark(cmd, "end")

    def _record_tiles(self) -> None:
        for cmd in self._tile_cmds:
            cmd.free()
        for t in self._tile_timers:
            t.destroy()
        self._tile_cmds, self._tile_timers = [], []
        for i, tile in enumerate(self.plan.tiles):
            cmd = self.commands.allocate(f"bundle/tile{i}")
            timer = TimestampPool(self.device, 4 + len(self.consumers), f"bundle/tile{i}_timer")
            with cmd.record() as c:
                self._record_build(c, tile, timer, "append")
            self._tile_cmds.append(cmd)
            self._tile_timers.append(timer)

    def _record_build(self, cmd, tile: Tile, timer: TimestampPool, variant: str, walk: bool = True,
                      consumers: bool = True) -> None:
        self._begin(cmd, timer)
        timer.mark(cmd, "clear")
        vk.vkCmdFillBuffer(cmd, self.counters.handle, 0, BUNDLE_COUNTERS.size, 0)
        self.heads.clear_uint(cmd, NODE_NONE)
        sync.memory_barrier(cmd, sync.TRANSFER, sync.FRAGMENT | sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
        timer.mark(cmd, "raster_" + variant)
        self.raster.record(cmd, variant, self.build_framebuffer, tile, self.resolution, self.descriptors,
                           self.geometry)
        if walk:
            sync.memory_barrier(cmd, sync.FRAGMENT, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
            timer.mark(cmd, "walk")
            self.walk.record(cmd, tile, self.descriptors)
            if consumers:
                self._record_consumers(cmd, timer, tile, 0, "")
            self._to_host(cmd, self.counters, self.counters_host, sync.COMPUTE)
        else:
            self._to_host(cmd, self.counters, self.counters_host, sync.FRAGMENT)
        timer.mark(cmd, "end")

    def _record_hooks(self, cmd, hook: str) -> None:
        for consumer in self.consumers:
            if hasattr(consumer, hook):
                getattr(consumer, hook)(cmd)

    def _record_consumers(self, cmd, timer: TimestampPool, tile: Tile, slot: int, prefix: str) -> None:
        for consumer in self.consumers:
            sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
            timer.mark(cmd, prefix + consumer.name)
            consumer.record(cmd, tile, slot)

    # ------------------------------------------------------------------ benchmarks
    def variant_command(self, variant: str):
        """A command buffer for benchmarks over the first tile of the current plan:
        "append", "empty" or "counter_only" run only that raster (after clearing the
        lists); "walk" runs only the list walk over the lists already built (sorted by
        the walk before: the walk's best case); "build" clears, appends and walks, as a
        direction does without its consumers (less "append", the walk of freshly appended
        lists)."""
        if variant not in self._variant_cmds:
            cmd = self.commands.allocate(f"bundle/bench_{variant}")
            timer = TimestampPool(self.device, 4, f"bundle/bench_{variant}_timer")
            with cmd.record() as c:
                if variant == "walk":
                    self._begin(c, timer)
                    timer.mark(c, "walk")
                    self.walk.record(c, self.plan.tiles[0], self.descriptors)
                    self._to_host(c, self.counters, self.counters_host, sync.COMPUTE)
                    timer.mark(c, "end")
                elif variant == "build":
                    self._record_build(c, self.plan.tiles[0], timer, "append", consumers=False)
                else:
                    self._record_build(c, self.plan.tiles[0], timer, variant, walk=False)
            self._variant_cmds[variant] = (cmd, timer)
        return self._variant_cmds[variant]

    # ------------------------------------------------------------------ teardown
    def destroy(self) -> None:
        """Release everything in reverse order of creation."""
        if self.commands is None:
            return
        self.device.wait_idle()
        for _, timer in list(self._variant_cmds.values()) + list(self._batch_cmds.values()):
            timer.destroy()
        for t in self._tile_timers:
            t.destroy()
        owned = [self.build_framebuffer, self.nodes, self.heads, self.count_timer,
                 self.count_framebuffer, self.block_counts_host, self.block_counts, self.counters_host,
                 self.counters, self.params, self.descriptors]
        for r in owned:
            if r is not None:
                r.destroy()
        self.walk.destroy()
        self.raster.destroy()
        for r in self._stand_ins + [self.render_pass, self.layout, self.set_layout, self.commands]:
            r.destroy()
        self.commands = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
