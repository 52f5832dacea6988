"""Numpy reference of imperfect ray-bundle tracing: which bundle pixels each point's disc
covers, and the fragment each gets, computed independently of the GPU code.

A point p (centre-relative), on a triangle of unit normal n and plane offset w = n.a,
stands for the disc of radius r around p in that plane. Pixel (x, y) of a bundle along d
(basis u, v from the frame convention, image plane [-R, R]^2 shifted by `jitter`) is the
ray through (x + 0.5) 2R/res - R + jitter along u and v; it is covered when it meets the
plane within r of p (the ray-disc test), at most SPLAT_MAX_REACH pixels from the pixel
holding p's projection; its fragment has the depth where the ray meets the plane, the
triangle id and facing = n.d < 0. `margin` is (q - r^2) / r^2 for the squared distance
q from p: the GPU decides in float32, so a fragment with |margin| <= AMBIGUOUS may go
either way; the reference returns those just outside the disc too (margin > 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbvk.bundle.frame import basis_for_direction
from rbvk.layouts import CONSTANTS

REACH = CONSTANTS["SPLAT_MAX_REACH"]
AMBIGUOUS = 1e-4  # float32 round-off of q and r^2 is a few 1e-7 relative; 1e-4 is far beyond it


def planes(local_triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(T, 3) unit normals of the winding and (T,) offsets, float64."""
    t = np.asarray(local_triangles, np.float64)
    n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.einsum("ij,ij->i", n, t[:, 0])


@dataclass
class SplatFragments:
    x: np.ndarray
    y: np.ndarray
    prim: np.ndarray
    depth: np.ndarray
    facing: np.ndarray
    margin: np.ndarray


def splat_reference(local_triangles, positions, prims, radius: float, direction, plane_radius: float,
                    resolution: int, depth_radius: float, jitter=(0.0, 0.0)) -> SplatFragments:
    """Every (point, covered pixel) fragment, duplicates included, and those within
    AMBIGUOUS outside a disc's rim (margin > 0)."""
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    u, v = basis_for_direction(d)
    f32 = lambda a: np.asarray(a, np.float32).astype(np.float64)  # what the GPU is given
    u, v, d = f32(u), f32(v), f32(d)
    n, w = planes(local_triangles)
    n, w = f32(n), f32(w)
    p = f32(positions)
    prims = np.asarray(prims, np.int64)
    big_r, res = float(np.float32(plane_radius)), int(resolution)
    ps = 2.0 * big_r / res
    jit = f32(np.asarray(jitter) * ps)
    nu, nv, nd = n[prims] @ u, n[prims] @ v, n[prims] @ d
    a, b = p @ u, p @ v
    keep = np.abs(nd) >= 1e-6
    cx = np.floor((a - jit[0] + big_r) / ps)
    cy = np.floor((b - jit[1] + big_r) / ps)
    off = np.arange(-REACH, REACH + 1)
    ox, oy = np.meshgrid(off, off)
    x = (cx[:, None] + ox.ravel()[None]).astype(np.int64)
    y = (cy[:, None] + oy.ravel()[None]).astype(np.int64)
    sx, sy = (x + 0.5) * ps - big_r + jit[0], (y + 0.5) * ps - big_r + jit[1]
    du, dv = sx - a[:, None], sy - b[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        dl = -(du * nu[:, None] + dv * nv[:, None]) / nd[:, None]
    q = du ** 2 + dv ** 2 + dl ** 2
    r2 = float(np.float32(radius)) ** 2
    inside = (q <= r2 * (1 + AMBIGUOUS)) & keep[:, None] & (x >= 0) & (y >= 0) & (x < res) & (y < res)
    i, k = np.nonzero(inside)
    prim = prims[i]
    depth = np.clip((w[prim] - sx[i, k] * nu[i] - sy[i, k] * nv[i]) / nd[i], -depth_radius, depth_radius)
    return SplatFragments(x[i, k], y[i, k], prim, depth, nd[i] < 0.0, (q[i, k] - r2) / r2)
