"""Buffers with their own memory, plus upload and read-back through staging buffers."""
from __future__ import annotations

import numpy as np
import vulkan as vk

from .errors import call
from .memory import DEVICE_LOCAL, HOST_CACHED, HOST_VISIBLE, Allocation, find_memory_type
from .resource import Resource

STORAGE = vk.VK_BUFFER_USAGE_STORAGE_BUFFER_BIT
UNIFORM = vk.VK_BUFFER_USAGE_UNIFORM_BUFFER_BIT
VERTEX = vk.VK_BUFFER_USAGE_VERTEX_BUFFER_BIT
TRANSFER_SRC = vk.VK_BUFFER_USAGE_TRANSFER_SRC_BIT
TRANSFER_DST = vk.VK_BUFFER_USAGE_TRANSFER_DST_BIT


class Buffer(Resource):
    """A VkBuffer bound to a dedicated allocation.

    `host=True` puts it in host-visible coherent memory (uniforms, staging, small
    counters read every direction); otherwise it is device-local and filled with
    `upload()` / read with `read()` through a temporary staging buffer.
    """

    def __init__(self, device, size: int, usage: int, name: str, host: bool = False, readback: bool = False):
        super().__init__(device, name)
        self.size = max(int(size), 4)
        info = vk.VkBufferCreateInfo(size=self.size, usage=usage, sharingMode=vk.VK_SHARING_MODE_EXCLUSIVE)
        self.handle = call(f"vkCreateBuffer({name})", vk.vkCreateBuffer, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_BUFFER, self.handle, name)
        req = vk.vkGetBufferMemoryRequirements(device.handle, self.handle)
        if host:
            wanted, fallback = (HOST_CACHED, HOST_VISIBLE) if readback else (HOST_VISIBLE, None)
        else:
            wanted, fallback = DEVICE_LOCAL, None
        type_index = find_memory_type(device, req.memoryTypeBits, wanted, fallback)
        self.memory = None
        try:
            self.memory = Allocation(device, req.size, type_index, name + "/memory")
        except BaseException:  # out of memory: no VkBuffer left behind holding nothing
            self.destroy()
            raise
        vk.vkBindBufferMemory(device.handle, self.handle, self.memory.handle, 0)
        self.host = host

    def _release(self, handle) -> None:
        vk.vkDestroyBuffer(self.device.handle, handle, None)
        if self.memory is not None:
            self.memory.destroy()

    # -- host access (host buffers) --------------------------------------------------
    def write(self, data: np.ndarray | bytes, offset: int = 0) -> None:
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1) if isinstance(data, np.ndarray) else np.frombuffer(data, np.uint8)
        mapped = np.frombuffer(self.memory.map(), np.uint8)
        mapped[offset:offset + raw.size] = raw

    def view(self, dtype, count: int | None = None, offset: int = 0) -> np.ndarray:
        """A numpy view over host-visible memory (valid until destroy)."""
        dtype = np.dtype(dtype)
        count = (self.size - offset) // dtype.itemsize if count is None else count
        return np.frombuffer(self.memory.map(), dtype, count, offset)

    # -- staged access (device-local buffers) ---------------------------------------
    def upload(self, commands, data: np.ndarray, offset: int = 0) -> None:
        raw = np.ascontiguousarray(data).view(np.uint8).reshape(-1)
        if self.host:
            self.write(raw, offset)
            return
        with Buffer(self.device, raw.size, TRANSFER_SRC, self.name + "/staging", host=True) as staging:
            staging.write(raw)
            with commands.one_shot(self.name + "/upload") as cmd:
                region = vk.VkBufferCopy(srcOffset=0, dstOffset=offset, size=raw.size)
                vk.vkCmdCopyBuffer(cmd, staging.handle, self.handle, 1, [region])

    def read(self, commands, dtype, count: int | None = None, offset: int = 0) -> np.ndarray:
        dtype = np.dtype(dtype)
        count = (self.size - offset) // dtype.itemsize if count is None else count
        nbytes = count * dtype.itemsize
        if nbytes == 0:
            return np.zeros(0, dtype)
        if self.host:
            return self.view(dtype, count, offset).copy()
        with Buffer(self.device, nbytes, TRANSFER_DST, self.name + "/readback", host=True, readback=True) as staging:
            with commands.one_shot(self.name + "/read") as cmd:
                region = vk.VkBufferCopy(srcOffset=offset, dstOffset=0, size=nbytes)
                vk.vkCmdCopyBuffer(cmd, self.handle, staging.handle, 1, [region])
            return staging.view(dtype, count).copy()


def zero_for_compute(commands, name: str, *buffers) -> None:
    """Fill every given buffer (None skipped) with zeros in one submission, made visible
    to the compute shaders that accumulate into them next."""
    from . import sync

    with commands.one_shot(name) as cmd:
        for b in buffers:
            if b is not None:
                vk.vkCmdFillBuffer(cmd, b.handle, 0, b.size, 0)
        sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
