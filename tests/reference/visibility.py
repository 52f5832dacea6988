"""Numpy ray casting of point-to-point visibility (the reference of the ISM tests)."""
from __future__ import annotations

import numpy as np


def segments_blocked(a: np.ndarray, b: np.ndarray, triangles: np.ndarray, eps: float = 1e-4) -> np.ndarray:
    """(n,) True where the open segment a -> b (its ends shortened by eps, relative)
    crosses any of the triangles (T, 3, 3): Moller-Trumbore, float64, chunked."""
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    out = np.zeros(len(a), bool)
    for start in range(0, len(a), 4096):
        o = a[start:start + 4096, None, :]
        d = b[start:start + 4096, None, :] - o
        p = np.cross(d, e2)
        det = np.einsum("ntk,tk->nt", p, e1)
        ok = np.abs(det) > 1e-12
        inv = np.divide(1.0, det, out=np.zeros_like(det), where=ok)
        s = o - v0
        u = np.einsum("ntk,ntk->nt", s, p) * inv
        q = np.cross(s, e1)
        v = np.einsum("ntk,ntk->nt", d, q) * inv
        t = np.einsum("tk,ntk->nt", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > eps) & (t < 1 - eps)
        out[start:start + 4096] = hit.any(axis=1)
    return out
