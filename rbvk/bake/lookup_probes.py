"""The explicit lights' lookup error measured where a renderer reads the map, not inferred
from the texels: light that varies within one texel (the contact shadow where a panel
stands in a floor, the edge of a small bright quad) leaves no curvature in the texel
values for rbvk.bake.resolution to see, yet a bilinear lookup misses it.

Probes are surface points drawn with the estimate's own weights (the cameras' view,
rbvk.bake.view_weights, or area): a texel with probability proportional to its weight,
one of its open sub-cells (rbvk.bake.texel_validity's mask: never the part inside
geometry) uniformly, a uniform point in that sub-cell. The area-light pass lights them
with the texels' own light samples (rbvk.bake.solver._probe_light replays them), the
DistantLights finer bundles along each (rbvk.bake.sun_probes), so each area replicate's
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

from .atlas import SUPERSAMPLE, Atlas, barycentrics, surface_points

PROBES_PER_TEXEL = 0.25  # a quarter more points in the area-light pass
MIN_PROBES, MAX_PROBES = 1024, 16384


@dataclass
class LookupProbes:
    """M probes of `per` points each (a camera pixel's sub-pixel lookups, or one point)."""
    texel: np.ndarray  # (M * per,) flat index of the texel each point lies in
    uv: np.ndarray  # (M * per, 2) atlas position of each point (on its triangle)
    points: np.ndarray  # (M * per, 2, 4) world points and normals (w = 1), as atlas.texel_points
    per: int = 1
    # (M,) each probe's weight over its drawing probability, both normalised (1 when drawn
    # by the weights themselves): an importance-drawn probe's error counts this much
    factor: np.ndarray | None = None

    @property
    def count(self) -> int:
        return len(self.texel) // self.per

    @property
    def home(self) -> np.ndarray:
        """(M,) the texel each probe's error is put down to (its first point's)."""
        return self.texel[:: self.per]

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
    return _on_triangles(atlas, triangles, texel, tri, uv, 1)


def jumps(radiance: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(H*W,) each covered texel's largest squared step (rgb summed) to a covered
    neighbour of `radiance` (H, W, 3): where the light jumps between texels, a shadow
    edge or a contact passes between their centres and the lookup misses most."""
    from .textures import STEPS, neighbour

    out = np.zeros(covered.shape)
    for dy, dx in STEPS:
        both = covered & neighbour(covered, dy, dx, False)
        step = ((radiance - neighbour(radiance, dy, dx)) ** 2).sum(axis=-1)
        out = np.maximum(out, np.where(both, step, 0.0))
    return out.ravel()


def pixel_probes(atlas: Atlas, triangles: np.ndarray, pixels: np.ndarray, pixel_weight: np.ndarray,
                 known: np.ndarray, rng: np.random.Generator, skip: np.ndarray | None = None,
                 importance: np.ndarray | None = None) -> LookupProbes | None:
    """Probes that are camera pixels: `pixels` (P, S, 2) the continuous texel positions of
    each pixel's S sub-pixel lookups (rbvk.bake.view_weights.View), drawn by
    `pixel_weight` (P,); a pixel counts where every lookup lies on a triangle (an owned
    sub-cell), not one where `skip` (T,) holds, of a covered texel: invalid texels too
    (rbvk.bake.texel_validity: a texel straddling a wall or a crossing, filled from a
    neighbour), whose lookups are as wrong as they are. `known` (H, W) sets the count.
    Each probe's error is that of its pixel's mean, as a renderer's pixel averages its
    samples. With `importance` (H*W,) per texel (`jumps`), half the probes are drawn by
    weight times the importance of the texel under the pixel's first lookup, and each
    probe's error counts by its `factor`: an error held by a few dozen pixels of a
    quarter million (a contact shadow's edge) is found, and the estimate stays unbiased."""
    owner = atlas.subsample_triangle
    if owner is None or not len(pixels):
        return None
    h, w = known.shape
    per = pixels.shape[1]
    at = pixels.reshape(-1, 2)
    uv = (at + 0.5) / [w, h]
    cx = np.clip((uv[:, 0] * w * SUPERSAMPLE).astype(np.int64), 0, w * SUPERSAMPLE - 1)
    cy = np.clip((uv[:, 1] * h * SUPERSAMPLE).astype(np.int64), 0, h * SUPERSAMPLE - 1)
    texel = (cy // SUPERSAMPLE) * w + cx // SUPERSAMPLE
    tri = owner.reshape(h * w, -1)[texel, (cy % SUPERSAMPLE) * SUPERSAMPLE + cx % SUPERSAMPLE]
    ok = tri >= 0
    if skip is not None:
        ok &= ~skip[np.maximum(tri, 0)]
    ok = ok.reshape(-1, per).all(axis=1)
    weight = np.where(ok, pixel_weight, 0.0)
    if not np.any(weight > 0):
        return None
    weight = weight / weight.sum()
    draw = weight
    if importance is not None:
        scaled = weight * importance[texel[::per]]
        if scaled.sum() > 0:
            draw = 0.5 * weight + 0.5 * scaled / scaled.sum()  # defensive: every pixel keeps half its chance
    count = int(np.clip(PROBES_PER_TEXEL * known.sum() / per, MIN_PROBES, MAX_PROBES))
    chosen = rng.choice(len(weight), size=count, p=draw)
    point = (chosen[:, None] * per + np.arange(per)).ravel()
    probes = _on_triangles(atlas, triangles, texel[point], tri[point], uv[point], per)
    probes.factor = weight[chosen] / draw[chosen]
    return probes


def _on_triangles(atlas: Atlas, triangles: np.ndarray, texel: np.ndarray, tri: np.ndarray, uv: np.ndarray,
                  per: int) -> LookupProbes:
    """LookupProbes at atlas positions `uv` (n, 2) on triangles `tri` (n,), clamped onto
    them (rbvk.bake.atlas.surface_points; the lookups read the clamped positions)."""
    on_triangle = np.einsum("ni,nij->nj", barycentrics(atlas.uvs[tri], uv), atlas.uvs[tri])
    return LookupProbes(texel, on_triangle, surface_points(atlas, triangles, tri, uv), per)


def bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(n, C) `image` (H, W, C) looked up bilinearly at atlas positions `uv` (n, 2),
    clamped at the image's edges (a sampler's clamp-to-edge)."""
    h, w = image.shape[:2]
    taps, weights = bilinear_taps(uv, w, h)
    return (image.reshape(h * w, -1)[taps] * weights[..., None]).sum(axis=1)


def bilinear_taps(uv: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """((n, 4) flat texel indices, (n, 4) weights) of a linear sampler's lookups, clamped at
    the image's edges, at atlas positions `uv` (n, 2) in [0, 1] (texel centres at (i + 0.5) / size)."""
    at = uv * [width, height] - 0.5
    x0, y0 = np.floor(at[:, 0]).astype(np.int64), np.floor(at[:, 1]).astype(np.int64)
    fx, fy = at[:, 0] - x0, at[:, 1] - y0
    taps, weights = [], []
    for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        taps.append(np.clip(y0 + dy, 0, height - 1) * width + np.clip(x0 + dx, 0, width - 1))
        weights.append(wt)
    return np.stack(taps, axis=1), np.stack(weights, axis=1)


def probe_squares(maps: np.ndarray, probe_light: np.ndarray, probes: LookupProbes, albedo: np.ndarray) -> np.ndarray:
    """(M,) each probe's squared lookup error of the reflected radiance albedo / pi E
    (the mean over its points), summed over rgb, its noise taken off (so one may be
    negative; their mean is not, on average), times its `factor`: `maps` (K, H, W, 3) the replicates' light
    maps as written (rbvk.bake.textures.with_gutter), `probe_light` (K, M * per, 3) the
    replicates' irradiance at the probes' points, `albedo` (H, W, 3) the texels'."""
    k = len(maps)
    shade = albedo.reshape(-1, 3)[probes.texel] / np.pi
    delta = (np.stack([bilinear(m, probes.uv) for m in maps]) - probe_light) * shade  # (K, M * per, 3)
    delta = delta.reshape(k, probes.count, probes.per, 3).mean(axis=2)
    mean = delta.mean(axis=0)
    variance = ((delta - mean) ** 2).sum(axis=0) / (k * (k - 1)) if k > 1 else 0.0
    square = (mean ** 2 - variance).sum(axis=1)
    return square if probes.factor is None else square * probes.factor


def lookup_square(maps: np.ndarray, probe_light: np.ndarray, probes: LookupProbes, albedo: np.ndarray) -> float:
    """The weighted mean square lookup error (per channel, averaged over rgb) over the
    probes: `probe_squares`' mean over rgb and probes."""
    return float(probe_squares(maps, probe_light, probes, albedo).mean() / 3)
