"""Light-map seams: where two charts meet on one surface, made to agree.

A surface cut into two charts (two meshes side by side, or one mesh that the unwrap cut)
is baked as two sets of texels. Each side's texels are the same light estimated
independently (different sample points, the gathered light's own noise), and a bilinear
lookup just inside each chart's edge reads its own texels and gutter: the rendered
surface shows a step along the cut of the size of the texels' noise (section 32 of
BENCHMARKS.md: up to 1.3 % on a wall lit by bounce light). Stitching removes it the way
The Witness's and Bakery's light-mappers do (I. Castano, "Lightmap optimizations", 2014):
sample the shared edge on both charts and solve, in the least-squares sense, for texel
values that keep the baked ones (data weight 1 inside the charts, `GUTTER_WEIGHT` in the
gutter, which no lookup inside a chart away from its edges reads) while the two sides'
bilinear lookups agree at every sample (weight `SEAM_WEIGHT`). The system
(D + w C^T C) x = D x0 is solved by conjugate gradients, per channel at once.

`find_seams` finds the shared edges from the triangles' world positions: an edge shared
by exactly two triangles whose atlas edges differ and whose planes agree within
`MAX_ANGLE_DEG` (a crease is a real change of the light, not a seam). Edges that meet
only in part (T-junctions) are not found.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .lookup_probes import bilinear_taps

MAX_ANGLE_DEG = 2.0  # planes further apart than this meet at a crease, which is left alone
SAMPLES_PER_TEXEL = 3  # seam samples per texel of edge length (on its longer side)
SEAM_WEIGHT = 64.0  # a seam sample's agreement against one texel's data weight
GUTTER_WEIGHT = 0.05  # data weight of uncovered texels: the gutter gives way first
POSITION_TOLERANCE = 1e-6  # of the scene's extent: corners closer than this are one point
CG_ITERATIONS = 200
CG_TOLERANCE = 1e-7


@dataclass
class Seams:
    """Seam samples over an atlas of (height, width): at each sample `s`, side a's bilinear
    lookup is sum_k weights_a[s, k] image.flat[taps_a[s, k]] and side b's likewise; the
    triangles either side (`triangle_a`, `triangle_b`) and the shared edges' count."""
    width: int
    height: int
    taps_a: np.ndarray  # (S, 4) flat texel indices
    weights_a: np.ndarray  # (S, 4)
    taps_b: np.ndarray
    weights_b: np.ndarray
    triangle_a: np.ndarray  # (S,)
    triangle_b: np.ndarray
    edges: int

    @property
    def samples(self) -> int:
        return len(self.taps_a)

    def lookups(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S, C) both sides' bilinear lookups of `image` (H, W, C) at the samples."""
        flat = image.reshape(-1, image.shape[-1])
        return ((flat[self.taps_a] * self.weights_a[..., None]).sum(axis=1),
                (flat[self.taps_b] * self.weights_b[..., None]).sum(axis=1))

    def agreeing(self, values: np.ndarray, covered: np.ndarray, tolerance: float = 0.02) -> np.ndarray:
        """(S,) bool: where `values` (H, W, C) (a material's albedo and emission, say), read
        from each side's covered texels, agree within `tolerance` of their magnitude."""
        flat, inside = values.reshape(-1, values.shape[-1]), covered.reshape(-1)

        def side(taps, weights):
            w = weights * inside[taps]
            return (flat[taps] * w[..., None]).sum(axis=1) / np.maximum(w.sum(axis=1), 1e-300)[:, None]

        a, b = side(self.taps_a, self.weights_a), side(self.taps_b, self.weights_b)
        scale = np.maximum(np.abs(a).max(axis=1), np.abs(b).max(axis=1))
        return np.abs(a - b).max(axis=1) <= tolerance * np.maximum(scale, 1e-12)

    def where(self, keep: np.ndarray) -> "Seams":
        """The samples where `keep` (S,) bool holds."""
        return Seams(self.width, self.height, self.taps_a[keep], self.weights_a[keep], self.taps_b[keep],
                     self.weights_b[keep], self.triangle_a[keep], self.triangle_b[keep], self.edges)


