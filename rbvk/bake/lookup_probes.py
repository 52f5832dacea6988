"""The area lights' lookup error measured where a renderer reads the map, not inferred
from the texels: light that varies within one texel (the contact shadow where a panel
stands in a floor, the edge of a small bright quad) leaves no curvature in the texel
values for rbvk.bake.resolution to see, yet a bilinear lookup misses it.

Probes are surface points drawn with the estimate's own weights (the cameras' view,
rbvk.bake.view_weights, or area): a texel with probability proportional to its weight,
one of its open sub-cells (rbvk.bake.texel_validity's mask: never the part inside
geometry) uniformly, a uniform point in that sub-cell. The area-light pass lights them
with the texels' own light samples (rbvk.bake.solver._area_light), so each replicate's
difference between the map's lookup there (the map as written: invalid texels filled,
the gutter continued, bilinear) and the probe's own light carries the same sampling
noise on both sides, which mostly cancels. Over the replicates, the squared mean
difference less its own variance is an unbiased estimate of the lookup's squared error
at that probe, and their mean over the probes is the weighted mean square lookup error
of the direct light: the curvature term's quantity, sub-texel structure included. What
it finds beyond the curvature term (`excess_square`) joins the estimate.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .atlas import SUPERSAMPLE, Atlas, barycentrics

PROBES_PER_TEXEL = 0.25  # a quarter more points in the area-light pass
MIN_PROBES, MAX_PROBES = 1024, 16384


@dataclass
class LookupProbes:
    texel: np.ndarray  # (M,) flat index of the texel each probe was drawn in
    uv: np.ndarray  # (M, 2) atlas position of each probe (on its triangle)
    points: np.ndarray  # (M, 2, 4) world points and normals (w = 1), as atlas.texel_points

    def centred(self, centre: np.ndarray) -> np.ndarray:
        """`points` relative to `centre`, as the area-light pass reads them."""
        out = self.points.copy()
        out[:, 0, :3] -= centre
        return out


def draw_probes(atlas: Atlas, triangles: np.ndarray, weight: np.ndarray, known: np.ndarray, mask: np.ndarray,
                rng: np.random.Generator, skip: np.ndarray | None = None) -> LookupProbes | None:
    """Probes over the texels where `known` (H, W) holds, drawn by `weight` (H, W), in the
    open sub-cells of `mask` (H, W) (bit k: sub-cell k, row-major); triangles where `skip`
    (T,) holds (displaced: their cells' points are not on the surface) get none. None
    when no texel qualifies."""
    owner = atlas.subsample_triangle
    if owner is None:
        return None
    s2 = SUPERSAMPLE ** 2
    flat_owner = owner.reshape(-1, s2)
    bits = (mask.reshape(-1, 1).astype(np.int64) >> np.arange(s2)) & 1
    open_cells = (bits > 0) & (flat_owner >= 0)
    if skip is not None:
        open_cells &= ~skip[np.maximum(flat_owner, 0)]
    w = np.where(known.ravel() & open_cells.any(axis=1), weight.ravel(), 0.0)
    if not np.any(w > 0):
        return None
    count = int(np.clip(PROBES_PER_TEXEL * np.count_nonzero(w), MIN_PROBES, MAX_PROBES))
    texel = rng.choice(len(w), size=count, p=w / w.sum())
    # a uniform open sub-cell of each: the first open one at or after a uniform start
    cells = open_cells[texel]
    order = np.argsort(~cells, axis=1, kind="stable")  # open cells first, in cell order
    pick = order[np.arange(count), (rng.uniform(size=count) * cells.sum(axis=1)).astype(np.int64)]
    tri = flat_owner[texel, pick]
    ys, xs = np.divmod(texel, atlas.width)
    cy, cx = np.divmod(pick, SUPERSAMPLE)
    jitter = rng.uniform(size=(count, 2))
    uv = np.stack([(xs + (cx + jitter[:, 0]) / SUPERSAMPLE) / atlas.width,
                   (ys + (cy + jitter[:, 1]) / SUPERSAMPLE) / atlas.height], axis=1)
    bary = barycentrics(atlas.uvs[tri], uv)  # clamped onto the triangle
    uv = np.einsum("ni,nij->nj", bary, atlas.uvs[tri])
    tris = triangles[tri]
    points = np.zeros((count, 2, 4))
    points[:, 0, :3] = np.einsum("ni,nij->nj", bary, tris)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    points[:, 1, :3] = n / np.linalg.norm(n, axis=1, keepdims=True)
    points[:, 1, 3] = 1.0
    return LookupProbes(texel, uv, points)


def bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(n, C) `image` (H, W, C) looked up bilinearly at atlas positions `uv` (n, 2),
    clamped at the image's edges (a sampler's clamp-to-edge)."""
    h, w = image.shape[:2]
    at = uv * [w, h] - 0.5
    x0, y0 = np.floor(at[:, 0]).astype(np.int64), np.floor(at[:, 1]).astype(np.int64)
    fx, fy = (at[:, 0] - x0)[:, None], (at[:, 1] - y0)[:, None]

    def tap(dx, dy):
        return image[np.clip(y0 + dy, 0, h - 1), np.clip(x0 + dx, 0, w - 1)]

    return (tap(0, 0) * (1 - fx) * (1 - fy) + tap(1, 0) * fx * (1 - fy) + tap(0, 1) * (1 - fx) * fy
            + tap(1, 1) * fx * fy)


def lookup_square(maps: np.ndarray, probe_light: np.ndarray, probes: LookupProbes, albedo: np.ndarray) -> float:
    """The weighted mean square lookup error of the reflected radiance albedo / pi E
    (per channel, averaged over rgb): `maps` (K, H, W, 3) the replicates' light maps as
    written (rbvk.bake.textures.with_gutter), `probe_light` (K, M, 3) the replicates'
    irradiance at the probes, `albedo` (H, W, 3) the texels'."""
    k = len(maps)
    delta = np.stack([bilinear(m, probes.uv) for m in maps]) - probe_light  # (K, M, 3)
    mean = delta.mean(axis=0)
    variance = ((delta - mean) ** 2).sum(axis=0) / (k * (k - 1)) if k > 1 else 0.0
    shade = (albedo.reshape(-1, 3)[probes.texel] / np.pi) ** 2
    return float(((mean ** 2 - variance) * shade).mean())
