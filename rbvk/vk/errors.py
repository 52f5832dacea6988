"""Errors raised by the Vulkan core, always with the context needed to act on them."""
from __future__ import annotations


class RbvkError(Exception):
    """Base of all rbvk errors; the CLI prints these without a traceback."""


class VulkanUnavailable(RbvkError):
    """No Vulkan loader or no usable device: the message says what was found and why not."""


class DeviceSelectionError(RbvkError):
    """No device met the requirements; carries every rejection reason."""

    def __init__(self, message: str, rejections: dict[str, list[str]]):
        lines = [message] + [f"  {name}: {'; '.join(r)}" for name, r in rejections.items()]
        super().__init__("\n".join(lines))
        self.rejections = rejections


class VulkanCallError(RbvkError):
    """A Vulkan call failed; says which call and for which object."""


class OutOfDeviceMemory(VulkanCallError):
    """vkAllocateMemory failed for want of memory (VK_ERROR_OUT_OF_DEVICE_MEMORY or
    _HOST_MEMORY), or an allocation would pass RBVK_MEMORY_LIMIT (rbvk.vk.memory); callers
    that can do with less (tiles, sectors) catch it."""

    def __init__(self, message: str, size: int):
        super().__init__(message)
        self.size = size


class ValidationError(RbvkError):
    """The validation layers reported an error (raised in strict mode)."""


def call(context: str, fn, *args):
    """Run a `vulkan` binding call, re-raising its exception with `context` attached."""
    import vulkan as vk

    try:
        return fn(*args)
    except vk.VkError as exc:  # VkError subclasses carry the VkResult in their class name
        raise VulkanCallError(f"{context}: {type(exc).__name__}") from exc
