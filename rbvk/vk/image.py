"""2D images with one view, and samplers."""
from __future__ import annotations

import numpy as np
import vulkan as vk

from .buffer import TRANSFER_DST as BUF_DST, TRANSFER_SRC as BUF_SRC, Buffer
from .errors import call
from .memory import DEVICE_LOCAL, Allocation, find_memory_type
from .resource import Resource

STORAGE = vk.VK_IMAGE_USAGE_STORAGE_BIT
SAMPLED = vk.VK_IMAGE_USAGE_SAMPLED_BIT
TRANSFER_DST = vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT
TRANSFER_SRC = vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT
COLOR_ATTACHMENT = vk.VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT
DEPTH_ATTACHMENT = vk.VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT
DEPTH_FORMATS = (vk.VK_FORMAT_D32_SFLOAT,)

_FORMAT_DTYPE = {
    vk.VK_FORMAT_R32_UINT: (np.uint32, 1),
    vk.VK_FORMAT_R32_SFLOAT: (np.float32, 1),
    vk.VK_FORMAT_R32G32B32A32_SFLOAT: (np.float32, 4),
    vk.VK_FORMAT_R16G16B16A16_SFLOAT: (np.float16, 4),
    vk.VK_FORMAT_R8G8B8A8_UNORM: (np.uint8, 4),
}

def _range(aspect: int):
    return vk.VkImageSubresourceRange(aspectMask=aspect, baseMipLevel=0, levelCount=1, baseArrayLayer=0, layerCount=1)


_COLOR = _range(vk.VK_IMAGE_ASPECT_COLOR_BIT)


