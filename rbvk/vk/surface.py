"""A VkSurfaceKHR of a GLFW window (an X11 surface under X), owned by the device's
instance: registered with the device so its teardown destroys it before the instance."""
from __future__ import annotations

import vulkan as vk

from .errors import RbvkError
from .resource import Resource


def instance_function(instance_handle, name: str):
    return vk.vkGetInstanceProcAddr(instance_handle, name)


class Surface(Resource):
    def __init__(self, device, window, name: str = "window/surface"):
        import glfw

        super().__init__(device, name)
        self.instance = device.instance.handle
        out = vk.ffi.new("VkSurfaceKHR*")
        result = glfw.create_window_surface(self.instance, window, None, out)
        if result != vk.VK_SUCCESS:
            raise RbvkError(f"glfwCreateWindowSurface failed (VkResult {result})")
        self.handle = out[0]
        supported = instance_function(self.instance, "vkGetPhysicalDeviceSurfaceSupportKHR")(
            device.physical, device.queue_family, self.handle)
        if not supported:
            self.destroy()
            raise RbvkError(f"{device.record.name}: queue family {device.queue_family} cannot present to the window")
        self.physical = device.physical

    def capabilities(self):
        return instance_function(self.instance, "vkGetPhysicalDeviceSurfaceCapabilitiesKHR")(self.physical,
                                                                                             self.handle)

    def formats(self) -> list:
        return list(instance_function(self.instance, "vkGetPhysicalDeviceSurfaceFormatsKHR")(self.physical,
                                                                                            self.handle))

    def present_modes(self) -> list[int]:
        return list(instance_function(self.instance, "vkGetPhysicalDeviceSurfacePresentModesKHR")(self.physical,
                                                                                                 self.handle))

    def _release(self, handle) -> None:
        instance_function(self.instance, "vkDestroySurfaceKHR")(self.instance, handle, None)