def find_seams(triangles: np.ndarray, uvs: np.ndarray, width: int, height: int,
               candidates: np.ndarray | None = None) -> Seams:
    """The seams of an atlas: `triangles` (T, 3, 3) world corners, `uvs` (T, 3, 2) their
    atlas positions in [0, 1] (u along columns, v along rows), `candidates` the triangle
    indices this atlas holds (default all)."""
    idx = np.arange(len(triangles)) if candidates is None else np.asarray(candidates)
    no_taps, no_weights, no_triangles = np.zeros((0, 4), np.int64), np.zeros((0, 4)), np.zeros(0, np.int64)
    empty = Seams(width, height, no_taps, no_weights, no_taps, no_weights, no_triangles, no_triangles, 0)
    if len(idx) < 2:
        return empty
    tri = triangles[idx].astype(np.float64)
    extent = float(np.ptp(tri.reshape(-1, 3), axis=0).max()) or 1.0
    q = np.round(tri / (extent * POSITION_TOLERANCE)).astype(np.int64)  # (n, 3, 3) quantized corners
    start, end = q, np.roll(q, -1, axis=1)  # edge k runs from corner k to corner k + 1
    lo = np.where(_lexless(start, end)[..., None], start, end)
    hi = np.where(_lexless(start, end)[..., None], end, start)
    keys = np.concatenate([lo, hi], axis=-1).reshape(-1, 6)  # (n * 3, 6)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    shared = np.flatnonzero(counts[inverse] == 2)
    order = shared[np.argsort(inverse[shared], kind="stable")]
    first, second = order[0::2], order[1::2]  # edge ids (triangle * 3 + k) of the pairs
    if len(first) == 0:
        return empty
    ta, ka, tb, kb = first // 3, first % 3, second // 3, second % 3
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    coplanar = np.einsum("ij,ij->i", normal[ta], normal[tb]) >= np.cos(np.radians(MAX_ANGLE_DEG))
    uv = uvs[idx] * [width, height]  # texel units
    a0, a1 = uv[ta, ka], uv[ta, (ka + 1) % 3]
    same_start = (q[ta, ka] == q[tb, kb]).all(axis=1)  # b's edge runs the same way as a's
    b0 = np.where(same_start[:, None], uv[tb, kb], uv[tb, (kb + 1) % 3])
    b1 = np.where(same_start[:, None], uv[tb, (kb + 1) % 3], uv[tb, kb])
    apart = np.maximum(np.abs(a0 - b0).max(axis=1), np.abs(a1 - b1).max(axis=1)) > 1e-3
    keep = coplanar & apart
    if not keep.any():
        return empty
    a0, a1, b0, b1 = a0[keep], a1[keep], b0[keep], b1[keep]
    length = np.maximum(np.linalg.norm(a1 - a0, axis=1), np.linalg.norm(b1 - b0, axis=1))
    per_edge = np.maximum(2, np.ceil(SAMPLES_PER_TEXEL * length)).astype(np.int64)
    edge = np.repeat(np.arange(len(per_edge)), per_edge)
    t = (np.arange(per_edge.sum()) - np.repeat(np.cumsum(per_edge) - per_edge, per_edge) + 0.5) / per_edge[edge]
    size = np.array([width, height])
    taps_a, weights_a = bilinear_taps((a0[edge] + t[:, None] * (a1 - a0)[edge]) / size, width, height)
    taps_b, weights_b = bilinear_taps((b0[edge] + t[:, None] * (b1 - b0)[edge]) / size, width, height)
    return Seams(width, height, taps_a, weights_a, taps_b, weights_b, idx[ta[keep]][edge], idx[tb[keep]][edge],
                 int(keep.sum()))


def _lexless(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a < b lexicographically over the last axis."""
    less = np.zeros(a.shape[:-1], bool)
    decided = np.zeros(a.shape[:-1], bool)
    for k in range(a.shape[-1]):
        less |= ~decided & (a[..., k] < b[..., k])
        decided |= a[..., k] != b[..., k]
    return less


def stitch(image: np.ndarray, seams: Seams, covered: np.ndarray) -> np.ndarray:
    """`image` (H, W, C), a light map as written (gutter included), with its texels near
    the seams moved so both sides' lookups agree (the module's least squares); the texels
    that no seam sample reads are returned as they were."""
    if seams.samples == 0:
        return image
    h, w, c = image.shape
    taps = np.concatenate([seams.taps_a, seams.taps_b], axis=1)  # (S, 8)
    weights = np.concatenate([seams.weights_a, -seams.weights_b], axis=1)
    used, local = np.unique(taps, return_inverse=True)
    local = local.reshape(taps.shape)
    rows = np.repeat(np.arange(len(taps)), taps.shape[1])
    cols, vals = local.reshape(-1), weights.reshape(-1)
    data = np.where(covered.reshape(-1)[used], 1.0, GUTTER_WEIGHT)
    x0 = image.reshape(-1, c)[used].astype(np.float64)

    def apply(x):  # (D + w C^T C) x
        cx = np.stack([np.bincount(rows, vals * x[cols, k], minlength=len(taps)) for k in range(c)], axis=1)
        ctc = np.stack([np.bincount(cols, vals * cx[rows, k], minlength=len(used)) for k in range(c)], axis=1)
        return data[:, None] * x + SEAM_WEIGHT * ctc

    x = _conjugate_gradients(apply, data[:, None] * x0, x0)
    out = image.copy()
    out.reshape(-1, c)[used] = x
    return out


def _conjugate_gradients(apply, b: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Solve apply(x) = b (symmetric positive definite, each column on its own)."""
    r = b - apply(x)
    p = r.copy()
    rr = (r * r).sum(axis=0)
    goal = CG_TOLERANCE ** 2 * np.maximum((b * b).sum(axis=0), 1e-300)
    for _ in range(CG_ITERATIONS):
        if (rr <= goal).all():
            break
        ap = apply(p)
        alpha = rr / np.maximum((p * ap).sum(axis=0), 1e-300)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = (r * r).sum(axis=0)
        p = r + (rr_new / np.maximum(rr, 1e-300)) * p
        rr = rr_new
    return x
