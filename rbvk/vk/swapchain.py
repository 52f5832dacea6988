"""A swapchain on a Surface, its images, and the blit of a rendered image into one.

The swapchain uses an 8-bit UNORM format (B8G8R8A8 or R8G8B8A8), so an already
sRGB-encoded display image is copied to the screen unchanged (a blit converts channel
order, never the encoding, between UNORM formats); images may also be read back (a
screenshot) before they are presented. Acquire signals a fence the host waits on, and
the frame's submission is waited on before the present, so no semaphores are needed
(one frame in flight).
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from .buffer import TRANSFER_DST as BUF_DST, Buffer
from .errors import RbvkError, call
from .resource import Resource
from .sync import Fence

UNORM_FORMATS = (vk.VK_FORMAT_B8G8R8A8_UNORM, vk.VK_FORMAT_R8G8B8A8_UNORM)
_COLOR = vk.VkImageSubresourceRange(aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, baseMipLevel=0, levelCount=1,
                                    baseArrayLayer=0, layerCount=1)
_LAYERS = vk.VkImageSubresourceLayers(aspectMask=vk.VK_IMAGE_ASPECT_COLOR_BIT, mipLevel=0, baseArrayLayer=0,
                                      layerCount=1)


def _device_function(device, name: str):
    return vk.vkGetDeviceProcAddr(device.handle, name)


class Swapchain(Resource):
    def __init__(self, device, surface, width: int, height: int, name: str = "window/swapchain", old=None):
        super().__init__(device, name)
        caps = surface.capabilities()
        formats = {f.format: f for f in surface.formats()}
        chosen = next((formats[f] for f in UNORM_FORMATS if f in formats), None)
        if chosen is None:
            raise RbvkError(f"the window surface offers no 8-bit UNORM format (has {sorted(formats)})")
        self.format = chosen.format
        cur = caps.currentExtent
        if cur.width != 0xFFFFFFFF:
            width, height = cur.width, cur.height
        self.width = int(min(max(width, caps.minImageExtent.width), caps.maxImageExtent.width))
        self.height = int(min(max(height, caps.minImageExtent.height), caps.maxImageExtent.height))
        count = caps.minImageCount + 1
        if caps.maxImageCount:
            count = min(count, caps.maxImageCount)
        usage = vk.VK_IMAGE_USAGE_TRANSFER_DST_BIT | vk.VK_IMAGE_USAGE_TRANSFER_SRC_BIT
        if (caps.supportedUsageFlags & usage) != usage:
            raise RbvkError("the window surface's images cannot be blitted to and read back")
        info = vk.VkSwapchainCreateInfoKHR(
            surface=surface.handle, minImageCount=count, imageFormat=self.format, imageColorSpace=chosen.colorSpace,
            imageExtent=vk.VkExtent2D(width=self.width, height=self.height), imageArrayLayers=1, imageUsage=usage,
            imageSharingMode=vk.VK_SHARING_MODE_EXCLUSIVE, preTransform=caps.currentTransform,
            compositeAlpha=vk.VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR, presentMode=vk.VK_PRESENT_MODE_FIFO_KHR,
            clipped=vk.VK_TRUE, oldSwapchain=old.handle if old is not None else None)
        self.handle = call(f"vkCreateSwapchainKHR({name})", _device_function(device, "vkCreateSwapchainKHR"),
                           device.handle, info, None)
        self.images = list(_device_function(device, "vkGetSwapchainImagesKHR")(device.handle, self.handle))
        self.acquired = Fence(device, name + "/acquired")

    def acquire(self) -> int | None:
        """Index of the next image, waited for; None when the swapchain must be rebuilt."""
        try:
            index = _device_function(self.device, "vkAcquireNextImageKHR")(
                self.device.handle, self.handle, 0xFFFFFFFFFFFFFFFF, None, self.acquired.handle)
        except (vk.VkErrorOutOfDateKhr, vk.VkSuboptimalKhr):
            return None
        self.acquired.wait()
        self.acquired.reset()
        return int(index)

    def record_blit(self, cmd, index: int, source, screenshot: Buffer | None = None) -> None:
        """Blit `source` (an Image, left in the layout it had) over image `index`, optionally copy
        the result into the host buffer `screenshot` (width x height x 4 bytes), and
        leave the image ready to present."""
        image = self.images[index]

        def barrier(old, new, src_access, dst_access, src_stage, dst_stage):
            b = vk.VkImageMemoryBarrier(srcAccessMask=src_access, dstAccessMask=dst_access, oldLayout=old,
                                        newLayout=new, srcQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED,
                                        dstQueueFamilyIndex=vk.VK_QUEUE_FAMILY_IGNORED, image=image,
                                        subresourceRange=_COLOR)
            vk.vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 0, None, 0, None, 1, [b])

        transfer = vk.VK_PIPELINE_STAGE_TRANSFER_BIT
        barrier(vk.VK_IMAGE_LAYOUT_UNDEFINED, vk.VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 0,
                vk.VK_ACCESS_TRANSFER_WRITE_BIT, vk.VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, transfer)
        blit = vk.VkImageBlit(
            srcSubresource=_LAYERS, srcOffsets=[vk.VkOffset3D(x=0, y=0, z=0),
                                                vk.VkOffset3D(x=source.width, y=source.height, z=1)],
            dstSubresource=_LAYERS, dstOffsets=[vk.VkOffset3D(x=0, y=0, z=0),
                                                vk.VkOffset3D(x=self.width, y=self.height, z=1)])
        previous = source.layout
        source.transition(cmd, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
        vk.vkCmdBlitImage(cmd, source.handle, source.layout, image, vk.VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1,
                          [blit], vk.VK_FILTER_NEAREST)
        source.transition(cmd, previous)
        layout = vk.VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL
        if screenshot is not None:
            barrier(layout, vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, vk.VK_ACCESS_TRANSFER_WRITE_BIT,
                    vk.VK_ACCESS_TRANSFER_READ_BIT, transfer, transfer)
            layout = vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL
            region = vk.VkBufferImageCopy(bufferOffset=0, bufferRowLength=0, bufferImageHeight=0,
                                          imageSubresource=_LAYERS, imageOffset=vk.VkOffset3D(x=0, y=0, z=0),
                                          imageExtent=vk.VkExtent3D(width=self.width, height=self.height, depth=1))
            vk.vkCmdCopyImageToBuffer(cmd, image, layout, screenshot.handle, 1, [region])
        barrier(layout, vk.VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, vk.VK_ACCESS_TRANSFER_WRITE_BIT
                | vk.VK_ACCESS_TRANSFER_READ_BIT, 0, transfer, vk.VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT)

    def screenshot_buffer(self) -> Buffer:
        return Buffer(self.device, self.width * self.height * 4, BUF_DST, self.name + "/screenshot", host=True,
                      readback=True)

    def read_screenshot(self, buffer: Buffer) -> np.ndarray:
        """(H, W, 4) RGBA uint8 of a screenshot buffer (channel order of the format undone)."""
        pixels = buffer.view(np.uint8, self.width * self.height * 4).reshape(self.height, self.width, 4).copy()
        return pixels[..., [2, 1, 0, 3]] if self.format == vk.VK_FORMAT_B8G8R8A8_UNORM else pixels

    def present(self, index: int) -> bool:
        """Queue image `index` for display; False when the swapchain must be rebuilt."""
        info = vk.VkPresentInfoKHR(swapchainCount=1, pSwapchains=[self.handle], pImageIndices=[index])
        try:
            _device_function(self.device, "vkQueuePresentKHR")(self.device.queue, info)
        except (vk.VkErrorOutOfDateKhr, vk.VkSuboptimalKhr):
            return False
        return True

    def _release(self, handle) -> None:
        self.acquired.destroy()
        _device_function(self.device, "vkDestroySwapchainKHR")(self.device.handle, handle, None)
