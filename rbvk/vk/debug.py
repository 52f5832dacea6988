"""Validation-layer messages and debug names.

The messenger collects every validation message; `messages` is what the test suite's
autouse fixture checks (any warning or error fails the test). Objects get debug names
(`vkSetDebugUtilsObjectNameEXT`) so a message names "bundle/nodes", not a raw handle.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import vulkan as vk

log = logging.getLogger("rbvk.validation")

VALIDATION_LAYER = "VK_LAYER_KHRONOS_validation"
DEBUG_UTILS = "VK_EXT_debug_utils"

_SEVERITY = {
    vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_VERBOSE_BIT_EXT: "verbose",
    vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT: "info",
    vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT: "warning",
    vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT: "error",
}


@dataclass(frozen=True)
class Message:
    severity: str
    text: str


#: Warnings and errors reported since the last `take_messages()`; process-wide because the
#: `vulkan` package routes every messenger through one C callback.
messages: list[Message] = []


def take_messages() -> list[Message]:
    out = list(messages)
    messages.clear()
    return out


def _on_message(severity, types, data, user_data):
    text = vk.ffi.string(data.pMessage).decode(errors="replace") if data.pMessage else ""
    level = _SEVERITY.get(severity, "info")
    if level in ("warning", "error"):
        messages.append(Message(level, text))
        log.warning("%s: %s", level, text)
    else:
        log.debug("%s", text)
    return vk.VK_FALSE


def messenger_create_info():
    """Create-info for a messenger; also chained into instance creation so that messages
    from vkCreateInstance / vkDestroyInstance themselves are caught."""
    return vk.VkDebugUtilsMessengerCreateInfoEXT(
        messageSeverity=vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT
        | vk.VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT,
        messageType=vk.VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT
        | vk.VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT
        | vk.VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT,
        pfnUserCallback=_on_message,
    )


VALIDATION_FEATURES = "VK_EXT_validation_features"


def require_validation_features() -> str:
    """The layer's own VK_EXT_validation_features, which sync validation is enabled
    through; an error naming it where the installed layer lacks it."""
    from .errors import VulkanUnavailable

    names = {vk.ffi.string(p.extensionName).decode() if not isinstance(p.extensionName, str) else p.extensionName
             for p in vk.vkEnumerateInstanceExtensionProperties(VALIDATION_LAYER)}
    if VALIDATION_FEATURES not in names:
        raise VulkanUnavailable(f"RBVK_VALIDATION=sync: {VALIDATION_LAYER} does not offer {VALIDATION_FEATURES}")
    return VALIDATION_FEATURES


def instance_chain(messenger: bool, sync: bool):
    """vkCreateInstance's pNext: the messenger's create-info (so instance creation's own
    messages are caught) and, with `sync`, VkValidationFeaturesEXT enabling
    synchronization validation."""
    head = messenger_create_info() if messenger else None
    if not sync:
        return head
    return vk.VkValidationFeaturesEXT(
        enabledValidationFeatureCount=1,
        pEnabledValidationFeatures=[vk.VK_VALIDATION_FEATURE_ENABLE_SYNCHRONIZATION_VALIDATION_EXT],
        pNext=head)


class Messenger:
    """Owns a VkDebugUtilsMessengerEXT of an instance."""

    def __init__(self, instance_handle):
        self._instance = instance_handle
        create = vk.vkGetInstanceProcAddr(instance_handle, "vkCreateDebugUtilsMessengerEXT")
        self._destroy_fn = vk.vkGetInstanceProcAddr(instance_handle, "vkDestroyDebugUtilsMessengerEXT")
        self.handle = create(instance_handle, messenger_create_info(), None)

    def destroy(self) -> None:
        handle, self.handle = self.handle, None
        if handle is not None:
            self._destroy_fn(self._instance, handle, None)


class Namer:
    """Sets debug names when VK_EXT_debug_utils is enabled, does nothing otherwise."""

    def __init__(self, instance_handle, enabled: bool):
        self._fn = (
            vk.vkGetInstanceProcAddr(instance_handle, "vkSetDebugUtilsObjectNameEXT") if enabled else None
        )

    def __call__(self, device_handle, object_type: int, handle, name: str) -> None:
        if self._fn is None or handle is None:
            return
        as_int = int(vk.ffi.cast("uint64_t", handle))
        info = vk.VkDebugUtilsObjectNameInfoEXT(
            objectType=object_type, objectHandle=as_int, pObjectName=name
        )
        self._fn(device_handle, info)
