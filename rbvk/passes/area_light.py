"""Explicit sampling of area lights with cube shadow maps, into light-map texels.

For each of N light samples y (stratified over the light's surface) the pass renders a
cube shadow map of the scene around y (six 90-degree faces side by side in one depth
image, and beside it each texel's nearest triangle) and then, over every atlas texel's
sample point x, adds L cos_x cos_y (A / N) / |x - y|^2 (times the sample's weight factor
and the ShapingAPI factor of its direction, glsl/include/shaping.glsl) where nothing
crosses the segment from y to x. The map only proposes the blockers: the triangles of
the 2 x 2 texels around x's direction are each tested exactly against the segment
(glsl/passes/area_light.comp, visible()), so shadow edges, contacts and joins carry no
bias and the face size need only resolve the receivers' own texels (footprint_face).
A proposed triangle in front of x that misses the segment also proposes the triangles
across its edges (edge_adjacency; a block's side seen edge-on beyond its top covers no
texel centre); the depth with a bias of two texels is the last resort, where all four
texels hold surfaces well in front of x. A run's samples
go into one submission of a command buffer recorded once per batch size (each sample's
record is read from s_shadow_samples, the push constants say which: the host writes the
records, submits and reads the accumulators back, about 10 Vulkan calls a run instead of
some 35 a sample). Batches of samples alternate between two half
accumulators, so the bake can estimate this estimator's error as it does the exchange's.

Where the scene has non-opaque surfaces (the geometry carries opacity), the shadow map
is drawn with stochastic transparency as the bundles are: a fragment is kept with its
triangle's opacity as probability, hashed from (sample, pixel, triangle), so averaged
over the samples a surface of opacity a transmits 1 - a of the light. Where a material's
opacity is a texture (geometry.opacity_textures), the textured variant looks it up at
each fragment's st: a cutout casts no shadow where cut away, a partial opacity casts one
with that probability. Such triangles (their ids flagged SHADOW_ID_NOT_OPAQUE) are
tested by depth at x's own texel, as the map drew their presence for that texel.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import IES_PROFILE_HEADER, SHADOW_BINDINGS, SHADOW_PUSH, SHADOW_SAMPLE
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer, zero_for_compute
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, SAMPLED, Image, Sampler
from ..vk.pipeline import ComputePipeline, GraphicsPipeline, PipelineLayout
from ..vk.render_targets import MultiTargetFramebuffer, MultiTargetRenderPass
from ..vk.query import TimestampPool
from .cube_faces import draw_cube_faces

FACE = 512  # default shadow-map face edge in texels (the bake sizes it: footprint_face)
MIN_FACE, MAX_FACE = 64, 1024  # the footprint rule's range: 6 x 1024^2 x 8 B = 48 MiB of maps
SAMPLE_CHUNK = 64  # light samples a submission at most (a run of more takes several)
DEPTH = vk.VK_FORMAT_D32_SFLOAT
IDS = vk.VK_FORMAT_R32_UINT


def footprint_face(texel: float, reach: float, device=None, least: int = MIN_FACE) -> int:
    """Face edge S at which a shadow-map texel, 2 z / S across at distance z from the
    light sample, is no larger than a light-map texel (`texel`, metres) at the farthest
    receiver (`reach`): the map only finds the candidate blockers near each receiver
    (area_light.comp tests them exactly), so finer than the receivers' own texels buys
    nothing. Within `least`..MAX_FACE (memory) and the device's image and framebuffer
    limits (6 S across). Non-opaque surfaces are tested by depth at the map's own
    resolution (their presence is drawn per map texel), so a scene with any keeps the
    FACE it had (`least`)."""
    face = int(np.ceil(2.0 * reach / max(texel, 1e-12) / 8.0)) * 8
    top = MAX_FACE
    if device is not None:
        limits = device.limits
        top = min(top, min(limits["maxImageDimension2D"], limits["maxFramebufferWidth"]) // 6)
    return int(min(max(face, least), top))


def shaping_fields(record, shaping, axis) -> None:
    """Fill the ShapingAPI fields of SHADOW_SAMPLE records (one, or an array) from a usd_io Shaping (None:
    no shaping, every factor 1): the parameters of Shaping.factor, which
    glsl/include/shaping.glsl evaluates per receiver (and glsl/include/ies.glsl the
    profile of s_ies_profile, when the shaping has one)."""
    values = shaping_values(shaping, axis)
    if values is not None:
        record["shaping_axis_focus"], record["shaping_tint"], record["shaping_cone"] = values


def shaping_values(shaping, axis):
    """glsl/include/shaping.glsl's parameters of a usd_io Shaping on a light of unit
    `axis`: (axis xyz and focus, focusTint rgb and 0, cone: cutoff and smooth start in
    radians, 1 if the cone cuts, 1 if an IES profile applies), or None without shaping."""
    if shaping is None:
        return None
    cone = shaping.cone_radians()
    return ([*np.asarray(axis, float), shaping.focus], [*shaping.focus_tint, 0.0],
            [*(cone or (0.0, 0.0)), 1.0 if cone else 0.0, 0.0 if shaping.ies is None else 1.0])


def _push(sample: int, face: int):
    push = SHADOW_PUSH.zeros()
    push["sample_face"] = [sample, face, 0, 0]
    return push


def ies_table(ies, frame: np.ndarray) -> np.ndarray:
    """The float32 contents of s_ies_profile for a usd_io IesShaping and the light's
    world frame (usd_io Light.frame: rows local X, local Y, axis): IES_PROFILE_HEADER,
    then the vertical and horizontal angles (radians) and the candela table."""
    head = IES_PROFILE_HEADER.zeros()
    head["frame_x_scale"] = [*frame[0], ies.angle_scale]
    head["frame_y_normalize"] = [*frame[1], ies.scale]
    vertical, horizontal = ies.profile.packed_angles()
    head["counts"] = [len(vertical), len(horizontal), 0, 0]
    body = np.concatenate([vertical, horizontal, ies.profile.candela.ravel()]).astype(np.float32)
    return np.concatenate([np.frombuffer(head.tobytes(), np.float32), body])


def edge_adjacency(triangles: np.ndarray) -> np.ndarray:
    """(T, 4) uint32: per triangle 1 + the triangle across each of its edges (corners
    k, k + 1), 0 where none (a boundary edge); edges match by their corners' positions
    (to 1e-6 of the scene's extent), so separate meshes that share an edge are neighbours
    too; of more than two triangles on an edge, each gets the next one round."""
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    out = np.zeros((len(tris), 4), np.uint32)
    if not len(tris):
        return out
    extent = float(np.ptp(tris.reshape(-1, 3), axis=0).max()) or 1.0
    q = np.round(tris.reshape(-1, 3) / (1e-6 * extent)).astype(np.int64)
    vertex = np.unique(q, axis=0, return_inverse=True)[1].reshape(-1, 3)  # (T, 3) welded corner ids
    ends = np.stack([vertex, np.roll(vertex, -1, axis=1)], axis=-1).reshape(-1, 2)  # edge k: corners k, k + 1
    keys = np.sort(ends, axis=1)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    group = group.ravel()
    order = np.argsort(group, kind="stable")
    g = group[order]
    start = np.flatnonzero(np.r_[True, g[1:] != g[:-1]])
    size = np.diff(np.r_[start, len(g)])
    first = np.repeat(start, size)
    rank = np.arange(len(g)) - first
    nxt = order[first + (rank + 1) % np.repeat(size, size)]  # the next edge of its group, round
    shared = np.repeat(size, size) > 1
    tri_of, edge_of = order // 3, order % 3
    out[tri_of[shared], edge_of[shared]] = (nxt[shared] // 3 + 1).astype(np.uint32)
    return out


class AreaLightPass:
    """`texel_points`: (H*W, 2, 4) centre-relative positions (xyz) and normals (xyz, w=1
    where covered) of the atlas texels; `geometry`: the scene's BundleGeometry."""

    def __init__(self, device, commands, geometry, texel_points: np.ndarray, face: int = FACE, sh_order: int = 0):
        self.device, self.commands, self.geometry, self.face = device, commands, geometry, int(face)
        self.texels = len(texel_points)
        self.set_layout = DescriptorSetLayout(device, SHADOW_BINDINGS)
        self.layout = PipelineLayout(device, [self.set_layout], SHADOW_PUSH.size, "area_light/layout")
        self.render_pass = MultiTargetRenderPass(device, "area_light/shadow_pass", (IDS,), DEPTH)
        self.depth = Image(device, 6 * self.face, self.face, DEPTH, DEPTH_ATTACHMENT | SAMPLED, "area_light/shadow_map")
        self.ids = Image(device, 6 * self.face, self.face, IDS, COLOR_ATTACHMENT | SAMPLED, "area_light/shadow_ids")
        self.framebuffer = MultiTargetFramebuffer(self.render_pass, [self.ids], self.depth, "area_light/shadow_fb")
        stochastic = geometry.opacity is not None
        # every variant writes the nearest triangle's id; the stochastic ones also drop fragments
        textured = geometry.opacity_textures is not None
        raster = ["passes/shadow_cube_textured.vert" if textured else "passes/shadow_cube.vert",
                  "passes/shadow_cube_" + ("textured" if textured else "stochastic" if stochastic else "id") + ".frag"]
        self.raster = GraphicsPipeline(device, self.layout, self.render_pass, raster, [3], "area_light/shadow_raster")
        self.samples_drawn = 0  # seeds the stochastic-transparency hash, one per light sample
        self.no_opacity = None if stochastic else Buffer(device, 16, buf.STORAGE, "area_light/no_opacity")
        self.lookup = ComputePipeline(device, self.layout, "passes/area_light.comp")
        self.sampler = Sampler(device, "area_light/nearest", linear=False)
        self.points = Buffer(device, max(texel_points.nbytes, 32), buf.STORAGE | buf.TRANSFER_DST, "area_light/texels")
        self.points.upload(commands, np.ascontiguousarray(texel_points, np.float32))
        self.direct = Buffer(device, 2 * 16 * self.texels, buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                             "area_light/direct")
        self.sh_order = int(sh_order)
        # (order + 1)^2 vec4 coefficients a texel and half, only for SH light maps; at L0
        # the irradiance accumulator stands in for the binding (never written then).
        self.coefficients = (self.sh_order + 1) ** 2
        self.direct_sh = None if not sh_order else Buffer(device, 2 * 16 * self.coefficients * self.texels,
                                                          buf.STORAGE | buf.TRANSFER_DST | buf.TRANSFER_SRC,
                                                          "area_light/direct_sh")
        self.descriptors = DescriptorSet(self.set_layout, "area_light/descriptors")
        self.timer = TimestampPool(device, 2, "area_light/timer")
        self.samples = Buffer(device, SAMPLE_CHUNK * SHADOW_SAMPLE.size, buf.STORAGE, "area_light/samples", host=True)
        self.direct_host = Buffer(device, self.direct.size, buf.TRANSFER_DST, "area_light/direct_host", host=True,
                                  readback=True)
        self._runs: dict[int, object] = {}  # samples in a run -> its recorded command buffer
        self.gpu_ms = 0.0  # GPU time of all run() calls
        self.descriptors.write("u_shadow_map", self.depth, self.sampler,
                               image_layout=vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL)
        self.descriptors.write("u_shadow_ids", self.ids, self.sampler)
        self.descriptors.write("s_shadow_triangles", geometry.positions or self.points)  # no triangles: never read
        adjacency = edge_adjacency(geometry.world_triangles)
        self.adjacency = Buffer(device, max(adjacency.nbytes, 16), buf.STORAGE | buf.TRANSFER_DST,
                                "area_light/adjacency")
        if len(adjacency):
            self.adjacency.upload(commands, adjacency)
        self.descriptors.write("s_shadow_adjacency", self.adjacency)
        self.descriptors.write("s_shadow_samples", self.samples)
        self.descriptors.write("s_texel_points", self.points)
        self.descriptors.write("s_direct", self.direct)
        self.descriptors.write("s_direct_sh", self.direct if self.direct_sh is None else self.direct_sh)
        self.descriptors.write("s_shadow_opacity", geometry.opacity if stochastic else self.no_opacity)
        self.stand_ins: list = []
        for key, b in geometry.opacity_texture_bindings(device, self.stand_ins, "area_light").items():
            self.descriptors.write(f"s_shadow_opacity_{key}", b)
        # a light's IES table is uploaded when a light with one runs (run()); until then the
        # texel points stand in for the binding (never read: shaping_cone.w is 0)
        self.ies_profile, self._ies_contents = None, None
        self.descriptors.write("s_ies_profile", self.points)

    def clear(self) -> None:
        zero_for_compute(self.commands, "area_light/clear", self.direct, self.direct_sh)

    def read_sh(self) -> np.ndarray:
        """(2, texels, (order + 1)^2, 3) half sums of the SH of incident radiance since `clear()`."""
        return self.direct_sh.read(self.commands, np.float32).reshape(2, self.texels, self.coefficients, 4)[..., :3]

    def run(self, samples: np.ndarray, normals: np.ndarray, radiance: np.ndarray, bias: float,
            near: float, far: float, half: int, shaping=(None, None), frame: np.ndarray | None = None) -> np.ndarray:
        """Add the light of samples (n, 3) (centre-relative) with emitting normals (n, 3)
        (zero rows: emits all ways) and a per-sample weight `radiance` (rgb, (3,) or
        (n, 3)) into accumulator `half`; returns the (2, texels, 3) half sums since
        `clear()`. `shaping`: (usd_io Shaping or None, the light's unit axis); `frame`:
        the light's world frame (usd_io Light.frame), needed for an IES profile. Whole
        stratified batches go to one half: samples of one batch are too alike (they
        share its strata) for their difference to measure the error."""
        weights = np.broadcast_to(np.asarray(radiance, float), (len(samples), 3))
        if shaping[0] is not None and shaping[0].ies is not None:
            self._use_ies(ies_table(shaping[0].ies, frame))
        records = SHADOW_SAMPLE.zeros(len(samples))
        records["origin_near"][:, :3], records["origin_near"][:, 3] = samples, near
        records["normal_far"][:, :3], records["normal_far"][:, 3] = normals, far
        records["radiance"][:, :3], records["radiance"][:, 3] = weights, bias
        shaping_fields(records, *shaping)
        records["face_size_count_half"] = [0, self.face, self.texels, half]
        records["sh_order"][:, 0], records["sh_order"][:, 2] = self.sh_order, int(self.geometry.opacity is not None)
        records["sh_order"][:, 1] = self.samples_drawn + np.arange(len(samples))
        self.samples_drawn += len(samples)
        for start in range(0, len(records), SAMPLE_CHUNK):
            chunk = records[start:start + SAMPLE_CHUNK]
            self.samples.write(chunk)
            self._run_command(len(chunk)).submit()
            self.gpu_ms += self.timer.intervals().get("area_light", 0.0)
        if not len(records):  # nothing ran: the accumulators as they are (direct_host may be a cleared light's)
            return self.direct.read(self.commands, np.float32).reshape(2, self.texels, 4)[..., :3]
        return self.direct_host.view(np.float32, 8 * self.texels).reshape(2, self.texels, 4)[..., :3].copy()

    def _run_command(self, count: int):
        """The command buffer drawing and looking up the first `count` records of
        s_shadow_samples, then copying the accumulators to the host (recorded once)."""
        if count not in self._runs:
            cmd = self.commands.allocate(f"area_light/run{count}")
            with cmd.record() as c:
                # the previous run (or clear, or upload) wrote what this one adds to
                sync.memory_barrier(c, sync.TRANSFER | sync.COMPUTE, sync.COMPUTE, sync.TRANSFER_W | sync.SHADER_RW,
                                    sync.SHADER_RW)
                self.timer.reset(c)
                self.timer.mark(c, "area_light")
                for i in range(count):
                    self._record_shadow_map(c, i)
                    self.descriptors_bind(c, vk.VK_PIPELINE_BIND_POINT_COMPUTE)
                    self.lookup.bind(c)
                    self.layout.push(c, _push(i, 0))
                    vk.vkCmdDispatch(c, -(-self.texels // 64), 1, 1)
                    # the next sample's raster rewrites the map this lookup read (render-pass
                    # dependency) and adds to the same accumulators (this barrier)
                    sync.memory_barrier(c, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
                self.timer.mark(c, "end")
                sync.memory_barrier(c, sync.COMPUTE, sync.TRANSFER, sync.SHADER_RW, sync.TRANSFER_RW)
                vk.vkCmdCopyBuffer(c, self.direct.handle, self.direct_host.handle, 1,
                                   [vk.VkBufferCopy(srcOffset=0, dstOffset=0, size=self.direct.size)])
                sync.memory_barrier(c, sync.TRANSFER, sync.HOST, sync.TRANSFER_W, sync.HOST_R)
            self._runs[count] = cmd
        return self._runs[count]

    def _forget_runs(self) -> None:
        """Free the recorded runs (a descriptor update invalidates them)."""
        for cmd in self._runs.values():
            cmd.free()
        self._runs = {}

    def _use_ies(self, contents: np.ndarray) -> None:
        """Point s_ies_profile at a buffer holding `contents` (uploaded once per light)."""
        if self._ies_contents is not None and np.array_equal(self._ies_contents, contents):
            return
        if self.ies_profile is None or self.ies_profile.size < contents.nbytes:
            if self.ies_profile is not None:
                self.ies_profile.destroy()
            self.ies_profile = Buffer(self.device, contents.nbytes, buf.STORAGE | buf.TRANSFER_DST,
                                      "area_light/ies_profile")
        self.ies_profile.upload(self.commands, contents)
        self._forget_runs()  # they bound the set this write changes
        self.descriptors.write("s_ies_profile", self.ies_profile)
        self._ies_contents = contents

    def descriptors_bind(self, cmd, point) -> None:
        self.layout.bind(cmd, point, self.descriptors)

    def _record_shadow_map(self, cmd, sample: int) -> None:
        self.framebuffer.begin(cmd)
        self.raster.bind(cmd)
        self.descriptors_bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS)  # the samples (and opacities)
        if self.geometry.triangle_count:
            vk.vkCmdBindVertexBuffers(cmd, 0, 1, [self.geometry.positions.handle], [0])
        draw_cube_faces(cmd, self.layout, _push(sample, 0), ("sample_face", 1), range(6), self.face,
                        self.geometry.triangle_count)
        self.framebuffer.end(cmd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        self._forget_runs()
        for r in (self.direct_host, self.samples, self.timer, self.descriptors, self.adjacency, self.ies_profile, self.direct_sh, self.direct, self.points, self.sampler, self.lookup, self.raster,
                  self.framebuffer, self.ids, self.depth, self.render_pass, self.layout, self.set_layout):
            if r is not None:
                r.destroy()
        if self.no_opacity is not None:
            self.no_opacity.destroy()
        for b in reversed(self.stand_ins):
            b.destroy()
        self.stand_ins = []
