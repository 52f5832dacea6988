"""Sub-pixel sample positions of `rbvk render --samples` (rbvk.render.offline), and the
projection shift that puts a pixel's raster sample on one. Free of Vulkan, so the CLI
can name the default in its help without loading a driver.

Pixel-square convention (Vulkan's framebuffer, which usd_io.camera's world-to-clip
follows: NDC -1 .. 1 maps to 0 .. W and 0 .. H, y down): pixel (i, j) is the square
[i, i + 1] x [j, j + 1], its raster sample at the centre (i + 0.5, j + 0.5).
"""
from __future__ import annotations

import math

import numpy as np

from ..vk.errors import RbvkError

DEFAULT_SAMPLES = 16  # a pixel: a 4 x 4 grid


def sample_grid(samples: int) -> tuple[int, int]:
    """(columns, rows) of the sample grid: sqrt(N) x sqrt(N) for a perfect square N, else
    the factor pair of N closest to square with the columns the larger (a prime N is one
    row: stratified across x only)."""
    if samples < 1:
        raise RbvkError(f"samples: {samples}: must be at least 1")
    rows = max(d for d in range(1, math.isqrt(samples) + 1) if samples % d == 0)
    return samples // rows, rows


def pixel_samples(samples: int) -> np.ndarray:
    """(samples, 2) sub-pixel positions (x right, y down) in the pixel square [0, 1)^2,
    centre (0.5, 0.5): the centres of the cells of `sample_grid`, row by row. The cells
    tile the pixel, so each sample's texture footprint (its cell) does too; the pattern is
    symmetric about the pixel centre, and one sample is the centre itself. No jitter:
    the offsets are a projection shift shared by every pixel, so a jitter would not
    decorrelate pixels, only break the exact tiling."""
    cols, rows = sample_grid(samples)
    y, x = np.divmod(np.arange(samples), cols)
    return np.stack([(x + 0.5) / cols, (y + 0.5) / rows], axis=1)


def shifted_projection(world_to_clip: np.ndarray, offset, width: int, height: int) -> np.ndarray:
    """The world-to-clip matrix whose pixel-centre raster sample sees the point at
    sub-pixel `offset` (pixel-square coordinates, centre (0.5, 0.5)): clip x, y moved by
    (0.5 - offset) pixels times w (the perspective divide then moves NDC by it)."""
    shift = 2.0 * (0.5 - np.asarray(offset, np.float64)) / [width, height]
    out = np.array(world_to_clip, np.float64)
    out[:2] += shift[:, None] * out[3]
    return out
