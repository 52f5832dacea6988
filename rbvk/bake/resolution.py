"""The light map's resolution error: what a bilinear lookup between texel centres misses
where the light varies within a few texels (the hot spot of a small light near a wall,
a penumbra), which no number of directions removes.

Between two texel centres a bilinear lookup is linear; where the irradiance E has
curvature E'' the lookup misses by E'' h^2 t (1 - t) / 2 at the fraction t of the way,
whose mean square over t is (E'' h^2)^2 / 120. The texels' second differences
D = E[i + 1] - 2 E[i] + E[i - 1] estimate E'' h^2, so the lookup's mean square error
near texel i is (D_u^2 + D_v^2) / 120, rows and columns of the chart alike. The texels'
own noise inflates D^2 by var(E[i + 1]) + 4 var(E[i]) + var(E[i - 1]), which is taken
off (that part is the noise estimate's). Weighted and normalised as
rbvk.bake.solver.lookup_error (reflected radiance albedo / pi E, texel areas, over the
mean outgoing radiance of the non-emitters), so the two add in quadrature. It grows as
h^2: halving the texel size quarters it. At a chart's border the gutter continues the
border texels linearly (rbvk.bake.textures.dilate), so a lookup beyond the outer texel
centre misses by the curvature too (`border_error`); had the gutter held the border's
value, that would be a first-order error over a strip half a texel wide.
"""
from __future__ import annotations

import numpy as np


def second_difference_error(irradiance: np.ndarray, variance: np.ndarray, known: np.ndarray) -> np.ndarray:
    """(H, W, 3) mean square lookup error near each texel: `curvature_error` inside the
    charts plus `border_error` at their borders."""
    return curvature_error(irradiance, variance, known) + border_error(irradiance, variance, known)


def curvature_error(irradiance: np.ndarray, variance: np.ndarray, known: np.ndarray) -> np.ndarray:
    """(H, W, 3) mean square lookup error near each texel from the second differences of
    `irradiance` (H, W, 3) across the texels where `known` (H, W) holds on both sides,
    less what the texels' noise `variance` (H, W, 3) of their values adds (so a single
    texel's value may be negative; their sum over many is not, on average). A bilinear
    lookup's error in a cell is e_u(t) + e_v(s), so the two axes' terms add, with their
    cross term 2 E[e_u] E[e_v] = D_u D_v / 72."""
    h, w = known.shape
    d = np.zeros((2,) + irradiance.shape)
    noise = np.zeros((2,) + irradiance.shape)
    both = np.zeros((2, h, w), bool)
    for axis in (0, 1):
        lo, mid, hi = ([slice(None)] * 2 for _ in range(3))
        lo[axis], mid[axis], hi[axis] = slice(None, -2), slice(1, -1), slice(2, None)
        lo, mid, hi = tuple(lo), tuple(mid), tuple(hi)
        both[axis][mid] = known[lo] & known[mid] & known[hi]
        d[axis][mid] = irradiance[hi] - 2 * irradiance[mid] + irradiance[lo]
        noise[axis][mid] = variance[hi] + 4 * variance[mid] + variance[lo]
    square = np.where(both[..., None], d * d - noise, 0.0).sum(axis=0) / 120  # unbiased: may dip below 0
    cross = np.where((both[0] & both[1])[..., None], d[0] * d[1] - 4 * variance, 0.0) / 72
    return square + cross


def border_error(irradiance: np.ndarray, variance: np.ndarray, known: np.ndarray) -> np.ndarray:
    """(H, W, 3) mean square lookup error over chart-border texels. The gutter continues
    the border linearly, 2 E[border] - E[inside] (rbvk.bake.textures.dilate,
    extrapolate=True), so beyond the last texel centre a lookup at x texels out misses
    E'' x (x + 1) / 2 (the backward difference's slope is E' - E'' / 2), whose mean
    square over the outer half texel is 0.0396 E''^2, plus the curvature term of the
    inner half, (E'')^2 / 120, both over half the texel's area. E'' from the one-sided
    second difference E[border] - 2 E[inside] + E[inside + 1] (its noise taken off);
    border texels without two texels inside them, and the atlas's own edges (charts keep
    a gutter from them), count nothing."""
    from .textures import STEPS, neighbour

    out = np.zeros(irradiance.shape)
    for dy, dx in STEPS:  # the outward direction
        inner, inner2 = neighbour(irradiance, -dy, -dx), neighbour(irradiance, -2 * dy, -2 * dx)
        border = known & ~neighbour(known, dy, dx, True) & neighbour(known, -dy, -dx, False) \
            & neighbour(known, -2 * dy, -2 * dx, False)
        d = irradiance - 2 * inner + inner2
        noise = variance + 4 * neighbour(variance, -dy, -dx) + neighbour(variance, -2 * dy, -2 * dx)
        out += np.where(border[..., None], d * d - noise, 0.0) * BORDER_SHARE
    return out


# mean square lookup error over a border texel per (E'')^2: the outer half's extrapolation,
# 2 * integral_0^1/2 (x (x + 1) / 2)^2 dx = 0.0396, and the inner half's 1 / 120, each on half the area
BORDER_SHARE = 0.5 * (2 * (0.5 ** 5 / 5 + 2 * 0.5 ** 4 / 4 + 0.5 ** 3 / 3) / 4 + 1 / 120)


def resolution_error(irradiance: np.ndarray, variance: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
                     weight: np.ndarray, solved: np.ndarray, total: np.ndarray | None = None) -> float:
    """RMS lookup error of the reflected radiance from the map's resolution, over the mean
    outgoing radiance of the non-emitting texels (rbvk.bake.solver.lookup_error's scale);
    of one part of the light, `irradiance`, when `total` (the whole) gives the scale."""
    from .solver import mean_outgoing, reflecting

    whole = irradiance if total is None else total
    albedo = reflecting(albedo, whole, solved)
    mean = mean_outgoing(whole, albedo, emission, weight, solved)
    if mean <= 0:
        return 0.0
    return float(np.sqrt(max(resolution_square(irradiance, variance, albedo, weight, solved), 0.0)) / mean)


def resolution_square(irradiance: np.ndarray, variance: np.ndarray, albedo: np.ndarray, weight: np.ndarray,
                      solved: np.ndarray) -> float:
    """The weighted mean square lookup error of the reflected radiance albedo / pi E
    from the map's resolution (per channel, averaged over rgb), unnormalised."""
    square = second_difference_error(irradiance, variance, solved) * (albedo / np.pi) ** 2
    w = np.where(solved, weight, 0.0)
    return float((w[..., None] * square).sum() / (3 * w.sum())) if w.sum() > 0 else 0.0


def chains_variance(estimates: np.ndarray) -> np.ndarray:
    """(H, W, 3) variance of the mean of K independent estimates (K, H, W, 3)."""
    k = len(estimates)
    return ((estimates - estimates.mean(axis=0)) ** 2).sum(axis=0) / (k * (k - 1))
