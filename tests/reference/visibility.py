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


def area_light_irradiance(points, normals, samples, sample_normals, weights, count, triangles):
    """Irradiance (n, 3) at `points` (n, 3) with unit `normals` from light samples (m, 3)
    with emitting normals (m, 3; zero rows emit all ways) and per-sample weights (m, 3)
    (radiance times the light's area), over `count` samples: sum of w cos_x cos_y / d^2
    over the samples the segment to which crosses no triangle; and each point's visible
    fraction (n,) of the samples in front of both (the explicit sampling of
    rbvk.passes.area_light with exact visibility)."""
    samples, sample_normals = np.asarray(samples, float), np.asarray(sample_normals, float)
    has = np.linalg.norm(sample_normals, axis=1) > 0
    e, seen = np.zeros((len(points), 3)), np.zeros(len(points))
    for i, (x, n) in enumerate(zip(np.asarray(points, float), np.asarray(normals, float))):
        rel = x - samples
        d2 = np.einsum("ij,ij->i", rel, rel)
        w = rel / np.sqrt(d2)[:, None]
        cos_x = -w @ n
        cos_y = np.where(has, np.einsum("ij,ij->i", sample_normals, w), 1.0)
        ok = (cos_x > 0) & (cos_y > 0)
        vis = np.zeros(len(samples), bool)
        if ok.any():
            vis[ok] = ~segments_blocked(samples[ok], np.broadcast_to(x, (int(ok.sum()), 3)), triangles, eps=1e-7)
        e[i] = (np.where(vis, cos_x * cos_y / d2, 0.0)[:, None] * weights).sum(0) / count
        seen[i] = vis[ok].mean() if ok.any() else 0.0
    return e, seen
