"""Binary semaphores (GPU-to-GPU ordering, e.g. swapchain acquire before a blit)."""
from __future__ import annotations

import vulkan as vk

from .errors import call
from .resource import Resource


class Semaphore(Resource):
    def __init__(self, device, name: str):
        super().__init__(device, name)
        self.handle = call(f"vkCreateSemaphore({name})", vk.vkCreateSemaphore, device.handle,
                           vk.VkSemaphoreCreateInfo(), None)
        device.set_name(vk.VK_OBJECT_TYPE_SEMAPHORE, self.handle, name)

    def _release(self, handle) -> None:
        vk.vkDestroySemaphore(self.device.handle, handle, None)
