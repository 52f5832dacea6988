"""Display transforms: linear radiance to display values, mirrored by glsl/include/tonemap.glsl.

`clamp` is Blender's "Standard" view (values above 1 clip); `aces` is the ACES filmic
curve as fitted by Narkowicz (2015), which rolls highlights off the way Unity's and
Unreal's default tone mappers do. Both are followed by the sRGB transfer function.
"""
from __future__ import annotations

import numpy as np

TONEMAPS = ("clamp", "aces")


def tonemap(linear: np.ndarray, operator: str = "clamp") -> np.ndarray:
    """Display-referred linear values in [0, 1]."""
    if operator == "clamp":
        return np.clip(linear, 0.0, 1.0)
    if operator == "aces":
        x = 0.6 * np.maximum(linear, 0.0)
        return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)
    raise ValueError(f"tone map {operator!r}: expected one of {TONEMAPS}")


def srgb_encode(display: np.ndarray) -> np.ndarray:
    c = np.clip(display, 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
