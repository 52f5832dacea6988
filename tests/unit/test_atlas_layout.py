"""The light-map atlas itself (rbvk.bake.atlas.build_atlas), checked by an independent
numpy rasterization of its UVs: no two triangles overlap, no mesh's bilinear lookups read
another mesh's texels, and each triangle's texel density is the asked one within a factor."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas

SUB = 4  # sub-cells a texel side for the overlap test


def uv_sphere(radius: float = 0.3, rings: int = 12, segments: int = 24) -> np.ndarray:
    th, ph = np.meshgrid(np.linspace(0, np.pi, rings + 1), np.linspace(0, 2 * np.pi, segments + 1), indexing="ij")
    p = radius * np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], axis=-1)
    tris = []
    for i in range(rings):
        for j in range(segments):
            a, b, c, d = p[i, j], p[i + 1, j], p[i + 1, j + 1], p[i, j + 1]
            tris += [[a, b, c], [a, c, d]]
    tris = np.array(tris)
    return tris[areas(tris) > 1e-9]  # the poles' degenerate triangles


def areas(tris: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)


def box(lo, hi) -> np.ndarray:
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    c = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], float)
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return np.array([[c[a], c[b], c[d]] for a, b, _, d in faces] + [[c[b], c[cc], c[d]] for _, b, cc, d in faces])


def scene():
    """A floor, a box, a sphere, a sliver and a triangle far below one texel: five meshes."""
    floor = np.array([[[-2, 0, -2], [-2, 0, 2], [2, 0, 2]], [[-2, 0, -2], [2, 0, 2], [2, 0, -2]]], float)
    sliver = np.array([[[0, 1, 0], [1.5, 1, 0.01], [1.5, 1.002, 0]]], float)
    tiny = np.array([[[1, 0.5, 1], [1.001, 0.5, 1], [1, 0.501, 1]]], float)
    parts = [floor, box([0.2, 0, 0.2], [0.7, 0.6, 0.8]), uv_sphere() + [-1, 0.3, 0], sliver, tiny]
    tris = np.concatenate(parts)
    groups = np.concatenate([np.full(len(p), g) for g, p in enumerate(parts)])
    return tris, groups


def footprint_cells(uv: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Sub-cells (row, column at SUB x SUB a texel) whose centres lie strictly inside the
    triangle `uv` (3, 2) in [0, 1] (shared edges claim nothing, so neighbours do not count)."""
    p = uv * [width * SUB, height * SUB]
    x0, y0 = np.floor(p.min(axis=0)).astype(int)
    x1, y1 = np.ceil(p.max(axis=0)).astype(int)
    ys, xs = np.mgrid[y0:y1 + 1, x0:x1 + 1]
    q = np.stack([xs + 0.5, ys + 0.5], axis=-1).reshape(-1, 2)
    a, b, c = p
    det = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
    if abs(det) < 1e-12:
        return np.zeros(0, int), np.zeros(0, int)
    l1 = ((q[:, 0] - a[0]) * (c[1] - a[1]) - (q[:, 1] - a[1]) * (c[0] - a[0])) / det
    l2 = ((b[0] - a[0]) * (q[:, 1] - a[1]) - (b[1] - a[1]) * (q[:, 0] - a[0])) / det
    inside = (l1 > 1e-9) & (l2 > 1e-9) & (1 - l1 - l2 > 1e-9)
    return q[inside, 1].astype(int), q[inside, 0].astype(int)


@pytest.mark.parametrize("texel", [0.1, 0.04])
def test_no_two_triangles_overlap_in_the_atlas(texel):
    tris, groups = scene()
    atlas = build_atlas(tris, groups, texel)
    claims = np.zeros((atlas.height * SUB, atlas.width * SUB), np.int64)
    for t in range(len(tris)):
        rows, cols = footprint_cells(atlas.uvs[t], atlas.width, atlas.height)
        assert (rows >= 0).all() and (rows < claims.shape[0]).all() and (cols >= 0).all() and (cols < claims.shape[1]).all()
        claims[rows, cols] += 1
    assert claims.max() <= 1, f"{(claims > 1).sum()} sub-cells claimed twice"
    assert claims.sum() > 0.9 * (areas(tris).sum() / texel ** 2) * SUB ** 2  # and the test did see the charts


def lookup_taps(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Flat indices of the texels that a linear sampler's lookups with a non-zero weight
    read anywhere on the triangle `uv` (3, 2): at its sub-cell centres and along its edges."""
    rows, cols = footprint_cells(uv, width, height)
    inner = np.stack([(cols + 0.5) / SUB, (rows + 0.5) / SUB], axis=1)
    p = uv * [width, height]
    t = np.linspace(0, 1, 64)[:, None]
    edges = np.concatenate([p[k] + t * (p[(k + 1) % 3] - p[k]) for k in range(3)])
    at = np.concatenate([inner, edges]) - 0.5
    x0, y0 = np.floor(at[:, 0]).astype(int), np.floor(at[:, 1]).astype(int)
    fx, fy = at[:, 0] - x0, at[:, 1] - y0
    taps = []
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        read = w > 1e-6
        taps.append(np.clip(y0 + dy, 0, height - 1)[read] * width + np.clip(x0 + dx, 0, width - 1)[read])
    return np.unique(np.concatenate(taps))


@pytest.mark.parametrize("texel", [0.1, 0.04])
def test_no_mesh_reads_another_meshes_texels(texel):
    """The texels that bilinear lookups anywhere on a mesh read (the charts' padding keeps
    them apart) are none of another mesh's."""
    tris, groups = scene()
    atlas = build_atlas(tris, groups, texel)
    owner = np.where(atlas.covered, groups[np.maximum(atlas.texel_triangle, 0)], -1).reshape(-1)
    for t in range(len(tris)):
        read = owner[lookup_taps(atlas.uvs[t], atlas.width, atlas.height)]
        others = (read >= 0) & (read != groups[t])
        assert not others.any(), f"triangle {t} (mesh {groups[t]}) reads {others.sum()} texels of other meshes"


@pytest.mark.parametrize("texel", [0.1, 0.04])
def test_texel_density_is_the_asked_one(texel):
    tris, groups = scene()
    atlas = build_atlas(tris, groups, texel)
    uv = atlas.uvs * [atlas.width, atlas.height]
    e1, e2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    asked = areas(tris) / texel ** 2
    sides = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2)
    altitude = 2 * areas(tris) / sides.max(axis=1)
    big = altitude > 2 * texel  # well-shaped triangles; a chart thinner than a texel is widened to hold one
    ratio = uv_area[big] / asked[big]
    assert ratio.min() > 0.5 and ratio.max() < 2.0, (ratio.min(), ratio.max())
    assert 0.9 < uv_area[big].sum() / asked[big].sum() < 1.25
