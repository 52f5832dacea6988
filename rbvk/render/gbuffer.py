"""The dynamic renderer's G-buffer: the interface every lighting pass reads.

Images of the frame size (width x height), written by `rbvk.passes.gbuffer.GBufferPass`
and after it left readable by shaders; compute passes read them as sampled images with
`texelFetch` (binding names in `rbvk.layouts.FRAME_BINDINGS`):

==========  =====================  ======================================================
image       format                 contents
==========  =====================  ======================================================
position    RGBA32F                world position in metres relative to the scene centre
                                   (`GBuffer.centre`, the bounding-sphere centre, float64
                                   on the host) in xyz; w = 1 where a surface was hit,
                                   0 = background
normal      RGBA32F                world shading normal (unit, turned towards the eye:
                                   surfaces are shaded on the side one sees); w unused
albedo      RGBA16F                linear diffuse albedo rgb; a = opacity (1: opaque)
emission    RGBA16F                emitted radiance (linear RGB, UsdLux units); a unused
motion      RGBA32F                xyz: where the same surface point was at the previous
                                   frame (centre-relative, the previous time sample's
                                   geometry; equal to position for what did not move);
                                   w: object id (mesh prim index + 1; 0 = background)
depth       D32_SFLOAT             the camera's depth, cleared to 1 (far)
==========  =====================  ======================================================

After the pass the colour images are in SHADER_READ_ONLY_OPTIMAL and depth in
DEPTH_STENCIL_READ_ONLY_OPTIMAL (`Image.layout` says so); the pass's render-pass
dependency makes its writes visible to compute, fragment and transfer reads.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, SAMPLED, TRANSFER_SRC, Image

POSITION = vk.VK_FORMAT_R32G32B32A32_SFLOAT
NORMAL = vk.VK_FORMAT_R32G32B32A32_SFLOAT
ALBEDO = vk.VK_FORMAT_R16G16B16A16_SFLOAT
EMISSION = vk.VK_FORMAT_R16G16B16A16_SFLOAT
MOTION = vk.VK_FORMAT_R32G32B32A32_SFLOAT
DEPTH = vk.VK_FORMAT_D32_SFLOAT
#: Colour targets in attachment (and fragment output location) order.
TARGETS = (("position", POSITION), ("normal", NORMAL), ("albedo", ALBEDO), ("emission", EMISSION),
           ("motion", MOTION))


class GBuffer:
    """The six images; `centre` is the scene centre positions are relative to."""

    def __init__(self, device, width: int, height: int, centre: np.ndarray):
        self.width, self.height = int(width), int(height)
        self.centre = np.asarray(centre, np.float64)
        usage = COLOR_ATTACHMENT | SAMPLED | TRANSFER_SRC
        self.images: dict[str, Image] = {}
        try:
            for name, fmt in TARGETS:
                self.images[name] = Image(device, width, height, fmt, usage, f"gbuffer/{name}")
            self.images["depth"] = Image(device, width, height, DEPTH, DEPTH_ATTACHMENT | SAMPLED, "gbuffer/depth")
        except BaseException:
            self.destroy()
            raise
        self.position, self.normal = self.images["position"], self.images["normal"]
        self.albedo, self.emission, self.depth = self.images["albedo"], self.images["emission"], self.images["depth"]
        self.motion = self.images["motion"]

    @property
    def colors(self) -> list[Image]:
        return [self.images[name] for name, _ in TARGETS]

    def written(self) -> None:
        """Record the layouts the G-buffer render pass leaves."""
        for img in self.colors:
            img.layout = vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL
        self.depth.layout = vk.VK_IMAGE_LAYOUT_DEPTH_STENCIL_READ_ONLY_OPTIMAL

    def destroy(self) -> None:
        for img in reversed(list(self.images.values())):
            img.destroy()
