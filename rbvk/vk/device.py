"""The logical device: one graphics+compute queue, and the registry of its children."""
from __future__ import annotations

import contextlib
import logging
import os

import vulkan as vk

from .errors import RbvkError, call
from .instance import EXTENSION_FEATURES, Instance
from .selection import DeviceRecord, Requirements, Selection, select_device

log = logging.getLogger("rbvk.vk")


class Device:
    """A VkDevice on the selected physical device.

    Children (buffers, pipelines, ...) register on creation; `destroy()` waits for the
    GPU, then destroys the ones still alive in reverse creation order (a pipeline before
    its layout, a view before its image) and finally the device and instance.
    """

    def __init__(self, wanted: str | None = None, requirements: Requirements | None = None,
                 validation: bool | None = None, features: tuple[str, ...] = (),
                 instance_extensions: tuple[str, ...] = (), device_extensions: tuple[str, ...] = ()):
        """`instance_extensions`, `device_extensions`: what a window needs (a surface,
        VK_KHR_swapchain); a device lacking a device extension is an error."""
        self.instance = Instance(validation=validation, extensions=tuple(instance_extensions))
        self._children: dict[int, object] = {}  # insertion-ordered: creation order
        self._born = 0  # children registered so far
        try:
            wanted = wanted if wanted is not None else (os.environ.get("RBVK_DEVICE") or None)
            req = requirements or Requirements()
            self.records = self.instance.device_records()
            self.selection: Selection = select_device(self.records, req, wanted)
            self.record: DeviceRecord = self.selection.chosen
            self.physical = self.instance.physical_devices()[self.record.index]
            self.queue_family = self.record.queue_family
            # Enable the required features plus optional ones the device has and the
            # caller may use (tessellation only matters for displaced scenes).
            enabled = set(req.features) | {f for f in features if f in self.record.features}
            self.enabled_features = frozenset(enabled)
            core = [f for f in enabled if f not in EXTENSION_FEATURES]
            feats = vk.VkPhysicalDeviceFeatures(**{f: vk.VK_TRUE for f in core})
            missing = [e for e in device_extensions if e not in self.record.extensions]
            if missing:
                raise RbvkError(f"{self.record.name}: lacks the Vulkan device extensions {', '.join(missing)}")
            extensions, chain = list(device_extensions), None
            for feature in sorted(enabled - set(core)):
                extension, struct = EXTENSION_FEATURES[feature]
                extensions.append(extension)
                chain = getattr(vk, struct)(pNext=chain, **{feature: vk.VK_TRUE})
            queue = vk.VkDeviceQueueCreateInfo(
                queueFamilyIndex=self.queue_family, queueCount=1, pQueuePriorities=[1.0]
            )
            info = vk.VkDeviceCreateInfo(
                pNext=chain, queueCreateInfoCount=1, pQueueCreateInfos=[queue], pEnabledFeatures=feats,
                enabledExtensionCount=len(extensions), ppEnabledExtensionNames=extensions or None,
            )
            self.handle = call("vkCreateDevice", vk.vkCreateDevice, self.physical, info, None)
        except BaseException:
            self.instance.destroy()
            raise
        self.queue = vk.vkGetDeviceQueue(self.handle, self.queue_family, 0)
        self.memory_properties = vk.vkGetPhysicalDeviceMemoryProperties(self.physical)
        self.limits = self.record.limits
        log.info("device: %s (%s)", self.record.name, self.selection.why)

    # -- child registry ---------------------------------------------------------------
    def _register(self, child) -> None:
        self._children[id(child)] = child
        self._born += 1
        child._born = self._born  # creation order, for released_on_error

    def _unregister(self, child) -> None:
        self._children.pop(id(child), None)

    def live_children(self) -> list:
        return list(self._children.values())

    @contextlib.contextmanager
    def released_on_error(self):
        """On an exception out of the block, destroy (in reverse creation order) every
        child created inside it that is still alive, then re-raise: a constructor that
        failed half way (out of memory in its third buffer) leaves its first two
        registered, and a caller that retries with less (rbvk.bake.pipeline's sectors)
        must start from the memory that was free before."""
        mark = self._born
        try:
            yield
        except BaseException:
            self.wait_idle()
            for child in reversed([c for c in list(self._children.values()) if c._born > mark]):
                child.destroy()
            raise

    def set_name(self, object_type: int, handle, name: str) -> None:
        self.instance.namer(self.handle, object_type, handle, name)

    @property
    def has_tessellation(self) -> bool:
        return "tessellationShader" in self.enabled_features

    def wait_idle(self) -> None:
        if self.handle is not None:
            vk.vkDeviceWaitIdle(self.handle)

    def destroy(self) -> None:
        if self.handle is None:
            return
        self.wait_idle()
        leftovers = list(self._children.values())
        if leftovers:
            log.debug("device teardown destroys %d leftover objects", len(leftovers))
        for child in reversed(leftovers):
            child.destroy()
        handle, self.handle = self.handle, None
        vk.vkDestroyDevice(handle, None)
        self.instance.destroy()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
