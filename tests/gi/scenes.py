"""Small analytic scenes of the GI pass tests (centre-relative metres, Y up)."""
from __future__ import annotations

import numpy as np


def quad(center, half_u, half_v) -> np.ndarray:
    """Two triangles (2, 3, 3) of the parallelogram center +- half_u +- half_v."""
    c, u, v = (np.asarray(a, np.float64) for a in (center, half_u, half_v))
    a, b, cc, d = c - u - v, c + u - v, c + u + v, c - u + v
    return np.array([[a, b, cc], [a, cc, d]])


def floor(half: float = 1.0, y: float = 0.0) -> np.ndarray:
    """The square |x|, |z| <= half at height y."""
    return quad([0.0, y, 0.0], [half, 0.0, 0.0], [0.0, 0.0, half])
