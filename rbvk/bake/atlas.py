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

from dataclasses import dataclass, field

import numpy as np

from ..layouts import CONSTANTS

SUPERSAMPLE = CONSTANTS["LIGHTMAP_SUPERSAMPLE"]


@dataclass
class Atlas:
    width: int
    height: int
    uvs: np.ndarray  # (T, 3, 2) in [0, 1]^2: u along atlas columns, v along rows
    texel_area: np.ndarray  # (H, W) world area (m^2) of surface inside each texel
    texel_triangle: np.ndarray  # (H, W) triangle covering most of the texel, -1 for none
    # Point-instanced geometry laid out as copies of one unwrap per prototype:
    # {instancer path: InstanceLayout}
    instanced: dict = field(default_factory=dict)
    # (H, W, SUPERSAMPLE^2) int32 owner of each sub-cell (row-major within the texel), -1
    # for none: where each part of the texel lies, for the light-leak test (texel_validity)
    subsample_triangle: np.ndarray | None = None

    @property
    def covered(self) -> np.ndarray:
        return self.texel_triangle >= 0


def xatlas_uvs(triangles: np.ndarray, groups: np.ndarray, texel_size: float, padding: int = 2,
               group_scale: np.ndarray | None = None):
    """Chart and pack each group (one mesh) with xatlas at `texel_size` metres a texel,
    or `texel_size / group_scale[g]` for group g (xatlas sees that mesh scaled up about
    its centre). Returns (uvs (T, 3, 2), width, height)."""
    import xatlas

    atlas = xatlas.Atlas()
    order = []
    for g in np.unique(groups):
        idx = np.nonzero(groups == g)[0]
        corners = triangles[idx].reshape(-1, 3)
        verts, inverse = np.unique(corners, axis=0, return_inverse=True)
        scale = 1.0 if group_scale is None else float(group_scale[g])
        if scale != 1.0:
            verts = (verts - verts.mean(axis=0)) * scale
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
    """Texel areas and owners by supersampled point-in-triangle tests in UV space. A
    sub-sample inside several triangles (shared edges) belongs to the lowest index; a
    displaced triangle's sub-samples count the displaced surface's area."""
    s = SUPERSAMPLE
    gw, gh = width * s, height * s
    px = uvs * np.array([gw, gh])
    area_per_sample = _area_per_sample(triangles, px)
    coverage = np.full(gh * gw, np.iinfo(np.int64).max)
    # Every triangle's bounding box of sub-samples at once, in chunks of bounded size.
    live = np.flatnonzero(area_per_sample > 0)
    lo = np.clip(np.floor(px[live].min(axis=1)).astype(np.int64), 0, [gw, gh])
    hi = np.clip(np.ceil(px[live].max(axis=1)).astype(np.int64), 0, [gw, gh])
    size = np.maximum(hi - lo, 0)
    count = size[:, 0] * size[:, 1]
    bounds = np.searchsorted(np.cumsum(count), np.arange(1, int(count.sum()) // CHUNK + 2) * CHUNK)
    start = 0
    for stop in np.unique(np.append(bounds, len(live))):
        part = slice(start, int(stop) + 1)
        start = int(stop) + 1
        n = count[part]
        if not n.sum():
            continue
        tri = np.repeat(live[part], n)
        k = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)  # index within each box
        w = np.repeat(size[part, 0], n)
        gx = np.repeat(lo[part, 0], n) + k % w
        gy = np.repeat(lo[part, 1], n) + k // w
        inside = _inside(px[tri].transpose(1, 2, 0), gx + 0.5, gy + 0.5)
        np.minimum.at(coverage, gy[inside] * gw + gx[inside], tri[inside])
    coverage = np.where(coverage == np.iinfo(np.int64).max, -1, coverage).reshape(gh, gw)
    sample_area = np.where(coverage >= 0, area_per_sample[np.maximum(coverage, 0)], 0.0)
    if displacement is not None:
        sample_area *= _displaced_stretch(coverage, triangles, uvs, displacement, width)
    owner = coverage.reshape(height, s, width, s).transpose(0, 2, 1, 3).reshape(height, width, s * s)
    # each covered sub-sample stands for 1/s^2 of a texel of its triangle's world area
    texel_area = sample_area.reshape(height, s, width, s).sum(axis=(1, 3))
    texel_triangle = _majority(owner)
    return Atlas(width, height, uvs, texel_area, texel_triangle, subsample_triangle=owner.astype(np.int32))


def subsample_area(atlas: Atlas, triangles: np.ndarray) -> np.ndarray:
    """(H, W, SUPERSAMPLE^2) world area each sub-cell stands for (0 where uncovered):
    its triangle's world area over its UV area in sub-cells, as rasterize_atlas counts."""
    s = SUPERSAMPLE
    per_sample = _area_per_sample(triangles, atlas.uvs * np.array([atlas.width * s, atlas.height * s]))
    owner = atlas.subsample_triangle
    if owner is None:  # an atlas made without sub-cell owners: its texel areas spread evenly
        return np.repeat(atlas.texel_area[..., None] / SUPERSAMPLE ** 2, SUPERSAMPLE ** 2, axis=2)
    return np.where(owner >= 0, per_sample[np.maximum(owner, 0)], 0.0)


def _area_per_sample(triangles: np.ndarray, px: np.ndarray) -> np.ndarray:
    """(T,) world area per sub-cell of each triangle, whose corners are `px` in sub-cells
    (0 for triangles without UV area)."""
    world = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]), axis=1)
    uv = 0.5 * np.abs((px[:, 1, 0] - px[:, 0, 0]) * (px[:, 2, 1] - px[:, 0, 1])
                      - (px[:, 2, 0] - px[:, 0, 0]) * (px[:, 1, 1] - px[:, 0, 1]))
    return np.divide(world, uv, out=np.zeros_like(world), where=uv > 0)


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


