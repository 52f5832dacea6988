"""Multi-bounce eye subpaths by reusing the frame's ray-bundles (the seed's "multi-bounce
rendering": all bundles kept, one chosen at random for each next bounce, no further
visibility test for any number of interreflections).

- `BundleArchive`: a tracer consumer (`RayBundleTracer.set_consumers`) recorded after
  each direction's walk that copies that bundle's head image and node buffer into slot
  `slot` of two buffers, so all K bundles of the frame outlive the batch. The lists keep
  the tracer's format (BUNDLE_NODE, heads as node indices relative to the slot), so any
  rasterizer producing them feeds this. Sized from the fragment count: K x the tracer's
  node capacity (the counted fragments of the fullest bundle) nodes and K x R^2 heads,
  grown only when the count grows.
- `EyeBouncePass`: the scene's triangles (each vertex is moved onto its own), the path
  atlas (the current vertex y_b of every eye path, laid out like the first bounce's eye
  atlas so the direct pass lights it as a G-buffer), the throughput and the light of
  bounces 2..K, and the step of glsl/passes/eye_bounce.comp.

Built only for `--eye-bounces` > 1: one-bounce paths allocate none of this.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..layouts import BUNDLE_NODE, EYE_BOUNCE_BINDINGS, EYE_BOUNCE_PUSH
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import SAMPLED, STORAGE, TRANSFER_DST, TRANSFER_SRC, Image
from ..vk.pipeline import ComputePipeline, PipelineLayout

FLOAT4 = vk.VK_FORMAT_R32G32B32A32_SFLOAT
GENERAL = vk.VK_IMAGE_LAYOUT_GENERAL


class BundleArchive:
    """Every bundle of a batch kept: heads (K R^2 uint32) and nodes (K x capacity)."""

    name = "eye_archive"

    def __init__(self, device, tracer, directions: int, on_resize=None):
        self.device, self.tracer, self.directions = device, tracer, int(directions)
        self.on_resize = on_resize  # called with the archive after its buffers changed
        r = tracer.resolution
        self.heads = Buffer(device, self.directions * r * r * 4, buf.STORAGE | buf.TRANSFER_DST, "eye/archive_heads")
        self.nodes: Buffer | None = None
        self.node_stride = 0
        self._ensure(1)

    @property
    def bytes(self) -> int:
        """Device memory of the kept lists."""
        return self.heads.size + self.nodes.size

    def _ensure(self, capacity: int) -> None:
        if capacity <= self.node_stride:
            return
        # The tracer waited for the device before it grew its own node buffer (the only
        # time its capacity changes), so the old archive is idle here.
        if self.nodes is not None:
            self.nodes.destroy()
        self.node_stride = int(capacity)
        self.nodes = Buffer(self.device, self.directions * self.node_stride * BUNDLE_NODE.size,
                            buf.STORAGE | buf.TRANSFER_DST, "eye/archive_nodes")
        if self.on_resize is not None:
            self.on_resize(self)

    def record(self, cmd, tile, slot: int) -> None:
        t = self.tracer
        if tile.width != t.resolution or tile.height != t.resolution:
            return  # only whole bundles are kept (EyePaths refuses tiled ones before they are used)
        self._ensure(t.capacity)
        r = t.resolution
        # walk and consumers done before the copy (the transition is the dependency)
        t.heads.transition(cmd, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
        region = vk.VkBufferImageCopy(
            bufferOffset=slot * r * r * 4, bufferRowLength=0, bufferImageHeight=0,
            imageSubresource=vk.VkImageSubresourceLayers(aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, mipLevel=0,
                                                         baseArrayLayer=0, layerCount=1),
            imageOffset=vk.VkOffset3D(x=0, y=0, z=0), imageExtent=vk.VkExtent3D(width=r, height=r, depth=1))
        vk.vkCmdCopyImageToBuffer(cmd, t.heads.handle, t.heads.layout, self.heads.handle, 1, [region])
        t.heads.transition(cmd, GENERAL)
        size = self.node_stride * BUNDLE_NODE.size
        vk.vkCmdCopyBuffer(cmd, t.nodes.handle, self.nodes.handle, 1,
                           [vk.VkBufferCopy(srcOffset=0, dstOffset=slot * size, size=size)])
        # the next slot's clear and build overwrite what was just read
        sync.memory_barrier(cmd, sync.TRANSFER, sync.TRANSFER | sync.FRAGMENT | sync.COMPUTE, sync.TRANSFER_RW,
                            sync.TRANSFER_RW | sync.SHADER_RW)

    def destroy(self) -> None:
        for r in (self.nodes, self.heads):
            if r is not None:
                r.destroy()
        self.nodes = None


class EyeBouncePass:
    """`atlas`: the first bounce's EyeAtlas; `tracer`: the bundles' (its parameters and
    planes); `archive`: the kept bundles."""

    def __init__(self, device, tracer, atlas, archive: BundleArchive, triangles):
        """`triangles` (T, 3, 3) centre-relative: each vertex is moved onto its own."""
        self.device, self.atlas, self.archive, self.tracer = device, atlas, archive, tracer
        corners = np.zeros((max(len(triangles), 1) * 3, 4), np.float32)
        corners[: 3 * len(triangles), :3] = np.asarray(triangles, np.float64).reshape(-1, 3)
        self.triangles = Buffer(device, corners.nbytes, buf.STORAGE | buf.TRANSFER_DST, "eye_bounce/triangles")
        self.triangles.upload(atlas.commands, corners)
        aw, ah = atlas.atlas_size
        usage = STORAGE | SAMPLED | TRANSFER_SRC | TRANSFER_DST
        names = ("position", "normal", "albedo", "direct", "throughput", "radiance")
        self.images = {n: Image(device, aw, ah, FLOAT4, usage, f"eye_bounce/{n}") for n in names}
        self.set_layout = DescriptorSetLayout(device, EYE_BOUNCE_BINDINGS, "eye_bounce/set_layout")
        self.descriptors = DescriptorSet(self.set_layout, "eye_bounce/descriptors")
        self.layout = PipelineLayout(device, [tracer.set_layout, self.set_layout], EYE_BOUNCE_PUSH.size,
                                     "eye_bounce/layout")
        self.pipeline = ComputePipeline(device, self.layout, "passes/eye_bounce.comp")
        with atlas.commands.one_shot("eye_bounce/layouts") as cmd:
            for image in self.images.values():
                image.transition(cmd, GENERAL)
                image.clear_float(cmd, 0.0)
            sync.memory_barrier(cmd, sync.TRANSFER, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.TRANSFER_W,
                                vk.VK_ACCESS_MEMORY_READ_BIT | vk.VK_ACCESS_MEMORY_WRITE_BIT)
        for name, image in (("s_bounce_first_position", atlas.position), ("s_bounce_first_normal", atlas.normal),
                            ("s_bounce_first_albedo", atlas.albedo)):
            self.descriptors.write(name, image)
        for name, image in self.images.items():
            self.descriptors.write(f"s_bounce_{name}", image)
        self.descriptors.write("s_bounce_triangle_albedo", atlas.triangle_albedo)
        self.descriptors.write("s_bounce_triangles", self.triangles)
        self.bind_archive(archive)
        atlas.set_bounce_radiance(self.images["radiance"])

    @property
    def bytes(self) -> int:
        """Device memory of the path atlas (the kept lists: `archive.bytes`)."""
        return sum(img.width * img.height * 16 for img in self.images.values()) + self.triangles.size

    def bind_archive(self, archive: BundleArchive) -> None:
        self.descriptors.write("s_bounce_heads", archive.heads)
        self.descriptors.write("s_bounce_nodes", archive.nodes)

    def record_step(self, cmd, bounce: int, seed: int, accumulate_only: bool = False) -> None:
        """Find every path's vertex `bounce` (>= 2) from the previous one (adding the
        previous vertex's light when it was on the path atlas); `accumulate_only`: only
        add the last vertex's light."""
        a = self.atlas
        push = EYE_BOUNCE_PUSH.zeros()
        push["width"], push["height"], push["directions"], push["columns"] = a.width, a.height, a.directions, a.columns
        push["bounce"], push["accumulate_only"], push["seed"] = bounce, int(accumulate_only), seed & 0xFFFFFFFF
        push["node_stride"] = self.archive.node_stride
        bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        sync.memory_barrier(cmd, sync.COMPUTE | sync.TRANSFER, sync.COMPUTE, sync.SHADER_RW | sync.TRANSFER_RW,
                            sync.SHADER_RW)
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, bind, self.tracer.descriptors)
        self.layout.bind(cmd, bind, self.descriptors)
        self.layout.push(cmd, push)
        aw, ah = a.atlas_size
        vk.vkCmdDispatch(cmd, -(-aw // 8), -(-ah // 8), 1)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)

    def read(self) -> dict:
        return {n: img.read(self.atlas.commands) for n, img in self.images.items()}

    def destroy(self) -> None:
        for r in (self.pipeline, self.layout, self.descriptors, self.set_layout, *reversed(self.images.values()),
                  self.triangles):
            r.destroy()
