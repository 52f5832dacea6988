"""What a ray-bundle sees: an image of each pixel's first surface (`rbvk bundle --view`).

For the point splats of imperfect ray-bundle tracing (rbvk/passes/bundle_splat.py) this
is the seed's "direct visualization of the point splats": the discs' overlap, their
bleed past edges and the holes, where a pixel's first node is a farther surface or none.
"""
from __future__ import annotations

import numpy as np

from ..layouts import CONSTANTS

NODE_NONE, PRIM_MASK = CONSTANTS["NODE_NONE"], CONSTANTS["PRIM_MASK"]


def first_hit_view(tile, triangles: np.ndarray) -> np.ndarray:
    """(h, w, 4) float32 image of a walked tile (BundleTile): grey |n.d| of the first
    surface each pixel's ray meets (row y along the bundle's v axis, column x along u),
    tinted by a hash of its triangle id so neighbouring triangles' splats are told apart;
    alpha 1 where the ray meets anything."""
    heads, nodes = tile.read()
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
    hit = heads != NODE_NONE
    prim = (nodes["prim_facing"][heads[hit]] & PRIM_MASK).astype(np.int64)
    shade = np.abs(n[prim] @ tile.frame.direction)
    tint = 0.6 + 0.4 * ((prim[:, None] * np.array([0x9E3779B1, 0x85EBCA77, 0xC2B2AE3D])) % 1021) / 1020.0
    out = np.zeros(heads.shape + (4,), np.float32)
    out[hit, :3] = shade[:, None] * tint
    out[hit, 3] = 1.0
    return out
