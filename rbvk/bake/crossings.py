"""Triangles that pass through each other, and the surface points just behind them.

Interpenetrating meshes are common in production scenes: a quad pushed through a floor,
a pipe through a wall, a prop sunk into the ground. The part of a surface behind a
single-sided surface it crosses (under the floor) is dark, and a texel straddling the
crossing line blends that dark part into the visible one. The light-leak test
(rbvk.bake.texel_validity) finds points behind a back face along ray-bundle lines, but
it lifts each point 1.5 bundle pixels off its own surface first, so it is blind within
that distance of the crossing. Here the crossings are found exactly: triangle pairs whose
interiors cut each other (touching along an edge, as a box standing on a floor, is not a
crossing), and the points of one that lie behind the other, within `near` of its plane
and over its interior.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CHUNK = 1 << 20  # candidate pairs tested at once


@dataclass
class Crossings:
    """Partners of each triangle in CSR form: triangle t crosses partners[start[t]:start[t + 1]]."""
    start: np.ndarray  # (T + 1,) int64
    partners: np.ndarray  # (P,) int64

    @property
    def any(self) -> bool:
        return len(self.partners) > 0

    def crossing(self) -> np.ndarray:
        """(T,) bool: triangles that cross at least one other."""
        return np.diff(self.start) > 0


def _bounds_pairs(lo: np.ndarray, hi: np.ndarray, pad: float):
    """Candidate pairs (i < j) whose bounding boxes overlap, by a sweep along the longest axis."""
    axis = int(np.argmax(hi.max(axis=0) - lo.min(axis=0)))
    order = np.argsort(lo[:, axis], kind="stable")
    los, his = lo[order], hi[order]
    # for each box, the later boxes (in sweep order) that start before it ends
    stop = np.searchsorted(los[:, axis], his[:, axis] + pad, side="right")
    count = np.maximum(stop - np.arange(len(order)) - 1, 0)
    starts = np.cumsum(count) - count
    total = int(count.sum())
    for begin in range(0, total, CHUNK):
        k = np.arange(begin, min(begin + CHUNK, total))
        i = np.searchsorted(starts, k, side="right") - 1
        j = i + 1 + (k - starts[i])
        ok = np.all((los[j] <= his[i] + pad) & (los[i] <= his[j] + pad), axis=1)
        yield order[i[ok]], order[j[ok]]


def _plane(triangles: np.ndarray):
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(n, axis=1)
    return n / np.where(length > 0, length, 1.0)[:, None], length > 0


def _interval(tri: np.ndarray, dist: np.ndarray, line_dir: np.ndarray, line_point: np.ndarray):
    """The segment where triangles (n, 3, 3) with signed vertex distances (n, 3) to another
    plane cut it, as an interval of parameters along that plane's intersection line."""
    ts = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        da, db = dist[:, a], dist[:, b]
        cuts = (da > 0) != (db > 0)
        f = np.where(cuts, da / np.where(cuts, da - db, 1.0), 0.0)
        p = tri[:, a] + f[:, None] * (tri[:, b] - tri[:, a])
        t = np.einsum("nj,nj->n", p - line_point, line_dir)
        ts.append(np.where(cuts, t, np.nan))
    ts = np.stack(ts, axis=1)
    return np.nanmin(ts, axis=1), np.nanmax(ts, axis=1)


def find_crossings(triangles: np.ndarray, eps: float | None = None) -> Crossings:
    """Pairs of triangles (T, 3, 3) whose interiors cut each other: each one's plane
    strictly separates the other's vertices (by more than `eps`, default 1e-6 of the
    scene's extent) and the two cut segments overlap by more than `eps` on the planes'
    common line. Triangles that only touch (a shared edge, a box resting on a floor,
    coplanar faces) do not cross."""
    tris = np.asarray(triangles, float)
    n_tris = len(tris)
    lo, hi = tris.min(axis=1), tris.max(axis=1)
    if eps is None:
        eps = 1e-6 * float(np.max(hi.max(axis=0) - lo.min(axis=0))) if n_tris else 0.0
    normal, ok = _plane(tris)
    found_i, found_j = [], []
    for i, j in _bounds_pairs(lo, hi, eps):
        live = ok[i] & ok[j]
        i, j = i[live], j[live]
        # signed distances of each one's vertices to the other's plane
        dj = np.einsum("nkj,nj->nk", tris[j] - tris[i][:, None, 0], normal[i])
        di = np.einsum("nkj,nj->nk", tris[i] - tris[j][:, None, 0], normal[j])
        cut = (dj.max(1) > eps) & (dj.min(1) < -eps) & (di.max(1) > eps) & (di.min(1) < -eps)
        i, j, di, dj = i[cut], j[cut], di[cut], dj[cut]
        if not len(i):
            continue
        line = np.cross(normal[i], normal[j])
        line /= np.linalg.norm(line, axis=1)[:, None]
        origin = tris[i][:, 0]
        a0, a1 = _interval(tris[i], di, line, origin)
        b0, b1 = _interval(tris[j], dj, line, origin)
        overlap = (np.minimum(a1, b1) - np.maximum(a0, b0)) > eps
        found_i.append(i[overlap])
        found_j.append(j[overlap])
    i = np.concatenate(found_i + [np.zeros(0, np.int64)])
    j = np.concatenate(found_j + [np.zeros(0, np.int64)])
    first, second = np.concatenate([i, j]), np.concatenate([j, i])
    first, second = _with_coplanar_neighbours(tris, normal, first, second, eps)
    order = np.argsort(first, kind="stable")
    start = np.zeros(n_tris + 1, np.int64)
    np.add.at(start, first + 1, 1)
    return Crossings(np.cumsum(start), second[order].astype(np.int64))


