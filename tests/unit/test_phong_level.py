"""The Phong rule of the tessellation level (rbvk.bundle.tessellation.phong_level): at the
level it picks, the flat micro-triangles of a Phong patch stay within the pixel of the
curved surface, on random triangles with random corner normals (numpy, no GPU)."""
from __future__ import annotations

import numpy as np

from rbvk.bundle.tessellation import grid_barycentrics, phong_deviation, phong_level, phong_tessellate


def _interpolation_error(p, n, alpha, level) -> float:
    """Largest distance between the Phong patch and its level^2 flat micro-triangles,
    sampled inside every micro-triangle."""
    bary, tris = grid_barycentrics(level)
    corners = phong_tessellate(np.repeat(p, len(bary), 0), np.repeat(n, len(bary), 0), bary, alpha)
    inside = np.array([[a, b, 1 - a - b] for a in np.linspace(0, 1, 7) for b in np.linspace(0, 1, 7) if a + b <= 1])
    b = np.einsum("si,tij->tsj", inside, bary[tris]).reshape(-1, 3)
    exact = phong_tessellate(np.repeat(p, len(b), 0), np.repeat(n, len(b), 0), b, alpha)
    flat = np.einsum("si,tij->tsj", inside, corners[tris]).reshape(-1, 3)
    return float(np.linalg.norm(exact - flat, axis=1).max())


def test_micro_triangles_stay_within_a_pixel_at_the_chosen_level():
    rng = np.random.default_rng(7)
    ratios = []
    for _ in range(60):
        p = rng.normal(size=(1, 3, 3))
        face = np.cross(p[0, 1] - p[0, 0], p[0, 2] - p[0, 0])
        n = face / np.linalg.norm(face) + 0.6 * rng.normal(size=(3, 3))
        n = (n / np.linalg.norm(n, axis=1, keepdims=True))[None]
        deviation = phong_deviation(p, n, np.array([0.75]))
        for pixel in (deviation / 3, deviation / 20, deviation / 70):
            level = int(phong_level(deviation, pixel, 64))
            ratios.append(_interpolation_error(p, n, 0.75, level) / pixel)
            if level > 1:  # the level below would not do (unless the patch is flat)
                assert _interpolation_error(p, n, 0.75, level - 1) > 0.5 * pixel
    assert max(ratios) <= 1.05, max(ratios)


def test_a_flat_patch_needs_no_tessellation():
    p = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    n = np.broadcast_to([0.0, 0.0, 1.0], p.shape)
    assert phong_deviation(p, n, np.array([0.75])) == 0.0
    assert phong_level(0.0, 1e-3, 64) == 1.0
