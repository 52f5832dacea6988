"""Numpy ray casting for the renderer tests (float64, Moller-Trumbore, no culling)."""
from __future__ import annotations

import numpy as np


def first_hit(origins: np.ndarray, directions: np.ndarray, triangles: np.ndarray, t_min: float = 1e-7,
              t_max: np.ndarray | float = np.inf) -> np.ndarray:
    """(N,) distance along each ray (unit or not: in units of `directions`) to the
    nearest triangle hit in (t_min, t_max), inf where none."""
    o = np.asarray(origins, float)[:, None]
    d = np.asarray(directions, float)[:, None]
    a, b, c = (np.asarray(triangles, float)[None, :, k] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("nti,nti->nt", e1, p)
    ok = np.abs(det) > 1e-14
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = o - a
    u = np.einsum("nti,nti->nt", s, p) * inv
    q = np.cross(s, e1)
    v = np.einsum("nti,nti->nt", d, q) * inv
    t = np.einsum("nti,nti->nt", e2, q) * inv
    tmax = np.broadcast_to(np.asarray(t_max, float), (len(o),))[:, None]
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > t_min) & (t < tmax)
    return np.where(hit, t, np.inf).min(axis=1) if triangles.size else np.full(len(o), np.inf)


def pixel_rays(world_to_clip: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """(H*W, 3) origins (on the near plane) and unit directions through pixel centres of a
    Vulkan world-to-clip matrix (clip y down, depth 0..1)."""
    inv = np.linalg.inv(world_to_clip)
    x = (np.arange(width) + 0.5) / width * 2 - 1
    y = (np.arange(height) + 0.5) / height * 2 - 1
    xx, yy = np.meshgrid(x, y)

    def unproject(z):
        clip = np.stack([xx.ravel(), yy.ravel(), np.full(xx.size, z), np.ones(xx.size)])
        w = inv @ clip
        return (w[:3] / w[3]).T

    near, far = unproject(0.0), unproject(1.0)
    d = far - near
    return near, d / np.linalg.norm(d, axis=1, keepdims=True)
