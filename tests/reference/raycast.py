"""Independent CPU reference of one ray bundle (pure numpy, float64).

For every pixel centre of a :class:`rbvk.bundle.frame.BundleFrame` the ray along ``+d``
is intersected with every triangle (no culling). Because the projection is
orthographic this is a 2D problem: project the triangles into the frame, run a
barycentric point-in-triangle test on ``(s, t)`` and interpolate depth linearly.

The GPU rasterizer decides pixel centres that lie on an edge by a top-left fill
rule and snaps vertices to a sub-pixel grid (Vulkan: usually 1/256 pixel), so near
edges the two legitimately disagree. The reference therefore marks, per pixel,
whether its centre is within ``edge_eps`` pixels of any triangle's boundary; tests
must exclude those pixels.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Iterable, NamedTuple

import numpy as np

from rbvk.bundle.frame import BundleFrame

__all__ = [
    "Fragment",
    "Neighbours",
    "BundleReference",
    "reference_bundle",
    "reference_neighbours",
    "random_scene",
    "closed_mesh_icosphere",
]

# Default ambiguity band in pixels. Sub-pixel snapping to 1/256 moves a vertex by up to
# sqrt(2)/512 ~ 0.0028 px and an edge by no more; float32 transforms add ~1e-5 px.
DEFAULT_EDGE_EPS = 4e-3

Pixel = tuple[int, int]


class Fragment(NamedTuple):
    """One ray/triangle intersection. ``depth = dot(hit - c, d)``."""

    depth: float
    tri_id: int
    front_facing: bool


class Neighbours(NamedTuple):
    """A fragment with the fragments just in front of and behind it on the same ray."""

    fragment: Fragment
    in_front: Fragment | None
    behind: Fragment | None


@dataclass(frozen=True, eq=False)
class BundleReference:
    """All fragments of one bundle, as flat arrays sorted by pixel ``(y, x)``, depth, tri_id.

    ``ambiguous`` and ``counts`` are image-shaped, indexed ``[y, x]``.
    """

    frame: BundleFrame
    x: np.ndarray  # (F,) int64
    y: np.ndarray  # (F,) int64
    depth: np.ndarray  # (F,) float64
    tri_id: np.ndarray  # (F,) int64
    front_facing: np.ndarray  # (F,) bool
    ambiguous: np.ndarray  # (R, R) bool
    evaluated: np.ndarray  # (R, R) bool, which pixels were evaluated (see `pixels`)

    @property
    def counts(self) -> np.ndarray:
        """(R, R) int64 number of fragments per pixel, ``[y, x]``."""
        r = self.frame.resolution
        return np.bincount(self.y * r + self.x, minlength=r * r).reshape(r, r)

    @cached_property
    def lists(self) -> dict[Pixel, list[Fragment]]:
        """``{(x, y): [Fragment, ...]}`` for every evaluated pixel (empty list if no hit)."""
        ys, xs = np.nonzero(self.evaluated)
        out: dict[Pixel, list[Fragment]] = {(int(x), int(y)): [] for x, y in zip(xs, ys)}
        for x, y, z, tri, front in zip(
            self.x.tolist(), self.y.tolist(), self.depth.tolist(),
            self.tri_id.tolist(), self.front_facing.tolist(),
        ):
            out[(x, y)].append(Fragment(z, tri, front))
        return out

    def neighbour_indices(self) -> tuple[np.ndarray, np.ndarray]:
        """(F,) indices into the flat arrays of the fragment in front / behind, -1 for none."""
        n = self.x.size
        idx = np.arange(n)
        same_as_prev = np.zeros(n, dtype=bool)
        same_as_prev[1:] = (self.x[1:] == self.x[:-1]) & (self.y[1:] == self.y[:-1])
        in_front = np.where(same_as_prev, idx - 1, -1)
        behind = np.full(n, -1)
        behind[:-1] = np.where(same_as_prev[1:], idx[1:], -1)
        return in_front, behind


# -- the reference ------------------------------------------------------------------


def reference_bundle(
    frame: BundleFrame,
    triangles: np.ndarray,
    pixels: Iterable[Pixel] | None = None,
    edge_eps: float = DEFAULT_EDGE_EPS,
) -> BundleReference:
    """Intersect every pixel-centre ray of ``frame`` with every triangle of ``triangles``.

    ``triangles`` is ``(T, 3, 3)`` world positions; ``tri_id`` is the index into it.
    ``pixels`` restricts the evaluation to the given ``(x, y)`` (default: all). Triangles
    with zero projected area (edge-on to ``d``) give no fragments, but pixel centres near
    them are still flagged ambiguous.
    """
    tris = np.asarray(triangles, dtype=np.float64)
    if tris.ndim != 3 or tris.shape[1:] != (3, 3):
        raise ValueError(f"triangles must have shape (T, 3, 3), got {tris.shape}")
    res = frame.resolution
    evaluated = _evaluation_mask(res, pixels)
    pix = frame.pixel_coords(tris)  # (T, 3, 2) continuous pixel coordinates
    z = frame.depth(tris)  # (T, 3)
    normals = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    front = normals @ frame.direction < 0.0

    ambiguous = np.zeros((res, res), dtype=bool)
    chunks: list[tuple[np.ndarray, ...]] = []
    for tri in range(tris.shape[0]):
        window = _pixel_window(pix[tri], res, edge_eps)
        if window is None:
            continue
        xs, ys = window
        sel = evaluated[np.ix_(ys, xs)]
        if not sel.any():
            continue
        gy, gx = np.meshgrid(ys, xs, indexing="ij")
        gx, gy = gx[sel], gy[sel]
        hit, depth, near_edge = _rasterize(pix[tri], z[tri], gx + 0.5, gy + 0.5, edge_eps)
        ambiguous[gy[near_edge], gx[near_edge]] = True
        if hit.any():
            n_hit = int(hit.sum())
            chunks.append((gx[hit], gy[hit], depth, np.full(n_hit, tri), np.full(n_hit, front[tri])))
    return _assemble(frame, chunks, ambiguous & evaluated, evaluated)


def _evaluation_mask(res: int, pixels: Iterable[Pixel] | None) -> np.ndarray:
    if pixels is None:
        return np.ones((res, res), dtype=bool)
    mask = np.zeros((res, res), dtype=bool)
    for x, y in pixels:
        if not (0 <= x < res and 0 <= y < res):
            raise ValueError(f"pixel {(x, y)} outside the {res}x{res} image")
        mask[y, x] = True
    return mask


def _pixel_window(p: np.ndarray, res: int, eps: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Integer x and y ranges of pixels whose centres lie in the triangle's bbox grown by eps."""
    lo = np.ceil(p.min(axis=0) - 0.5 - eps).astype(np.int64)
    hi = np.floor(p.max(axis=0) - 0.5 + eps).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, res - 1)
    if np.any(hi < lo):
        return None
    return np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1)


