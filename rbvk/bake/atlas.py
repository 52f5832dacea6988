"""Light-map atlas: per-corner UVs, and each texel's world area and triangle.

The bake's estimator needs the world-space area each texel covers (the hits a bundle
puts in a texel are proportional to it), so the atlas is rasterized here on the CPU
with 4x4 supersampling per texel. UVs come from xatlas (charts packed at a texel
density, with padding so bilinear lookups do not bleed), or from the caller.

Displaced triangles (a rbvk.bundle.geometry.Displacement) keep their flat triangle's
chart; their texels' areas, sample points and normals are those of the displaced
surface, from the numpy mirror of the tessellation stages (rbvk.bundle.tessellation).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SUPERSAMPLE = 4


@dataclass
class Atlas:
    width: int
    height: int
    uvs: np.ndarray  # (T, 3, 2) in [0, 1]^2: u along atlas columns, v along rows
    texel_area: np.ndarray  # (H, W) world area (m^2) of surface inside each texel
    texel_triangle: np.ndarray  # (H, W) triangle covering most of the texel, -1 for none

    @property
    def covered(self) -> np.ndarray:
        return self.texel_triangle >= 0


def xatlas_uvs(triangles: np.ndarray, groups: np.ndarray, texel_size: float, padding: int = 2):
    """Chart and pack each group (one mesh) with xatlas at `texel_size` metres a texel.
    Returns (uvs (T, 3, 2), width, height)."""
    import xatlas

    atlas = xatlas.Atlas()
    order = []
    for g in np.unique(groups):
        idx = np.nonzero(groups == g)[0]
        corners = triangles[idx].reshape(-1, 3)
        verts, inverse = np.unique(corners, axis=0, return_inverse=True)
        atlas.add_mesh(verts.astype(np.float32), inverse.reshape(-1, 3).astype(np.uint32))
        order.append(idx)
    pack = xatlas.PackOptions()
    pack.texels_per_unit = 1.0 / texel_size
    pack.padding = padding
    pack.bilinear = True
    atlas.generate(xatlas.ChartOptions(), pack)
    uvs = np.zeros(triangles.shape[:2] + (2,))
    for mesh, idx in enumerate(order):
        _, faces, mesh_uv = atlas[mesh]
        uvs[idx] = mesh_uv[faces]
    return uvs, int(atlas.width), int(atlas.height)


def rasterize_atlas(triangles: np.ndarray, uvs: np.ndarray, width: int, height: int, displacement=None) -> Atlas:
    """Texel areas and owners by supersampled point-in-triangle tests in UV space; a
    displaced triangle's sub-samples count the displaced surface's area."""
    s = SUPERSAMPLE
    coverage = np.zeros((height * s, width * s), np.int64) - 1
    px = uvs * np.array([width * s, height * s])
    world_area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]),
                                      axis=1)
    uv_area = 0.5 * np.abs((px[:, 1, 0] - px[:, 0, 0]) * (px[:, 2, 1] - px[:, 0, 1])
                           - (px[:, 2, 0] - px[:, 0, 0]) * (px[:, 1, 1] - px[:, 0, 1]))
    area_per_sample = np.divide(world_area, uv_area, out=np.zeros_like(world_area), where=uv_area > 0)
    for t in np.nonzero(uv_area > 0)[0]:
        p = px[t]
        x0, y0 = np.floor(p.min(axis=0)).astype(int)
        x1, y1 = np.ceil(p.max(axis=0)).astype(int)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width * s), min(y1, height * s)
        if x0 >= x1 or y0 >= y1:
            continue
        gx, gy = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(y0, y1) + 0.5)
        inside = _inside(p, gx, gy)
        region = coverage[y0:y1, x0:x1]
        region[inside & (region < 0)] = t
    sample_area = np.where(coverage >= 0, area_per_sample[np.maximum(coverage, 0)], 0.0)
    if displacement is not None:
        sample_area *= _displaced_stretch(coverage, triangles, uvs, displacement, width)
    owner = coverage.reshape(height, s, width, s).transpose(0, 2, 1, 3).reshape(height, width, s * s)
    # each covered sub-sample stands for 1/s^2 of a texel of its triangle's world area
    texel_area = sample_area.reshape(height, s, width, s).sum(axis=(1, 3))
    texel_triangle = _majority(owner)
    return Atlas(width, height, uvs, texel_area, texel_triangle)


def _displaced_stretch(coverage, triangles, uvs, disp, width: int) -> np.ndarray:
    """Per sub-sample, displaced area / flat area of the surface under it (1 where the
    owner is not displaced)."""
    from ..bundle.tessellation import surface_frames

    out = np.ones(coverage.shape)
    mask = disp.mask(len(triangles))
    ys, xs = np.nonzero(coverage >= 0)
    t = coverage[ys, xs]
    keep = mask[t]
    ys, xs, t = ys[keep], xs[keep], t[keep]
    if not len(t):
        return out
    rows, cols = coverage.shape
    centre = np.stack([(xs + 0.5) / cols, (ys + 0.5) / rows], axis=1)
    bary = barycentrics(uvs[t], centre)
    _, _, stretch = surface_frames(triangles[t], np.asarray(disp.normals)[t], np.asarray(disp.uvs)[t], bary, disp,
                                   texel_step(uvs[t], width))
    out[ys, xs] = stretch
    return out


def barycentrics(uv: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(n, 3) barycentrics of (n, 2) points in (n, 3, 2) UV triangles, clamped into the
    triangle (chart-border texels sample its nearest part, not off the surface)."""
    e0, e1, ep = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0], points - uv[:, 0]
    det = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    w1 = (ep[:, 0] * e1[:, 1] - ep[:, 1] * e1[:, 0]) / det
    w2 = (e0[:, 0] * ep[:, 1] - e0[:, 1] * ep[:, 0]) / det
    bary = np.clip(np.stack([1 - w1 - w2, w1, w2], axis=1), 0.0, None)
    return bary / bary.sum(axis=1, keepdims=True)


