"""Device memory: type selection and allocations that know their size and mapping."""
from __future__ import annotations

import vulkan as vk

from .errors import RbvkError, call
from .resource import Resource

DEVICE_LOCAL = vk.VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT
HOST_VISIBLE = vk.VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | vk.VK_MEMORY_PROPERTY_HOST_COHERENT_BIT
#: Read-backs prefer cached host memory: uncached reads are very slow on discrete GPUs.
HOST_CACHED = HOST_VISIBLE | vk.VK_MEMORY_PROPERTY_HOST_CACHED_BIT


def find_memory_type(device, type_bits: int, wanted: int, fallback: int | None = None) -> int:
    props = device.memory_properties
    for flags in (wanted, fallback):
        if flags is None:
            continue
        for i in range(props.memoryTypeCount):
            if type_bits & (1 << i) and props.memoryTypes[i].propertyFlags & flags == flags:
                return i
    raise RbvkError(f"no memory type with flags {wanted:#x} among type bits {type_bits:#x}")


class Allocation(Resource):
    """One VkDeviceMemory; tracks bytes allocated for peak-memory reports."""

    live_bytes = 0
    peak_bytes = 0

    def __init__(self, device, size: int, type_index: int, name: str):
        super().__init__(device, name, owned=True)
        self.size = size
        self.host_visible = bool(
            device.memory_properties.memoryTypes[type_index].propertyFlags
            & vk.VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT
        )
        info = vk.VkMemoryAllocateInfo(allocationSize=size, memoryTypeIndex=type_index)
        self.handle = call(f"vkAllocateMemory({name}, {size} bytes)", vk.vkAllocateMemory, device.handle, info, None)
        device.set_name(vk.VK_OBJECT_TYPE_DEVICE_MEMORY, self.handle, name)
        Allocation.live_bytes += size
        Allocation.peak_bytes = max(Allocation.peak_bytes, Allocation.live_bytes)
        self._mapped = None

    def map(self):
        """A persistent host mapping (a cffi buffer over the whole allocation)."""
        if self._mapped is None:
            self._mapped = vk.vkMapMemory(self.device.handle, self.handle, 0, self.size, 0)
        return self._mapped

    def _release(self, handle) -> None:
        if self._mapped is not None:
            vk.vkUnmapMemory(self.device.handle, handle)
            self._mapped = None
        vk.vkFreeMemory(self.device.handle, handle, None)
        Allocation.live_bytes -= self.size

    @classmethod
    def reset_peak(cls) -> None:
        cls.peak_bytes = cls.live_bytes
