"""Read a traced bundle back into flat arrays comparable with tests.reference.raycast."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rbvk.bundle.geometry import BundleGeometry
from rbvk.bundle.tracer import RayBundleTracer
from rbvk.layouts import CONSTANTS

NONE = CONSTANTS["NODE_NONE"]
FACING = CONSTANTS["FACING_BIT"]
PRIM = CONSTANTS["PRIM_MASK"]


@dataclass
class GpuBundle:
    frame: object
    x: np.ndarray
    y: np.ndarray
    depth: np.ndarray
    tri_id: np.ndarray
    front_facing: np.ndarray
    tiles: int
    max_list: int
    lists_sorted: bool

    @property
    def counts(self) -> np.ndarray:
        r = self.frame.resolution
        return np.bincount(self.y * r + self.x, minlength=r * r).reshape(r, r)


def read_tile(tile):
    """Flat (x, y, depth, tri, facing) in list order, and whether every list runs front to
    back in (depth, triangle id) order, as the walk sorts them."""
    heads, nodes = tile.read()
    h, w = heads.shape
    ys, xs = np.divmod(np.arange(h * w), w)
    cur = heads.ravel().astype(np.int64)
    prev_depth = np.full(cur.shape, -np.inf)
    prev_tri = np.full(cur.shape, -1, dtype=np.int64)
    out = []
    ordered = True
    while True:
        live = cur != NONE
        if not live.any():
            break
        node = nodes[cur[live]]
        depth, tri = node["depth"].astype(np.float64), (node["prim_facing"] & PRIM).astype(np.int64)
        pd, pt = prev_depth[live], prev_tri[live]
        ordered &= bool(np.all((pd < depth) | ((pd == depth) & (pt < tri))))
        out.append((xs[live] + tile.tile.x0, ys[live] + tile.tile.y0, depth, tri, (node["prim_facing"] & FACING) != 0))
        prev_depth[live], prev_tri[live] = depth, tri
        cur[live] = node["next"].astype(np.int64)
    return out, ordered


def trace_gpu(device, commands, triangles, direction, resolution, bounds=None, displacement=None, **tracer_kw) -> GpuBundle:
    with BundleGeometry(device, commands, triangles, displacement=displacement, bounds=bounds) as geometry:
        with RayBundleTracer(device, geometry, resolution, **tracer_kw) as tracer:
            return collect(tracer, direction)


def collect(tracer, direction) -> GpuBundle:
    parts, ordered, max_list, n_tiles = [], True, 0, 0
    for tile in tracer.trace(direction):
        chunk, ok = read_tile(tile)
        parts += chunk
        ordered &= ok
        max_list = max(max_list, tile.max_list)
        n_tiles += 1
    if parts:
        x, y, depth, tri, face = (np.concatenate(a) for a in zip(*parts))
    else:
        x = y = tri = np.zeros(0, np.int64)
        depth = np.zeros(0)
        face = np.zeros(0, bool)
    order = np.lexsort((tri, depth, x, y))
    return GpuBundle(tracer.frame, x[order], y[order], depth[order], tri[order], face[order], n_tiles, max_list,
                     ordered)


EPS32 = float(np.finfo(np.float32).eps)


def depth_tolerance(frame, triangles, tri_ids, extra: float = 0.0) -> np.ndarray:
    """Expected bound on a rasterized depth's error, per fragment.

    The rasterizer interpolates depth as a plane a + b x + c y in float32 over
    framebuffer coordinates up to R, so its error is a few ulps of the radius (the
    depth range) plus a few ulps of |gradient per pixel| * R, which grows for steep,
    nearly edge-on triangles. Measured on lavapipe: max 4e-5 for a slope of 2.2/px at
    R = 256, i.e. ~0.6 ulp of slope * R.
    """
    tris = np.asarray(triangles, dtype=np.float64)[tri_ids]
    pix = frame.pixel_coords(tris)
    z = frame.depth(tris)
    a = np.concatenate([pix, np.ones(pix.shape[:2] + (1,))], axis=2)
    grad = np.linalg.solve(a, z[..., None])[..., :2, 0] if len(tris) else np.zeros((0, 2))
    return 8 * EPS32 * (frame.radius + np.abs(grad).sum(axis=1) * frame.resolution) + extra


def compare(gpu: GpuBundle, ref, triangles, extra_tol: float = 0.0):
    """Per non-ambiguous pixel: same count, same triangles in the same order, same
    facing, depths within `depth_tolerance` (+ extra_tol). Returns (pixels compared,
    problems list)."""
    r = ref.frame.resolution
    good = ~ref.ambiguous
    problems = []
    gc, rc = gpu.counts, ref.counts
    bad_counts = (gc != rc) & good
    if bad_counts.any():
        ys, xs = np.nonzero(bad_counts)
        problems.append(f"{bad_counts.sum()} pixels differ in count, e.g. (x={xs[0]}, y={ys[0]}): gpu {gc[ys[0], xs[0]]} ref {rc[ys[0], xs[0]]}")
    keep_g = good[gpu.y, gpu.x] & ~bad_counts[gpu.y, gpu.x]
    keep_r = good[ref.y, ref.x] & ~bad_counts[ref.y, ref.x]
    if keep_g.sum() == keep_r.sum():
        if not np.array_equal(gpu.tri_id[keep_g], ref.tri_id[keep_r]):
            problems.append("triangle ids or their order along a ray differ")
        if not np.array_equal(gpu.front_facing[keep_g], ref.front_facing[keep_r]):
            problems.append("front-facing flags differ")
        err = np.abs(gpu.depth[keep_g] - ref.depth[keep_r])
        tol = depth_tolerance(ref.frame, triangles, ref.tri_id[keep_r], extra_tol)
        if err.size and np.any(err > tol):
            worst = int(np.argmax(err / tol))
            problems.append(f"depth error {err[worst]:.3g} > tolerance {tol[worst]:.3g}")
    else:
        problems.append("fragment totals on comparable pixels differ")
    return int(good.sum()), problems
