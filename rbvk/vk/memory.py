"""Device memory: type selection and allocations that know their size and mapping.

`RBVK_MEMORY_LIMIT` (bytes, or with a K, M or G suffix: KiB, MiB, GiB) caps the bytes
rbvk holds allocated at once: an allocation that would pass it fails as the driver's
would, with OutOfDeviceMemory (VK_ERROR_OUT_OF_DEVICE_MEMORY), so that the fallbacks
for a device too small (tiled bundles, a bake in sectors) can be tested on any device.
"""
from __future__ import annotations

import os

import vulkan as vk

from .errors import OutOfDeviceMemory, RbvkError, VulkanCallError, call
from .resource import Resource

LIMIT_ENV = "RBVK_MEMORY_LIMIT"
_SUFFIXES = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30}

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


def memory_limit() -> int | None:
    """The bytes $RBVK_MEMORY_LIMIT allows, or None (no limit but the device's)."""
    text = os.environ.get(LIMIT_ENV, "").strip()
    if not text:
        return None
    number, suffix = (text[:-1], text[-1].upper()) if text[-1].upper() in "KMG" else (text, "")
    try:
        value = int(float(number) * _SUFFIXES[suffix])
    except (ValueError, OverflowError):
        value = -1
    if value <= 0:
        raise RbvkError(f"{LIMIT_ENV}={text!r}: not a number of bytes > 0 (a K, M or G suffix may follow)")
    return value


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
        context = f"vkAllocateMemory({name}, {size} bytes)"
        try:
            limit = memory_limit()
            if limit is not None and Allocation.live_bytes + size > limit:
                raise OutOfDeviceMemory(f"{context}: VkErrorOutOfDeviceMemory ({LIMIT_ENV}={limit} bytes, "
                                        f"{Allocation.live_bytes} in use)", size)
            info = vk.VkMemoryAllocateInfo(allocationSize=size, memoryTypeIndex=type_index)
            try:
                self.handle = call(context, vk.vkAllocateMemory, device.handle, info, None)
            except VulkanCallError as exc:
                if isinstance(exc.__cause__, (vk.VkErrorOutOfDeviceMemory, vk.VkErrorOutOfHostMemory)):
                    raise OutOfDeviceMemory(str(exc), size) from exc.__cause__
                raise
        except BaseException:
            self.destroy()  # nothing was allocated: only the live-object count to undo
            raise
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
