"""Command pools, reusable command buffers and fenced submission."""
from __future__ import annotations

from contextlib import contextmanager

import vulkan as vk

from .errors import call
from .resource import Resource
from .sync import Fence


class CommandBuffer:
    """A primary command buffer recorded once and submitted many times.

    Owned by its pool (freed with it); `record()` is a context manager around
    vkBegin/EndCommandBuffer, `submit()` runs it and waits on its own fence.
    """

    def __init__(self, pool: "CommandPool", name: str):
        self.pool = pool
        self.name = name
        info = vk.VkCommandBufferAllocateInfo(
            commandPool=pool.handle, level=vk.VK_COMMAND_BUFFER_LEVEL_PRIMARY, commandBufferCount=1
        )
        self.handle = call(f"vkAllocateCommandBuffers({name})", vk.vkAllocateCommandBuffers, pool.device.handle, info)[0]
        pool.device.set_name(vk.VK_OBJECT_TYPE_COMMAND_BUFFER, self.handle, name)
        self.fence = Fence(pool.device, name + "/fence")
        pool._buffers.append(self)

    @contextmanager
    def record(self, one_time: bool = False):
        # Reusable buffers allow simultaneous use so a benchmark can queue the same work
        # back to back; the barrier each one begins with orders successive submissions.
        flags = (vk.VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT if one_time
                 else vk.VK_COMMAND_BUFFER_USAGE_SIMULTANEOUS_USE_BIT)
        vk.vkBeginCommandBuffer(self.handle, vk.VkCommandBufferBeginInfo(flags=flags))
        yield self.handle
        vk.vkEndCommandBuffer(self.handle)

    def submit(self, wait: bool = True, repeat: int = 1) -> None:
        """Queue the buffer `repeat` times back to back (one submit call; only the
        last carries the fence), optionally waiting for it."""
        self.fence.reset()
        info = vk.VkSubmitInfo(commandBufferCount=1, pCommandBuffers=[self.handle])
        call(f"vkQueueSubmit({self.name})", vk.vkQueueSubmit, self.pool.device.queue, repeat, [info] * repeat,
             self.fence.handle)
        if wait:
            self.fence.wait()

    def wait(self) -> None:
        self.fence.wait()

    def free(self, pool_destroyed: bool = False) -> None:
        """Return the buffer to its pool (a destroyed pool has already freed it)."""
        if self.handle is None:
            return
        handle, self.handle = self.handle, None
        self.fence.destroy()
        if not pool_destroyed:
            vk.vkFreeCommandBuffers(self.pool.device.handle, self.pool.handle, 1, [handle])
        if self in self.pool._buffers:
            self.pool._buffers.remove(self)


class CommandPool(Resource):
    """A pool on the device's queue family; `one_shot()` records, submits and waits."""

    def __init__(self, device, name: str = "commands"):
        super().__init__(device, name)
        info = vk.VkCommandPoolCreateInfo(
            queueFamilyIndex=device.queue_family,
            flags=vk.VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT,
        )
        self.handle = call(f"vkCreateCommandPool({name})", vk.vkCreateCommandPool, device.handle, info, None)
        self._buffers: list[CommandBuffer] = []

    def allocate(self, name: str) -> CommandBuffer:
        return CommandBuffer(self, name)

    @contextmanager
    def one_shot(self, name: str):
        cmd = CommandBuffer(self, name)
        try:
            with cmd.record(one_time=True) as handle:
                yield handle
            cmd.submit(wait=True)
        finally:
            cmd.free()

    def _release(self, handle) -> None:
        vk.vkDestroyCommandPool(self.device.handle, handle, None)  # frees its buffers too
        for cmd in list(self._buffers):
            cmd.free(pool_destroyed=True)
