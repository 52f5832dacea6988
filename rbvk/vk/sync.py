"""Fences and the barrier helpers the passes share."""
from __future__ import annotations

import vulkan as vk

from .errors import call
from .resource import Resource

NO_TIMEOUT = 0xFFFFFFFFFFFFFFFF


class Fence(Resource):
    def __init__(self, device, name: str, signaled: bool = False):
        super().__init__(device, name)
        flags = vk.VK_FENCE_CREATE_SIGNALED_BIT if signaled else 0
        self.handle = call(f"vkCreateFence({name})", vk.vkCreateFence, device.handle,
                           vk.VkFenceCreateInfo(flags=flags), None)
        device.set_name(vk.VK_OBJECT_TYPE_FENCE, self.handle, name)

    def wait(self, timeout_ns: int = NO_TIMEOUT) -> None:
        call(f"vkWaitForFences({self.name})", vk.vkWaitForFences, self.device.handle, 1, [self.handle], vk.VK_TRUE, timeout_ns)

    def reset(self) -> None:
        vk.vkResetFences(self.device.handle, 1, [self.handle])

    def _release(self, handle) -> None:
        vk.vkDestroyFence(self.device.handle, handle, None)


def memory_barrier(cmd, src_stage: int, dst_stage: int, src_access: int, dst_access: int) -> None:
    """A global memory barrier: enough for passes that hand buffers and images on."""
    barrier = vk.VkMemoryBarrier(srcAccessMask=src_access, dstAccessMask=dst_access)
    vk.vkCmdPipelineBarrier(cmd, src_stage, dst_stage, 0, 1, [barrier], 0, None, 0, None)


TRANSFER = vk.VK_PIPELINE_STAGE_TRANSFER_BIT
FRAGMENT = vk.VK_PIPELINE_STAGE_FRAGMENT_SHADER_BIT
COMPUTE = vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT
VERTEX_STAGES = vk.VK_PIPELINE_STAGE_VERTEX_SHADER_BIT | vk.VK_PIPELINE_STAGE_VERTEX_INPUT_BIT
HOST = vk.VK_PIPELINE_STAGE_HOST_BIT
SHADER_RW = vk.VK_ACCESS_SHADER_READ_BIT | vk.VK_ACCESS_SHADER_WRITE_BIT
TRANSFER_W = vk.VK_ACCESS_TRANSFER_WRITE_BIT
TRANSFER_RW = vk.VK_ACCESS_TRANSFER_READ_BIT | vk.VK_ACCESS_TRANSFER_WRITE_BIT
HOST_R = vk.VK_ACCESS_HOST_READ_BIT
