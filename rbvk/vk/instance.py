"""The Vulkan instance: layers, the validation messenger, and device records."""
from __future__ import annotations

import os

import vulkan as vk

from . import debug
from .errors import VulkanUnavailable
from .selection import CPU, DISCRETE, INTEGRATED, OTHER, VIRTUAL, DeviceRecord

API_VERSION = vk.VK_MAKE_VERSION(1, 1, 0)

_TYPES = {
    vk.VK_PHYSICAL_DEVICE_TYPE_CPU: CPU,
    vk.VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: DISCRETE,
    vk.VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: INTEGRATED,
    vk.VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: VIRTUAL,
}

#: Features rbvk can use; records list which of them a device has.
FEATURES = (
    "fragmentStoresAndAtomics",
    "vertexPipelineStoresAndAtomics",
    "tessellationShader",
    "geometryShader",
    "shaderInt64",
    "fillModeNonSolid",
)

#: Limits that decide bundle sizes and tiling; `rbvk info` prints them.
LIMITS = (
    "maxStorageBufferRange",
    "maxFramebufferWidth",
    "maxFramebufferHeight",
    "maxImageDimension2D",
    "maxViewportDimensions",
    "maxComputeWorkGroupInvocations",
    "maxPushConstantsSize",
    "maxTessellationGenerationLevel",
    "timestampPeriod",
    "timestampComputeAndGraphics",
)


def validation_requested() -> bool:
    """RBVK_VALIDATION=1 turns the Khronos validation layer on (the test suite does)."""
    return os.environ.get("RBVK_VALIDATION", "0") not in ("", "0", "false", "no")


def sync_validation_requested() -> bool:
    """RBVK_VALIDATION=sync also turns on synchronization validation (hazards between
    submissions and barriers), which is off in the layer's defaults: it is several times
    slower, so it is opt-in."""
    return os.environ.get("RBVK_VALIDATION", "") == "sync"


def _version(v: int) -> tuple[int, int, int]:
    return (vk.VK_VERSION_MAJOR(v), vk.VK_VERSION_MINOR(v), vk.VK_VERSION_PATCH(v))


def _text(value) -> str:
    if isinstance(value, str):
        return value
    return vk.ffi.string(value).decode()


