"""Where compiled SPIR-V lives: inside the package, so a wheel needs no glslang."""
from __future__ import annotations

from pathlib import Path

from .vk.errors import RbvkError

SPV_DIR = Path(__file__).parent / "spv"


def spv_path(name: str) -> Path:
    """`name` is the source path relative to glsl/, e.g. "passes/bundle.vert"."""
    return SPV_DIR / (name + ".spv")


def load_spv(name: str) -> bytes:
    path = spv_path(name)
    if not path.exists():
        raise RbvkError(f"compiled shader {path} is missing: run `python build_shaders.py`")
    return path.read_bytes()