CHUNK = 1 << 16  # sub-sample candidates per vectorised step: ~3 MB of temporaries stay in cache and
# in the allocator's heap (4M-candidate chunks cost 2x, and page faults on a first call)


def _inside(p, gx, gy):
    def edge(a, b):
        return (b[0] - a[0]) * (gy - a[1]) - (b[1] - a[1]) * (gx - a[0])

    e0, e1, e2 = edge(p[0], p[1]), edge(p[1], p[2]), edge(p[2], p[0])
    return ((e0 >= 0) & (e1 >= 0) & (e2 >= 0)) | ((e0 <= 0) & (e1 <= 0) & (e2 <= 0))


def _majority(owner: np.ndarray) -> np.ndarray:
    """Most frequent non-negative owner per texel (-1 where none; ties: the first
    sub-sample's). Texels with one owner throughout (the interior of charts) are
    settled at once; only the mixed ones are counted."""
    h, w, n = owner.shape
    flat = owner.reshape(-1, n)
    best = flat[:, 0].copy()
    mixed = np.flatnonzero((flat != flat[:, :1]).any(axis=1))
    sub = flat[mixed]
    sub_best = np.full(len(mixed), -1, np.int64)
    best_count = np.zeros(len(mixed), np.int64)
    for k in range(n):
        cand = sub[:, k]
        count = (sub == cand[:, None]).sum(axis=1)
        better = (cand >= 0) & (count > best_count)
        sub_best[better], best_count[better] = cand[better], count[better]
    best[mixed] = sub_best
    return best.reshape(h, w)


@dataclass
class InstanceLayout:
    """A PointInstancer's instances in the atlas: every instance of a prototype holds a
    copy of that prototype's one unwrap, scaled to the instance's size, so the prototype
    meshes carry one st1 and each instance a scale and offset into the atlas."""
    instances: np.ndarray  # (K,) instance ids
    scale_offset: np.ndarray  # (K, 4): atlas uv = proto uv * (sx, sy) + (ox, oy), u right, v down
    proto_uvs: dict[int, np.ndarray]  # prim index -> (n, 3, 2) its triangles' uvs in [0, 1] of its prototype


