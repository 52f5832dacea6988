"""USD scene input for rbvk (installed as ``rbvk.usd_io``).

This folder is mapped into the rbvk namespace by setuptools ``package-dir``; code under
``rbvk/`` never imports it, it imports ``rbvk``.
"""
from __future__ import annotations

from .mesh import SceneError, SceneTriangles, load_triangles

__all__ = ["SceneError", "SceneTriangles", "load_triangles"]
