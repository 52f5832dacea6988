"""Light deposited by bundle hits, moved from where it was measured to the texel centre.

The bundles' deposits (the exchange's gathered light, a DistantLight's shadow-map pass)
average the light over the part of a texel its surface covers, so a texel's value is the
light at that part's centroid. A renderer's bilinear lookup reads each value at the
texel centre. Inside a chart the two coincide; at its border they do not: xatlas puts a
chart's edge through the border texels' centres, so those texels are half covered and
their value is the light a quarter texel inside the edge, read as the light at the edge.
Where the light falls towards the edge (a concave corner's darkening, light bounced off
a nearby floor) the border is read too bright by the slope times a quarter texel: the
corridor's end wall was 10 % bright in its last pixels (BENCHMARKS.md section 27).

The fix is first order: along each axis, the line through the texel's value at its
centroid offset o (in texels, from the 4x4 sub-samples' coverage) and its covered
neighbour's on the side the centroid leans to, at 1 (or -1), read at 0:

    E(0) = E_b - (E_n - E_b) o / (1 - |o|),

the neighbour's own offset ignored. Exact for light linear across the two texels; kept
at or above 0 (a jump between them, a contact shadow's, would otherwise overshoot), and
shrunk where the texels' noise hides the slope. Only the stochastic iteration's light is
moved: its chains give each texel's noise (Jacobi's two halves are of the last bounce).
Area-light samples are taken at the texel centre (rbvk.bake.atlas.texel_points) and need
none of this.
"""
from __future__ import annotations

import numpy as np

from .textures import neighbour


def centroid_offsets(subsample_owner: np.ndarray | None, covered: np.ndarray) -> np.ndarray:
    """(H, W, 2) the covered part's centroid minus the texel centre, (x, y) in texels,
    from the atlas's sub-sample owners (H, W, S^2), row-major within the texel; zeros
    where none are kept or the texel is uncovered."""
    h, w = covered.shape
    out = np.zeros((h, w, 2))
    if subsample_owner is None:
        return out
    s = int(round(np.sqrt(subsample_owner.shape[2])))
    centre = (np.arange(s) + 0.5) / s - 0.5
    sub_x, sub_y = np.tile(centre, s), np.repeat(centre, s)  # row-major sub-cells
    inside = subsample_owner >= 0
    n = inside.sum(axis=2)
    ok = covered & (n > 0)
    out[..., 0] = np.where(ok, (inside * sub_x).sum(axis=2) / np.maximum(n, 1), 0.0)
    out[..., 1] = np.where(ok, (inside * sub_y).sum(axis=2) / np.maximum(n, 1), 0.0)
    return out


def at_texel_centres(image: np.ndarray, offsets: np.ndarray, known: np.ndarray,
                     variance: np.ndarray | None = None) -> np.ndarray:
    """`image` (H, W, C) of area means moved to the texel centres (see the module), on
    the `known` (H, W) texels, from their known neighbours only; others unchanged.
    `variance` (H, W, C), the texels' noise: each move d is shrunk to d max(d^2 - v, 0)
    / d^2, v its own variance from the two texels', so where the slope is lost in the
    noise the move, which would add noise (its two texels' at weight 4/3 and 1/3), is
    not made."""
    out = image.astype(np.float64, copy=True)
    for axis, (dy, dx) in ((0, (0, 1)), (1, (1, 0))):  # x: the neighbour at +-1 column; y: row
        o = offsets[..., axis]
        for sign in (1, -1):
            lean = known & (o * sign > 1e-9) & neighbour(known, sign * dy, sign * dx, False)
            if not lean.any():
                continue
            other = neighbour(image, sign * dy, sign * dx)
            k = np.abs(o)[..., None] / np.maximum(1 - np.abs(o)[..., None], 1e-9)
            move = -(other - image) * k
            if variance is not None:
                noise = k * k * (variance + neighbour(variance, sign * dy, sign * dx))
                square = move * move
                move = move * np.divide(np.maximum(square - noise, 0.0), square, out=np.zeros_like(square),
                                        where=square > 0)
            out = np.where(lean[..., None], out + move, out)
    return np.where(known[..., None], np.maximum(out, 0.0), out)
