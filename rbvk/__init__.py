"""rbvk: global illumination for USD scenes by ray-bundle tracing on raw Vulkan."""

__version__ = "0.1.0"