class Image(Resource):
    """A 2D single-mip image, its memory and one view; tracks its current layout."""

    def __init__(self, device, width: int, height: int, fmt: int, usage: int, name: str):
        super().__init__(device, name)
        self.width, self.height, self.format = int(width), int(height), fmt
        info = vk.VkImageCreateInfo(
            imageType=vk.VK_IMAGE_TYPE_2D, format=fmt,
            extent=vk.VkExtent3D(width=self.width, height=self.height, depth=1),
            mipLevels=1, arrayLayers=1, samples=vk.VK_SAMPLE_COUNT_1_BIT,
            tiling=vk.VK_IMAGE_TILING_OPTIMAL, usage=usage,
            sharingMode=vk.VK_SHARING_MODE_EXCLUSIVE, initialLayout=vk.VK_IMAGE_LAYOUT_UNDEFINED,
        )
        self.handle = call(f"vkCreateImage({name})", vk.vkCreateImage, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_IMAGE, self.handle, name)
        req = vk.vkGetImageMemoryRequirements(device.handle, self.handle)
        self.memory, self.view = None, None
        try:
            self.memory = Allocation(device, req.size, find_memory_type(device, req.memoryTypeBits, DEVICE_LOCAL),
                                     name + "/memory")
        except BaseException:  # out of memory: no VkImage left behind holding nothing
            self.destroy()
            raise
        vk.vkBindImageMemory(device.handle, self.handle, self.memory.handle, 0)
        # Depth formats get a depth-aspect view (attachment and sampling alike).
        self.aspect = vk.VK_IMAGE_ASPECT_DEPTH_BIT if fmt in DEPTH_FORMATS else vk.VK_IMAGE_ASPECT_COLOR_BIT
        self._range = _range(self.aspect)
        view_info = vk.VkImageViewCreateInfo(
            image=self.handle, viewType=vk.VK_IMAGE_VIEW_TYPE_2D, format=fmt, subresourceRange=self._range
        )
        self.view = vk.vkCreateImageView(device.handle, view_info, None)
        device.set_name(vk.VK_OBJECT_TYPE_IMAGE_VIEW, self.view, name + "/view")
        self.layout = vk.VK_IMAGE_LAYOUT_UNDEFINED

    def transition(self, cmd, new_layout: int, src_stage=vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT,
                   dst_stage=vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT,
                   src_access=vk.VK_ACCESS_MEMORY_WRITE_BIT,
                   dst_access=vk.VK_ACCESS_MEMORY_READ_BIT | vk.VK_ACCESS_MEMORY_WRITE_BIT) -> None:
        """Record a layout change (also a full memory dependency between the stages)."""
        barrier = vk.VkImageMemoryBarrier(
            srcAccessMask=src_access, dstAccessMask=dst_access,
            oldLayout=self.layout, newLayout=new_layout,
            srcQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED, dstQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED,
            image=self.handle, subresourceRange=self._range,
        )
        vk.vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, None, 0, None, 1, [barrier])
        self.layout = new_layout

    def clear_uint(self, cmd, value: int) -> None:
        color = vk.VkClearColorValue(uint32=[value, value, value, value])
        vk.vkCmdClearColorImage(cmd, self.handle, self.layout, color, 1, [_COLOR])

    def clear_float(self, cmd, value: float) -> None:
        color = vk.VkClearColorValue(float32=[value, value, value, value])
        vk.vkCmdClearColorImage(cmd, self.handle, self.layout, color, 1, [_COLOR])

    def _region(self):
        return vk.VkBufferImageCopy(
            bufferOffset=0, bufferRowLength=0, bufferImageHeight=0,
            imageSubresource=vk.VkImageSubresourceLayers(
                aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, mipLevel=0, baseArrayLayer=0, layerCount=1),
            imageOffset=vk.VkOffset3D(x=0, y=0, z=0),
            imageExtent=vk.VkExtent3D(width=self.width, height=self.height, depth=1),
        )

    def upload(self, commands, pixels: np.ndarray, final_layout=vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL) -> None:
        dtype, channels = _FORMAT_DTYPE[self.format]
        data = np.ascontiguousarray(pixels, dtype=dtype).reshape(self.height, self.width, channels)
        with Buffer(self.device, data.nbytes, BUF_SRC, self.name + "/staging", host=True) as staging:
            staging.write(data)
            with commands.one_shot(self.name + "/upload") as cmd:
                self.transition(cmd, vk.VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL)
                vk.vkCmdCopyBufferToImage(cmd, staging.handle, self.handle, self.layout, 1, [self._region()])
                self.transition(cmd, final_layout)

    def read(self, commands) -> np.ndarray:
        """Copy the image back to the host as (height, width[, channels])."""
        dtype, channels = _FORMAT_DTYPE[self.format]
        nbytes = self.width * self.height * channels * np.dtype(dtype).itemsize
        with Buffer(self.device, nbytes, BUF_DST, self.name + "/readback", host=True, readback=True) as staging:
            with commands.one_shot(self.name + "/read") as cmd:
                previous = self.layout
                self.transition(cmd, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
                vk.vkCmdCopyImageToBuffer(cmd, self.handle, self.layout, staging.handle, 1, [self._region()])
                if previous != vk.VK_IMAGE_LAYOUT_UNDEFINED:
                    self.transition(cmd, previous)
            out = staging.view(dtype, self.width * self.height * channels).copy()
        return out.reshape((self.height, self.width) + ((channels,) if channels > 1 else ()))

    def _release(self, handle) -> None:
        if self.view is not None:
            vk.vkDestroyImageView(self.device.handle, self.view, None)
        vk.vkDestroyImage(self.device.handle, handle, None)
        if self.memory is not None:
            self.memory.destroy()


class Sampler(Resource):
    def __init__(self, device, name: str, linear: bool = True, clamp: bool = True, repeat_u: bool = False):
        """`clamp` to the edge, else repeat; `repeat_u` repeats in u whatever `clamp`
        says (a lat-long image: around in longitude, clamped at the poles)."""
        super().__init__(device, name)
        filt = vk.VK_FILTER_LINEAR if linear else vk.VK_FILTER_NEAREST
        mode = vk.VK_SAMPLER_ADDRESS_MODE_CLAMP_TO_EDGE if clamp else vk.VK_SAMPLER_ADDRESS_MODE_REPEAT
        info = vk.VkSamplerCreateInfo(
            magFilter=filt, minFilter=filt, mipmapMode=vk.VK_SAMPLER_MIPMAP_MODE_NEAREST,
            addressModeU=vk.VK_SAMPLER_ADDRESS_MODE_REPEAT if repeat_u else mode, addressModeV=mode,
            addressModeW=mode, maxLod=0.0,
        )
        self.handle = call(f"vkCreateSampler({name})", vk.vkCreateSampler, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_SAMPLER, self.handle, name)

    def _release(self, handle) -> None:
        vk.vkDestroySampler(self.device.handle, handle, None)