class Instance:
    """A VkInstance with optional validation. Owns the messenger; destroy() releases both."""

    def __init__(self, validation: bool | None = None, extensions: tuple[str, ...] = ()):
        self.validation = validation_requested() if validation is None else validation
        try:
            layer_props = vk.vkEnumerateInstanceLayerProperties()
            ext_props = vk.vkEnumerateInstanceExtensionProperties(None)
        except (OSError, vk.VkError) as exc:  # no loader: libvulkan1 missing
            raise VulkanUnavailable(f"cannot load the Vulkan loader (install libvulkan1): {exc}") from exc
        self.available_layers = {_text(p.layerName): _version(p.specVersion) for p in layer_props}
        available_ext = {_text(p.extensionName) for p in ext_props}
        layers = []
        if self.validation:
            if debug.VALIDATION_LAYER not in self.available_layers:
                raise VulkanUnavailable(
                    f"validation requested (RBVK_VALIDATION) but {debug.VALIDATION_LAYER} is not installed "
                    "(Debian package vulkan-validationlayers)"
                )
            layers.append(debug.VALIDATION_LAYER)
        exts = list(extensions)
        self.debug_utils = debug.DEBUG_UTILS in available_ext
        if self.debug_utils:
            exts.append(debug.DEBUG_UTILS)
        self.sync_validation = self.validation and sync_validation_requested()
        if self.sync_validation:
            exts.append(debug.require_validation_features())
        app = vk.VkApplicationInfo(
            pApplicationName="rbvk", applicationVersion=1, pEngineName="rbvk", engineVersion=1,
            apiVersion=API_VERSION,
        )
        info = vk.VkInstanceCreateInfo(
            pApplicationInfo=app,
            enabledLayerCount=len(layers), ppEnabledLayerNames=layers or None,
            enabledExtensionCount=len(exts), ppEnabledExtensionNames=exts or None,
            pNext=debug.instance_chain(self.validation and self.debug_utils, self.sync_validation),
        )
        try:
            self.handle = vk.vkCreateInstance(info, None)
        except vk.VkError as exc:
            raise VulkanUnavailable(f"vkCreateInstance failed: {type(exc).__name__}") from exc
        self.messenger = debug.Messenger(self.handle) if (self.validation and self.debug_utils) else None
        self.namer = debug.Namer(self.handle, self.debug_utils)
        self.loader_version = _version(vk.vkEnumerateInstanceVersion())

    def physical_devices(self) -> list:
        return list(vk.vkEnumeratePhysicalDevices(self.handle))

    def device_records(self) -> list[DeviceRecord]:
        return [self._record(i, pd) for i, pd in enumerate(self.physical_devices())]

    def _record(self, index: int, pd) -> DeviceRecord:
        props = vk.vkGetPhysicalDeviceProperties(pd)
        feats = vk.vkGetPhysicalDeviceFeatures(pd)
        limits = {name: getattr(props.limits, name) for name in LIMITS}
        dims = limits.pop("maxViewportDimensions")
        limits["maxViewportDimension"] = int(min(dims[0], dims[1]))
        subgroup = vk.VkPhysicalDeviceSubgroupProperties()
        maint3 = vk.VkPhysicalDeviceMaintenance3Properties(pNext=subgroup)
        props2 = vk.VkPhysicalDeviceProperties2(pNext=maint3)
        vk.vkGetPhysicalDeviceProperties2(pd, props2)
        limits["maxMemoryAllocationSize"] = int(maint3.maxMemoryAllocationSize)
        # whether compute shaders have subgroup arithmetic (the list walk's longest-list reduction)
        limits["computeSubgroupArithmetic"] = bool(
            subgroup.supportedStages & vk.VK_SHADER_STAGE_COMPUTE_BIT
            and subgroup.supportedOperations & vk.VK_SUBGROUP_FEATURE_ARITHMETIC_BIT)
        mem = vk.vkGetPhysicalDeviceMemoryProperties(pd)
        limits["deviceLocalHeapBytes"] = max(
            (int(mem.memoryHeaps[i].size) for i in range(mem.memoryHeapCount)
             if mem.memoryHeaps[i].flags & vk.VK_MEMORY_HEAP_DEVICE_LOCAL_BIT),
            default=0,
        )
        family = None
        want = vk.VK_QUEUE_GRAPHICS_BIT | vk.VK_QUEUE_COMPUTE_BIT
        for i, qf in enumerate(vk.vkGetPhysicalDeviceQueueFamilyProperties(pd)):
            if qf.queueFlags & want == want and qf.timestampValidBits > 0:
                family = i
                break
        ext = {_text(e.extensionName) for e in vk.vkEnumerateDeviceExtensionProperties(pd, None)}
        try:
            driver = _driver_name(pd)
        except Exception:  # older loaders without VK 1.2 driver properties
            driver = ""
        return DeviceRecord(
            index=index,
            name=_text(props.deviceName),
            device_type=_TYPES.get(props.deviceType, OTHER),
            api_version=_version(props.apiVersion),
            driver=driver,
            vendor_id=props.vendorID,
            features=frozenset({f for f in FEATURES if getattr(feats, f)} | _extension_features(pd, ext)),
            limits=limits,
            queue_family=family,
            extensions=frozenset(ext),
        )

    def destroy(self) -> None:
        if self.messenger is not None:
            self.messenger.destroy()
            self.messenger = None
        handle, self.handle = self.handle, None
        if handle is not None:
            vk.vkDestroyInstance(handle, None)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()


#: Extension features rbvk can use: feature name -> (extension, feature struct factory).
EXTENSION_FEATURES = {
    # Radiance exchange accumulates light into texels with float atomics.
    "shaderBufferFloat32AtomicAdd": ("VK_EXT_shader_atomic_float", "VkPhysicalDeviceShaderAtomicFloatFeaturesEXT"),
}


def _extension_features(pd, extensions: set[str]) -> set[str]:
    found = set()
    for feature, (extension, struct) in EXTENSION_FEATURES.items():
        if extension not in extensions:
            continue
        query = getattr(vk, struct)()
        vk.vkGetPhysicalDeviceFeatures2(pd, vk.VkPhysicalDeviceFeatures2(pNext=query))
        if getattr(query, feature):
            found.add(feature)
    return found


def _driver_name(pd) -> str:
    drv = vk.VkPhysicalDeviceDriverProperties()
    props2 = vk.VkPhysicalDeviceProperties2(pNext=drv)
    vk.vkGetPhysicalDeviceProperties2(pd, props2)
    return _text(drv.driverName)