def texel_step(uv: np.ndarray, width: int) -> np.ndarray:
    """Half a light-map texel in barycentric units of each (n, 3, 2) UV triangle: the
    span over which a texel's displaced normal and area are differenced."""
    edge = 0.5 * (np.linalg.norm(uv[:, 1] - uv[:, 0], axis=1) + np.linalg.norm(uv[:, 2] - uv[:, 0], axis=1))
    return 0.5 / (width * np.maximum(edge, 1e-12))


def _inside(p, gx, gy):
    def edge(a, b):
        return (b[0] - a[0]) * (gy - a[1]) - (b[1] - a[1]) * (gx - a[0])

    e0, e1, e2 = edge(p[0], p[1]), edge(p[1], p[2]), edge(p[2], p[0])
    return ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))


def _majority(owner: np.ndarray) -> np.ndarray:
    """Most frequent non-negative owner per texel (-1 where none)."""
    h, w, n = owner.shape
    best = np.full((h, w), -1, np.int64)
    best_count = np.zeros((h, w), np.int64)
    for k in range(n):
        cand = owner[..., k]
        count = (owner == cand[..., None]).sum(axis=2)
        better = (cand >= 0) & (count > best_count)
        best[better], best_count[better] = cand[better], count[better]
    return best


def build_atlas(triangles: np.ndarray, groups: np.ndarray, texel_size: float, padding: int = 2,
                displacement=None) -> Atlas:
    uvs, width, height = xatlas_uvs(triangles, groups, texel_size, padding)
    return rasterize_atlas(triangles, uvs, width, height, displacement)


def texel_points(atlas: Atlas, triangles: np.ndarray, displacement=None) -> np.ndarray:
    """(H*W, 2, 4): each covered texel's sample point on its triangle (the texel centre,
    clamped into the triangle so chart-border texels do not sample off the surface) and
    the triangle's unit normal with w = 1; zeros for uncovered texels. World space.
    Texels of displaced triangles get the displaced surface's point and mean normal over
    the texel (rbvk.bundle.tessellation.surface_frames, the GPU's formula)."""
    h, w = atlas.height, atlas.width
    out = np.zeros((h * w, 2, 4))
    owner = atlas.texel_triangle.ravel()
    covered = np.flatnonzero(owner >= 0)
    t = owner[covered]
    ys, xs = np.divmod(covered, w)
    centre = np.stack([(xs + 0.5) / w, (ys + 0.5) / h], axis=1)
    bary = barycentrics(atlas.uvs[t], centre)
    tris = triangles[t]
    out[covered, 0, :3] = np.einsum("ni,nij->nj", bary, tris)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    out[covered, 1, :3] = n / np.linalg.norm(n, axis=1, keepdims=True)
    out[covered, 1, 3] = 1.0
    if displacement is not None:
        from ..bundle.tessellation import surface_frames

        sel = displacement.mask(len(triangles))[t]
        ts = t[sel]
        points, normals, _ = surface_frames(tris[sel], np.asarray(displacement.normals)[ts],
                                            np.asarray(displacement.uvs)[ts], bary[sel], displacement,
                                            texel_step(atlas.uvs[ts], w))
        out[covered[sel], 0, :3], out[covered[sel], 1, :3] = points, normals
    return out