def _rasterize(
    p: np.ndarray, z: np.ndarray, px: np.ndarray, py: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Point-in-triangle test of sample points ``(px, py)`` (pixel units) for one triangle.

    Returns ``(hit mask, depths of the hits, near-edge mask)``.
    """
    edge_from = p
    edge_vec = np.roll(p, -1, axis=0) - p  # edge i runs from vertex i to vertex i+1
    # e[i] = cross(edge_i, q - p_i): twice the signed area of (p_i, p_i+1, q).
    e = edge_vec[:, 0, None] * (py[None] - edge_from[:, 1, None]) - edge_vec[:, 1, None] * (
        px[None] - edge_from[:, 0, None]
    )
    area2 = float(edge_vec[0, 0] * -edge_vec[2, 1] - edge_vec[0, 1] * -edge_vec[2, 0])
    lengths = np.hypot(edge_vec[:, 0], edge_vec[:, 1])
    if area2 == 0.0:  # edge-on: no fragments, but the GPU may still touch nearby centres
        return np.zeros(px.shape, bool), np.empty(0), _near_segments(p, px, py, eps)
    # Signed distance to each edge line, positive inside (orientation-independent).
    dist = np.sign(area2) * e / lengths[:, None]
    closest = dist.min(axis=0)
    hit = closest > 0.0
    near_edge = np.abs(closest) <= eps  # within eps of the boundary (conservative at corners)
    # Barycentric weight of vertex k is the area opposite it: edge (k+1) -> (k+2).
    bary = np.roll(e, -1, axis=0)[:, hit] / area2
    # Elementwise rather than `z @ bary`: BLAS may round differently for different
    # sample counts, and results must not depend on which pixels were requested.
    depth = bary[0] * z[0] + bary[1] * z[1] + bary[2] * z[2]
    return hit, depth, near_edge


def _near_segments(p: np.ndarray, px: np.ndarray, py: np.ndarray, eps: float) -> np.ndarray:
    """Whether each sample lies within eps of any of the three (degenerate) edges."""
    q = np.stack([px, py], axis=-1)
    near = np.zeros(px.shape, dtype=bool)
    for i in range(3):
        a, b = p[i], p[(i + 1) % 3]
        ab = b - a
        denom = float(ab @ ab)
        w = np.clip(((q - a) @ ab) / denom, 0.0, 1.0) if denom > 0 else np.zeros(px.shape)
        near |= np.linalg.norm(q - (a + w[:, None] * ab), axis=-1) <= eps
    return near


def _assemble(
    frame: BundleFrame, chunks: list[tuple[np.ndarray, ...]], ambiguous: np.ndarray, evaluated: np.ndarray
) -> BundleReference:
    if chunks:
        x, y, depth, tri_id, front = (np.concatenate(c) for c in zip(*chunks))
    else:
        x = y = tri_id = np.empty(0, np.int64)
        depth, front = np.empty(0), np.empty(0, bool)
    order = np.lexsort((tri_id, depth, x, y))  # last key is primary: y, x, depth, tri_id
    return BundleReference(
        frame=frame,
        x=x[order].astype(np.int64),
        y=y[order].astype(np.int64),
        depth=depth[order],
        tri_id=tri_id[order].astype(np.int64),
        front_facing=front[order].astype(bool),
        ambiguous=ambiguous,
        evaluated=evaluated,
    )


def reference_neighbours(lists: dict[Pixel, list[Fragment]]) -> dict[Pixel, list[Neighbours]]:
    """For each pixel's sorted list: every fragment with the one in front and the one behind."""
    out: dict[Pixel, list[Neighbours]] = {}
    for key, frags in lists.items():
        padded: list[Fragment | None] = [None, *frags, None]
        out[key] = [Neighbours(f, padded[i], padded[i + 2]) for i, f in enumerate(frags)]
    return out


# -- scenes -----------------------------------------------------------------------


def random_scene(
    rng: np.random.Generator, n_triangles: int, extent: float = 1.0, size: float = 0.2
) -> np.ndarray:
    """(T, 3, 3) random triangles: centres uniform in ``[-extent, extent]^3``, vertices
    offset from the centre uniformly in ``[-size/2, size/2]^3`` (random orientation and winding).
    """
    centres = rng.uniform(-extent, extent, size=(n_triangles, 1, 3))
    return centres + rng.uniform(-0.5 * size, 0.5 * size, size=(n_triangles, 3, 3))


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    g = (1.0 + 5.0**0.5) / 2.0
    verts = np.array(
        [[-1, g, 0], [1, g, 0], [-1, -g, 0], [1, -g, 0],
         [0, -1, g], [0, 1, g], [0, -1, -g], [0, 1, -g],
         [g, 0, -1], [g, 0, 1], [-g, 0, -1], [-g, 0, 1]],
        dtype=np.float64,
    )
    faces = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
         [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
         [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
         [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]],
        dtype=np.int64,
    )
    return verts / np.linalg.norm(verts, axis=1, keepdims=True), faces


def _subdivide(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every face into four, sharing edge midpoints so the mesh stays watertight."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mids = verts[unique[:, 0]] + verts[unique[:, 1]]
    mids /= np.linalg.norm(mids, axis=1, keepdims=True)
    m = inverse.reshape(3, -1).T + len(verts)  # midpoint ids of edges 01, 12, 20 per face
    a, b, c = faces.T
    m01, m12, m20 = m.T
    new_faces = np.concatenate(
        [np.stack(f, axis=1) for f in ((a, m01, m20), (b, m12, m01), (c, m20, m12), (m01, m12, m20))]
    )
    return np.concatenate([verts, mids]), new_faces


def closed_mesh_icosphere(
    subdiv: int = 1, radius: float = 1.0, center: tuple[float, float, float] = (0.0, 0.0, 0.0)
) -> np.ndarray:
    """(20 * 4**subdiv, 3, 3) watertight icosphere triangles (vertices on the sphere),
    counter-clockwise seen from outside, so cross(b - a, c - a) points outward.
    """
    if subdiv < 0:
        raise ValueError(f"subdiv must be >= 0, got {subdiv}")
    verts, faces = _icosahedron()
    for _ in range(subdiv):
        verts, faces = _subdivide(verts, faces)
    return verts[faces] * radius + np.asarray(center, dtype=np.float64)
