"""Eye subpaths along ray-bundles: the connection pass of the bidirectional estimator.

A tracer consumer (`RayBundleTracer.set_consumers`), recorded after each direction's list
walk: for every G-buffer point x it finds x's fragment in the list of the bundle pixel x
projects into, and takes the neighbouring fragment y on the side x's normal faces
(glsl/passes/eye_bundle.comp says exactly how, and how the half-pixel offset of that
pixel's ray from x is treated). The result, per direction, is one frame-sized tile of
the **eye atlas** (`EyeAtlas`): y's position (w = cos_x; 0 where x sees no front side),
its front normal (w = cos_y / |x y|^2, for the eye strategy's area density) and albedo.
The atlas is laid out like a G-buffer so the direct-light pass can light every y with
the frame's lights and shadow maps (`rbvk/render/gi/eye_paths.py`); the shade pass
(`rbvk/passes/eye_shade.py`) then turns it into MIS-weighted irradiance at x.
"""
from __future__ import annotations

import math

import numpy as np
import vulkan as vk

from ..layouts import EYE_BINDINGS, TILE_PUSH
from ..vk import buffer as buf
from ..vk import sync
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import SAMPLED, STORAGE, TRANSFER_DST, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import ComputePipeline, PipelineLayout
from .bundle_raster import tile_push_values

FLOAT4 = vk.VK_FORMAT_R32G32B32A32_SFLOAT
GENERAL = vk.VK_IMAGE_LAYOUT_GENERAL
READ_ONLY = vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL


class EyeAtlas:
    """The eye subpaths' images and their descriptor set (EYE_BINDINGS): K frame-sized
    tiles (direction k at column k % columns, row k // columns) of bounce points, normals,
    albedo and direct irradiance, and the frame-sized eye irradiance."""

    def __init__(self, device, commands, width: int, height: int, directions: int, triangle_albedo: np.ndarray):
        self.device, self.commands = device, commands
        self.width, self.height, self.directions = int(width), int(height), int(directions)
        if not 1 <= self.directions <= 64:
            raise ValueError(f"eye directions a frame must be 1..64 (one bundle batch), got {directions}")
        self.columns = math.ceil(math.sqrt(self.directions))
        self.rows = -(-self.directions // self.columns)
        aw, ah = self.columns * self.width, self.rows * self.height
        self.set_layout = DescriptorSetLayout(device, EYE_BINDINGS)
        self.descriptors = DescriptorSet(self.set_layout, "eye/descriptors")
        self.sampler = Sampler(device, "eye/nearest", linear=False)
        atlas = STORAGE | SAMPLED | TRANSFER_SRC | TRANSFER_DST
        self.position = Image(device, aw, ah, FLOAT4, atlas, "eye/position")
        self.normal = Image(device, aw, ah, FLOAT4, atlas, "eye/normal")
        self.albedo = Image(device, aw, ah, FLOAT4, atlas, "eye/albedo")
        self.direct = Image(device, aw, ah, FLOAT4, atlas, "eye/direct")
        self.irradiance = Image(device, self.width, self.height, FLOAT4,
                                STORAGE | SAMPLED | TRANSFER_SRC | TRANSFER_DST, "eye/irradiance")
        rgba = np.zeros((max(len(triangle_albedo), 1), 4), np.float32)
        rgba[: len(triangle_albedo), :3] = triangle_albedo
        self.triangle_albedo = Buffer(device, rgba.nbytes, buf.STORAGE | buf.TRANSFER_DST, "eye/triangle_albedo")
        self.triangle_albedo.upload(commands, rgba)
        self.images = (self.position, self.normal, self.albedo, self.direct, self.irradiance)
        with commands.one_shot("eye/layouts") as cmd:
            for image in self.images:
                image.transition(cmd, GENERAL)
            for image in self.images:  # no bounce point, no light until the first frame
                image.clear_float(cmd, 0.0)
            sync.memory_barrier(cmd, sync.TRANSFER, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.TRANSFER_W,
                                vk.VK_ACCESS_MEMORY_READ_BIT | vk.VK_ACCESS_MEMORY_WRITE_BIT)
        for name, image in (("s_eye_position", self.position), ("s_eye_normal", self.normal),
                            ("s_eye_albedo", self.albedo), ("s_eye_direct", self.direct),
                            ("s_eye_irradiance", self.irradiance)):
            self.descriptors.write(name, image)
        self.descriptors.write("s_eye_triangle_albedo", self.triangle_albedo)
        self.set_gathered(None)
        self.set_bounce_radiance(None)
        self._gbuffer = None

    @property
    def atlas_size(self) -> tuple[int, int]:
        return self.position.width, self.position.height

    def set_gathered(self, image) -> None:
        """The gather's irradiance image the shade adds into (None: nothing to add into;
        the binding then names the eye irradiance, never written through it)."""
        self.descriptors.write("s_eye_gathered", self.irradiance if image is None else image)
        self.adds_into_gather = image is not None

    def set_bounce_radiance(self, image) -> None:
        """The light of eye bounces 2..K per atlas texel (rbvk/passes/eye_bounce.py) the
        shade adds; None: one-bounce paths (the binding then names the direct image,
        never read through it)."""
        self.descriptors.write("s_eye_bounce_radiance", self.direct if image is None else image)
        self.bounce_radiance = image

    def set_gbuffer(self, position, normal, image_layout: int = READ_ONLY) -> bool:
        """Point the connection at the frame's G-buffer; True when that changed the set
        (command buffers that bound it must then be recorded again)."""
        key = (position.handle, normal.handle, image_layout)
        if key == self._gbuffer:
            return False
        for img in (position, normal):
            if (img.width, img.height) != (self.width, self.height):
                raise ValueError(f"G-buffer image {img.name} is {img.width}x{img.height}, the eye atlas tiles "
                                 f"{self.width}x{self.height}")
        self.descriptors.write("u_eye_gb_position", position, self.sampler, image_layout=image_layout)
        self.descriptors.write("u_eye_gb_normal", normal, self.sampler, image_layout=image_layout)
        self._gbuffer = key
        return True

    def read(self) -> dict[str, np.ndarray]:
        """Every image (atlas ones (rows H, columns W, 4)), for tests."""
        names = ("position", "normal", "albedo", "direct", "irradiance")
        return {n: img.read(self.commands) for n, img in zip(names, self.images)}

    def destroy(self) -> None:
        for r in (self.triangle_albedo, *reversed(self.images), self.sampler, self.descriptors, self.set_layout):
            r.destroy()


class EyeBundlePass:
    """The tracer consumer writing direction `slot`'s tile of `atlas` from the bundle's lists."""

    name = "eye_bundle"

    def __init__(self, device, tracer, atlas: EyeAtlas):
        self.atlas, self.bundle_descriptors = atlas, tracer.descriptors
        self.layout = PipelineLayout(device, [tracer.set_layout, atlas.set_layout], TILE_PUSH.size, "eye/layout")
        self.pipeline = ComputePipeline(device, self.layout, "passes/eye_bundle.comp")

    def record(self, cmd, tile, slot: int) -> None:
        bind = vk.VK_PIPELINE_BIND_POINT_COMPUTE
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, bind, self.bundle_descriptors)
        self.layout.bind(cmd, bind, self.atlas.descriptors)
        self.layout.push(cmd, tile_push_values(tile, slot))
        vk.vkCmdDispatch(cmd, -(-self.atlas.width // 8), -(-self.atlas.height // 8), 1)

    def destroy(self) -> None:
        self.pipeline.destroy()
        self.layout.destroy()
