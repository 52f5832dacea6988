"""How many eye-path bounces the dynamic renderer carries by default: from the scene's albedo.

The model is the furnace: in a closed scene of uniform albedo a, the j-th reflection of
the light carries a^j of the emitted energy, so the image (reflections 1, 2, ...) sums to
a / (1 - a) and the light of reflections past K + 1 (direct light is the first, the K
indirect bounces the next K) to a^(K + 2) / (1 - a): the fraction left out is a^(K + 1).
K is the least with a^(K + 1) below `LEFT_OUT`, a the area-weighted mean albedo of the
scene's triangles (the mean over R, G, B: energy, not a channel). An open scene loses
light through its openings, so its bounces fall faster than a^j and the rule errs on the
side of more bounces; it is capped at `MAX_BOUNCES` (each costs a walk through the kept
bundles and a direct-light lookup at the new vertices), and the fraction the cap leaves
out is then stated, not hidden.
"""
from __future__ import annotations

import math

import numpy as np

#: The fraction of the light the default bounce count may leave out.
LEFT_OUT = 0.01
#: The most bounces the default picks (the window's B key and --eye-bounces go up to 16).
MAX_BOUNCES = 8


def mean_albedo(triangles: np.ndarray, albedo: np.ndarray) -> float:
    """Area-weighted mean over (T, 3, 3) triangles of their (T, 3) RGB albedo, averaged over R, G, B."""
    t = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    if len(t) == 0 or area.sum() <= 0.0:
        return 0.0
    rgb = (area[:, None] * np.clip(np.asarray(albedo, np.float64), 0.0, 1.0)).sum(axis=0) / area.sum()
    return float(rgb.mean())


def default_bounces(triangles: np.ndarray, albedo: np.ndarray) -> tuple[int, str]:
    """(K, the reason in words) for the scene's triangles and albedo (module docstring)."""
    a = mean_albedo(triangles, albedo)
    # the least K >= 1 with a^(K + 1) < LEFT_OUT
    if a <= 0.0:
        needed = 1
    elif a >= 1.0:  # a white furnace never converges: every cap leaves light out
        needed = MAX_BOUNCES + 1
    else:
        needed = max(1, math.floor(math.log(LEFT_OUT) / math.log(a)))
    k = min(needed, MAX_BOUNCES)
    why = (f"area-weighted mean albedo a = {a:.3f}: bounces past {k} carry a^{k + 1} = {a ** (k + 1):.2%} of the "
           f"light (furnace model)")
    if needed > k:
        why += f" (under {LEFT_OUT:.0%} needs more: capped at {MAX_BOUNCES})"
    return k, why
