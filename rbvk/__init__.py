"""rbvk: global illumination for USD scenes by ray-bundle tracing on raw Vulkan."""

__version__ = "0.1.0"


# rbvk.bake and rbvk.render are the Python API's two calls (rbvk/api.py) and the packages of
# the same names: each package's module is callable (rbvk/_callable.py).
from . import bake, render  # noqa: E402,F401

__all__ = ["__version__", "bake", "render"]