def _with_coplanar_neighbours(tris, normal, first, second, eps):
    """Pairs (a, b) extended by (a, c) for each c sharing a vertex with b on b's plane:
    the point of a behind a split quad (two triangles) may lie under the half a does
    not cut."""
    if not len(first):
        return first, second
    corners = tris.reshape(-1, 3)
    _, vertex = np.unique(corners, axis=0, return_inverse=True)
    vertex = vertex.reshape(-1, 3)
    # triangles around each vertex, CSR
    order = np.argsort(vertex.ravel(), kind="stable")
    tri_of = order // 3
    start = np.searchsorted(vertex.ravel()[order], np.arange(vertex.max() + 2))
    extra_a, extra_c = [first], [second]
    for k in range(3):
        v = vertex[second, k]
        count = start[v + 1] - start[v]
        rep = np.repeat(np.arange(len(second)), count)
        offset = np.arange(len(rep)) - np.repeat(np.cumsum(count) - count, count)
        c = tri_of[np.repeat(start[v], count) + offset]
        b = second[rep]
        same_plane = (np.einsum("nj,nj->n", normal[c], normal[b]) > 1 - 1e-9) & np.all(
            np.abs(np.einsum("nkj,nj->nk", tris[c] - tris[b][:, None, 0], normal[b])) <= eps, axis=1)
        keep = same_plane & (c != b)
        extra_a.append(first[rep][keep])
        extra_c.append(c[keep])
    pairs = np.unique(np.stack([np.concatenate(extra_a), np.concatenate(extra_c)], axis=1), axis=0)
    return pairs[:, 0], pairs[:, 1]


def behind_partner(points: np.ndarray, owners: np.ndarray, triangles: np.ndarray, crossings: Crossings,
                   near: float) -> np.ndarray:
    """(n,) bool: points (n, 3) on triangles `owners` (n,) that lie behind (on the back
    side of) a triangle their own crosses, less than `near` from its plane, and whose
    projection onto that plane falls inside it."""
    points = np.asarray(points, float)
    owners = np.asarray(owners, np.int64)
    out = np.zeros(len(points), bool)
    if not crossings.any or not len(points):
        return out
    count = crossings.start[owners + 1] - crossings.start[owners]
    which = np.repeat(np.arange(len(points)), count)
    offset = np.arange(len(which)) - np.repeat(np.cumsum(count) - count, count)
    partner = crossings.partners[np.repeat(crossings.start[owners], count) + offset]
    tris = np.asarray(triangles, float)[partner]
    normal, _ = _plane(tris)
    rel = points[which] - tris[:, 0]
    dist = np.einsum("nj,nj->n", rel, normal)
    eps = 1e-9 * max(1.0, float(np.abs(points).max()))
    close = (dist < -eps) & (dist > -near)
    # barycentric coordinates of the projection
    e0, e1 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    proj = rel - dist[:, None] * normal
    d00, d01, d11 = (np.einsum("nj,nj->n", x, y) for x, y in ((e0, e0), (e0, e1), (e1, e1)))
    d20, d21 = np.einsum("nj,nj->n", proj, e0), np.einsum("nj,nj->n", proj, e1)
    denom = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / denom
    w = (d00 * d21 - d01 * d20) / denom
    inside = (v >= 0) & (w >= 0) & (v + w <= 1)
    np.logical_or.at(out, which, close & inside)
    return out
