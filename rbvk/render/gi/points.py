"""Scene points for imperfect shadow maps: uniform over the surface area."""
from __future__ import annotations

import numpy as np


def sample_surface_points(triangles: np.ndarray, count: int, rng: np.random.Generator,
                          return_triangles: bool = False):
    """(count, 3) points, each triangle chosen in proportion to its area, uniform within
    it (the square-root barycentric map); none for a scene without area.
    `return_triangles` also returns each point's triangle index."""
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    if not len(tris) or area.sum() <= 0.0:
        return (np.zeros((0, 3)), np.zeros(0, np.int64)) if return_triangles else np.zeros((0, 3))
    cdf = np.cumsum(area)
    which = np.minimum(np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right"), len(tris) - 1)
    r1, r2 = np.sqrt(rng.random(count)), rng.random(count)
    a, b, c = tris[which, 0], tris[which, 1], tris[which, 2]
    points = (1.0 - r1)[:, None] * a + (r1 * (1.0 - r2))[:, None] * b + (r1 * r2)[:, None] * c
    return (points, which) if return_triangles else points


def triangle_normals(triangles: np.ndarray) -> np.ndarray:
    """(T, 3) unit normals (zero for degenerate triangles)."""
    tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)