def build_atlas(triangles: np.ndarray, groups: np.ndarray, texel_size: float, padding: int = 2,
                instancers: np.ndarray | None = None, instances: np.ndarray | None = None,
                names: dict | None = None, displacement=None, group_scale: np.ndarray | None = None) -> Atlas:
    """xatlas charts per group (mesh). With `instancers` (T,) (an index per triangle into
    `names`, the PointInstancer paths, or -1) and `instances` (T,) instance ids,
    point-instanced triangles are laid out per instance as copies of their prototype's
    unwrap (see InstanceLayout), packed beside the other meshes' atlas. `displacement`:
    displaced triangles' texel areas are the displaced surface's. `group_scale` (G,):
    the meshes that are not point-instanced get `group_scale[g]` times as many texels
    along each side (rbvk.bake.refinement)."""
    if instancers is None or not (instancers >= 0).any():
        uvs, width, height = xatlas_uvs(triangles, groups, texel_size, padding, group_scale)
        return rasterize_atlas(triangles, uvs, width, height, displacement)
    blocks = []  # (width, height, triangle indices, uvs in [0, 1] of the block, instance key)
    plain = np.flatnonzero(instancers < 0)
    if len(plain):
        uv, w, h = xatlas_uvs(triangles[plain], groups[plain], texel_size, padding, group_scale)
        blocks.append((w, h, plain, uv, None))
    for p in np.unique(instancers[instancers >= 0]):
        mine = np.flatnonzero(instancers == p)
        by_instance = {int(k): mine[instances[mine] == k] for k in np.unique(instances[mine])}
        prototypes: dict[tuple, list[int]] = {}
        for k, tri in by_instance.items():
            sig = tuple(np.unique(groups[tri], return_counts=True)[1].tolist() + groups[tri][:1].tolist())
            prototypes.setdefault(sig, []).append(k)
        for ks in prototypes.values():
            areas = np.array([_areas(triangles[by_instance[k]]).sum() for k in ks])
            base = by_instance[ks[int(np.argmin(areas))]]  # the smallest: others only grow its padding
            uv, w0, h0 = xatlas_uvs(triangles[base], groups[base], texel_size, padding)
            for k, a in zip(ks, areas):
                s = float(np.sqrt(a / areas.min())) if areas.min() > 0 else 1.0
                w, h = int(np.ceil(w0 * s)), int(np.ceil(h0 * s))
                blocks.append((w, h, by_instance[k], uv * [w0 * s / w, h0 * s / h], (int(p), k, uv, w0 * s, h0 * s)))
    offsets, width, height = _shelf_pack([(b[0], b[1]) for b in blocks], padding)
    uvs = np.zeros(triangles.shape[:2] + (2,))
    layouts: dict[int, dict] = {}
    for (w, h, tri, uv, key), (x0, y0) in zip(blocks, offsets):
        uvs[tri] = (uv * [w, h] + [x0, y0]) / [width, height]
        if key is not None:
            p, k, proto_uv, sw, sh = key
            entry = layouts.setdefault(p, {"ids": [], "so": [], "proto": {}})
            entry["ids"].append(k)
            entry["so"].append([sw / width, sh / height, x0 / width, y0 / height])
            for g in np.unique(groups[tri]):
                entry["proto"].setdefault(int(g), proto_uv[groups[tri] == g])
    atlas = rasterize_atlas(triangles, uvs, width, height, displacement)
    for p, e in layouts.items():
        order = np.argsort(e["ids"])
        atlas.instanced[(names or {}).get(p, p)] = InstanceLayout(np.asarray(e["ids"])[order],
                                                                  np.asarray(e["so"])[order], e["proto"])
    return atlas


def _areas(tris: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)


def _shelf_pack(sizes, gap: int) -> tuple[list[tuple[int, int]], int, int]:
    """Rectangles (w, h) in rows, tallest first, `gap` texels apart: offsets, width, height."""
    order = sorted(range(len(sizes)), key=lambda i: -sizes[i][1])
    row_width = max(max(w for w, _ in sizes), int(np.ceil(np.sqrt(sum((w + gap) * (h + gap) for w, h in sizes)))))
    offsets = [(0, 0)] * len(sizes)
    x = y = row_h = 0
    width = 0
    for i in order:
        w, h = sizes[i]
        if x and x + w > row_width:
            x, y, row_h = 0, y + row_h + gap, 0
        offsets[i] = (x, y)
        x += w + gap
        width, row_h = max(width, x - gap), max(row_h, h)
    return offsets, width, y + row_h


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
    ys, xs = np.divmod(covered, w)
    t = owner[covered]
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


def surface_points(atlas: Atlas, triangles: np.ndarray, tri: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(n, 2, 4): the points of (undisplaced) triangles `tri` (n,) at atlas positions
    `uv` (n, 2), clamped into each triangle, and its unit normal with w = 1. World space."""
    out = np.zeros((len(tri), 2, 4))
    tris = triangles[tri]
    out[:, 0, :3] = np.einsum("ni,nij->nj", barycentrics(atlas.uvs[tri], uv), tris)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    out[:, 1, :3] = n / np.linalg.norm(n, axis=1, keepdims=True)
    out[:, 1, 3] = 1.0
    return out
