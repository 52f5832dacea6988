"""Device memory: type selection and allocations that know their size and mapping.

A memory budget caps the bytes rbvk holds allocated at once: an allocation that would
pass it fails as the driver's would, with OutOfDeviceMemory (VK_ERROR_OUT_OF_DEVICE_MEMORY),
and the fallbacks for a device too small take over (area-light shadow maps at half the
edge, bundles traced in tiles, a bake in sectors), so a bake's peak stays under it. The
budget in force is the smaller of `memory_budget`'s (`rbvk bake --memory-budget`, by
default DEFAULT_SHARE of the device's largest device-local heap) and
`RBVK_MEMORY_LIMIT`'s (bytes, or with a K, M or G suffix: KiB, MiB, GiB; for tests).
"""
from __future__ import annotations

import os
from contextlib import contextmanager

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


DEFAULT_SHARE = 0.9  # of the largest device-local heap: the rest for the driver and other programs
_budget: int | None = None  # `memory_budget`'s bytes, while one is in force


def parse_bytes(text: str) -> int | None:
    """Bytes from `text` (a number, optionally with a K, M or G suffix: KiB, MiB, GiB), or
    None where it is not a number of bytes > 0."""
    text = text.strip()
    number, suffix = (text[:-1], text[-1].upper()) if text and text[-1].upper() in "KMG" else (text, "")
    try:
        value = int(float(number) * _SUFFIXES[suffix])
    except (ValueError, OverflowError):
        return None
    return value if value > 0 else None


def budget_bytes(value) -> int:
    """`value` (bytes, or their text with a K, M or G suffix) as bytes; ValueError naming it
    where it is not a number of bytes > 0 (`rbvk bake --memory-budget`, `rbvk.bake`)."""
    parsed = parse_bytes(str(value))
    if parsed is None:
        raise ValueError(f"{value!r} is not a number of bytes > 0 (a K, M or G suffix may follow)")
    return parsed


def memory_limit() -> int | None:
    """The bytes rbvk may hold allocated: the smaller of the budget in force and
    $RBVK_MEMORY_LIMIT's, or None (no limit but the device's)."""
    text = os.environ.get(LIMIT_ENV, "").strip()
    env = None
    if text:
        env = parse_bytes(text)
        if env is None:
            raise RbvkError(f"{LIMIT_ENV}={text!r}: not a number of bytes > 0 (a K, M or G suffix may follow)")
    limits = [v for v in (env, _budget) if v is not None]
    return min(limits) if limits else None


@contextmanager
def memory_budget(limit: int | None):
    """Allocations inside stay under `limit` bytes in all (None: no budget of this kind)."""
    global _budget
    previous, _budget = _budget, limit
    try:
        yield
    finally:
        _budget = previous


def device_memory(device) -> int:
    """The size of the device's largest device-local memory heap (bytes)."""
    props = device.memory_properties
    sizes = [props.memoryHeaps[i].size for i in range(props.memoryHeapCount)
             if props.memoryHeaps[i].flags & vk.VK_MEMORY_HEAP_DEVICE_LOCAL_BIT]
    return int(max(sizes, default=0) or max(props.memoryHeaps[i].size for i in range(props.memoryHeapCount)))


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
                raise OutOfDeviceMemory(f"{context}: VkErrorOutOfDeviceMemory (memory budget {limit} bytes, "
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
