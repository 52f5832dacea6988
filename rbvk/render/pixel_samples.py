"""Sub-pixel sample positions of `rbvk render --samples` (rbvk.render.offline), and the
projection shift that puts a pixel's raster sample on one. Free of Vulkan, so the CLI
can name the default in its help without loading a driver.

Pixel-square convention (Vulkan's framebuffer, which usd_io.camera's world-to-clip
follows: NDC -1 .. 1 maps to 0 .. W and 0 .. H, y down): pixel (i, j) is the square
[i, i + 1] x [j, j + 1], its raster sample at the centre (i + 0.5, j + 0.5).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..vk.errors import RbvkError

# A pixel: one in each cell of an 8 x 8 grid. 16 left 1/16-pixel steps at edges, and the
# outline of a bright quad in a dark scene held 90 % of luxtest rect.usda's error.
DEFAULT_SAMPLES = 64
# The most `--samples` takes: each sample is one full raster pass, so 4096 (a 64 x 64 grid,
# edges in 1/64-pixel steps) is already 64 times the default's time; a billion would
# run for days (found by the fuzz corpus: `--samples 1000000000` never ended).
MAX_SAMPLES = 4096


def sample_grid(samples: int) -> tuple[int, int]:
    """(columns, rows) of the sample grid: sqrt(N) x sqrt(N) for a perfect square N, else
    the factor pair of N closest to square with the columns the larger (a prime N is one
    row: stratified across x only)."""
    if samples < 1:
        raise RbvkError(f"samples: {samples}: must be at least 1")
    rows = max(d for d in range(1, math.isqrt(samples) + 1) if samples % d == 0)
    return samples // rows, rows


def pixel_samples(samples: int) -> np.ndarray:
    """(samples, 2) sub-pixel positions (x right, y down) in the pixel square [0, 1)^2:
    correlated multi-jittered sampling (Kensler 2013) without its jitter. Sample (cx, cy)
    of the `sample_grid` sits in its cell at (px[cy] + 1/2) / rows across and
    (py[cx] + 1/2) / cols down, px and py permutations; so the N x-positions all differ
    (and the N y-positions), 1/N apart, and an edge along a pixel row or column is
    resolved to 1/N of a pixel, where a grid of cell centres resolves it to 1/columns (a
    4 x 4 grid put an edge at 0.18 of a pixel at 0.25: 7 % of the contrast across every
    such edge). Of a fixed set of candidate permutations the one with the least RMS
    coverage error over random straight edges is kept (`edge_error`: for 16 samples
    0.034 of a pixel, the grid's 0.033, a Hammersley net's 0.042). The mean position is
    the pixel centre. No per-pixel jitter: the offsets are a projection shift shared by
    every pixel."""
    cols, rows = sample_grid(samples)
    return _multi_jittered(cols, rows).copy()


CANDIDATES = 256  # permutation pairs tried for a pattern
TEST_EDGES = 1024  # random straight edges each candidate is scored on


def random_edges(count: int, seed: int = 7):
    """Straight edges through or near the pixel square: unit normals (count, 2) and
    offsets (count,) from the pixel centre; the covered side is n . (p - c) > offset."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0.0, 2.0 * np.pi, count)
    return np.stack([np.cos(angle), np.sin(angle)], axis=1), rng.uniform(-0.7, 0.7, count)


def edge_coverage(normals: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(count,) covered fraction of the pixel square beyond each edge, by a 128 x 128
    midpoint grid (error below 1e-4 of a pixel)."""
    g = (np.arange(128) + 0.5) / 128
    grid = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2) - 0.5
    return (grid @ normals.T > offsets).mean(axis=0)


def edge_error(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, exact=None) -> float:
    """RMS error of the covered fraction the samples `points` (n, 2) give, over the edges
    (normals, offsets) that cut the pixel (`exact`: their `edge_coverage`)."""
    exact = edge_coverage(normals, offsets) if exact is None else exact
    est = ((points - 0.5) @ normals.T > offsets).mean(axis=0)
    cut = (exact > 0.01) & (exact < 0.99)
    return float(np.sqrt(np.mean((est - exact)[cut] ** 2)))


@functools.lru_cache(maxsize=16)
def _multi_jittered(cols: int, rows: int) -> np.ndarray:
    n = cols * rows
    if n == 1:  # the pixel centre, the only candidate (and no edges to score it on: 0.25 s)
        return np.array([[0.5, 0.5]])
    cy, cx = np.divmod(np.arange(n), cols)
    rng = np.random.default_rng(0x5EED + n)  # fixed: every render uses the same pattern
    normals, offsets = random_edges(TEST_EDGES)
    exact = edge_coverage(normals, offsets)
    best, best_error = None, np.inf
    for _ in range(CANDIDATES if n > 1 else 1):
        px, py = rng.permutation(rows), rng.permutation(cols)
        points = np.stack([(cx + (px[cy] + 0.5) / rows) / cols, (cy + (py[cx] + 0.5) / cols) / rows], axis=1)
        error = edge_error(points, normals, offsets, exact)
        if error < best_error:
            best, best_error = points, error
    return best


def shifted_projection(world_to_clip: np.ndarray, offset, width: int, height: int) -> np.ndarray:
    """The world-to-clip matrix whose pixel-centre raster sample sees the point at
    sub-pixel `offset` (pixel-square coordinates, centre (0.5, 0.5)): clip x, y moved by
    (0.5 - offset) pixels times w (the perspective divide then moves NDC by it)."""
    shift = 2.0 * (0.5 - np.asarray(offset, np.float64)) / [width, height]
    out = np.array(world_to_clip, np.float64)
    out[:2] += shift[:, None] * out[3]
    return out
