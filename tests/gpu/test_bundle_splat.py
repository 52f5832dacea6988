"""Imperfect ray-bundle tracing (rbvk/passes/bundle_splat.py) against the numpy splat
reference (tests/reference/splats.py): per-block fragment counts, list lengths, and per
pixel the triangles, depths and facing of the walked lists. Hard cases: triangles far
below a pixel, a grazing direction, a thin wall (points of both sides 2 mm apart)."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.geometry import BundleGeometry
from rbvk.bundle.tracer import RayBundleTracer
from rbvk.layouts import CONSTANTS
from rbvk.passes.bundle_splat import SplatPoints, splat_raster
from tests.gpu.bundle_lists import EPS32, read_tile
from tests.gi.scenes import quad
from tests.reference.raycast import random_scene
from tests.reference.splats import AMBIGUOUS, REACH, splat_reference

pytestmark = pytest.mark.gpu
RES = 64
BLOCK = 16


def unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def hard_scene(rng):
    """Random triangles, 40 triangles of 1 mm (a pixel is ~6 cm) and a 2 mm thin wall
    whose two sides face away from each other."""
    tiny = rng.uniform(-0.8, 0.8, (40, 1, 3)) + rng.uniform(-5e-4, 5e-4, (40, 3, 3))
    front = quad([0.0, 0.0, 0.3], [0.6, 0.0, 0.0], [0.0, 0.6, 0.0])
    back = quad([0.0, 0.0, 0.298], [0.0, 0.6, 0.0], [0.6, 0.0, 0.0])  # swapped axes: opposite winding
    return np.concatenate([random_scene(rng, 60, size=0.4), tiny, front, back])


def splat_tracer(device, commands, tris, count, rng, coverage=3.0, resolution=RES):
    geometry = BundleGeometry(device, commands, tris)
    local = np.asarray(tris, np.float64) - geometry.center
    points = SplatPoints.sample(local, count, 2 * geometry.radius / resolution, rng, coverage)
    return geometry, local, points, RayBundleTracer(device, geometry, resolution, raster=splat_raster(points))


def check_direction(tracer, local, points, direction, jitter):
    r = tracer.geometry.radius
    ref = splat_reference(local, points.positions, points.triangles, points.radius, direction, r, RES, r, jitter)
    sure, unsure = ref.margin < -AMBIGUOUS, np.abs(ref.margin) <= AMBIGUOUS

    tracer.set_direction(direction, jitter)
    blocks = tracer.count_blocks().astype(np.int64)
    nb = RES // BLOCK
    block_of = (ref.y // BLOCK) * nb + ref.x // BLOCK
    lo = np.bincount(block_of[sure], minlength=nb * nb).reshape(nb, nb)
    hi = lo + np.bincount(block_of[unsure], minlength=nb * nb).reshape(nb, nb)
    assert np.all((lo <= blocks) & (blocks <= hi)), "per-block fragment counts differ from numpy"

    tiles = list(tracer.trace(direction, jitter))
    assert len(tiles) == 1
    # The append merges a splat into its pixel's last one when their planes meet the ray
    # within SPLAT_MERGE_PIXELS pixels with the same facing: at most the count, and about
    # one node per covered (pixel, surface).
    pairs = np.unique(np.stack([ref.y[sure], ref.x[sure], ref.prim[sure]]), axis=1)
    assert tiles[0].fragments <= hi.sum()
    print(f"fragments: counted {lo.sum()}, appended {tiles[0].fragments}, (pixel, triangle) pairs {pairs.shape[1]}")
    assert tiles[0].fragments <= 1.5 * pairs.shape[1] < 0.75 * lo.sum()

    # The walked lists, pixels within float32 rounding of a rim aside.
    chunks, _ = read_tile(tiles[0])
    gx, gy, gdepth, gprim, gface = (np.concatenate(a) for a in zip(*chunks))
    ambiguous = np.zeros((RES, RES), bool)
    ambiguous[ref.y[unsure], ref.x[unsure]] = True
    keep = ~ambiguous[gy, gx]
    gx, gy, gdepth, gprim, gface = gx[keep], gy[keep], gdepth[keep], gprim[keep], gface[keep]
    rk = sure & ~ambiguous[ref.y, ref.x]
    rkeys, first = np.unique(np.stack([ref.y[rk], ref.x[rk], ref.prim[rk]], 1), axis=0, return_index=True)
    rdepth, rface = ref.depth[rk][first], ref.facing[rk][first]
    n = np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0])
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    d = unit(direction)
    # float32 ray-plane depth: a few ulps of the radius times the plane's condition
    depth_tol = 16 * EPS32 * r * (1.0 + np.abs(n).sum(1) / np.abs(n @ d))

    # every node is a fragment numpy finds, with its depth and facing
    g = np.stack([gy, gx, gprim], 1)
    at = np.searchsorted(rkeys.view([("", rkeys.dtype)] * 3).ravel(), g.view([("", g.dtype)] * 3).ravel())
    at = np.minimum(at, len(rkeys) - 1)
    assert np.array_equal(rkeys[at], g), "a node numpy's discs do not put there"
    assert np.array_equal(gface, rface[at])
    assert np.all(np.abs(gdepth - rdepth[at]) <= depth_tol[gprim]), "node depth differs from numpy"
    # every fragment numpy finds is a node, or merged into one of its pixel's nodes
    merge = CONSTANTS["SPLAT_MERGE_PIXELS"] * 2 * r / RES
    pixel_of_node = gy * RES + gx
    order = np.argsort(pixel_of_node, kind="stable")
    starts = np.searchsorted(pixel_of_node[order], rkeys[:, 0] * RES + rkeys[:, 1], side="left")
    ends = np.searchsorted(pixel_of_node[order], rkeys[:, 0] * RES + rkeys[:, 1], side="right")
    merged = 0
    for k in range(len(rkeys)):
        nodes = order[starts[k]:ends[k]]
        if np.any(gprim[nodes] == rkeys[k, 2]):
            continue
        near = (gface[nodes] == rface[k]) & (np.abs(gdepth[nodes] - rdepth[k]) <= merge + depth_tol[rkeys[k, 2]])
        assert near.any(), f"numpy's fragment {rkeys[k]} is neither a node nor merged into one"
        merged += 1
    return len(rkeys), merged, int(ambiguous.sum())


@pytest.mark.parametrize("seed", [0, 1])
def test_splat_lists_match_numpy(device, commands, seed):
    rng = np.random.default_rng(seed)
    tris = hard_scene(rng)
    geometry, local, points, tracer = splat_tracer(device, commands, tris, 3000, rng)
    with geometry, tracer:
        assert points.radius <= REACH * 2 * geometry.radius / RES
        wall = unit([0.0, 0.0, 1.0])
        grazing = unit(np.array([1.0, 0.3, 0.0]) + 0.035 * wall)  # 2 degrees off the thin wall's plane
        for direction, jitter in ((unit([0.3, -0.5, 0.8]), (0.25, -0.4)), (grazing, (0.0, 0.0)),
                                  (-wall, (-0.3, 0.1))):
            matched, merged, skipped = check_direction(tracer, local, points, direction, jitter)
            print(f"direction {np.round(direction, 3)}: {matched} (pixel, triangle) pairs match, {merged} of "
                  f"them merged into another surface's node, {skipped} pixels within rounding of a rim skipped")
            assert matched > 300 and skipped < 0.01 * RES * RES


def test_thin_wall_sides_both_listed_with_opposite_facing(device, commands):
    """Along the wall's normal, each covered pixel holds the front side's node(s) in front of
    the back side's, 2 mm apart, facing flags opposite."""
    rng = np.random.default_rng(5)
    front = quad([0.0, 0.0, 0.3], [0.6, 0.0, 0.0], [0.0, 0.6, 0.0])
    back = quad([0.0, 0.0, 0.298], [0.0, 0.6, 0.0], [0.6, 0.0, 0.0])
    tris = np.concatenate([front, back])
    geometry, local, points, tracer = splat_tracer(device, commands, tris, 4000, rng, coverage=5.0)
    with geometry, tracer:
        (tile,) = tracer.trace(unit([0.0, 0.0, -1.0]))
        centres = tile.frame.pixel_ray_origins(0.0).reshape(-1, 3)
        chunks, _ = read_tile(tile)
        x, y, depth, prim, face = (np.concatenate(a) for a in zip(*chunks))
    key = y * RES + x
    side = prim // 2  # 0: the front (+z) side's two triangles, 1: the back's
    both = np.zeros(RES * RES, np.int64)
    np.bitwise_or.at(both, key, 1 << side)
    # away from the edges (where one side's discs may reach further than the other's), both
    # sides are listed nearly everywhere: coverage 5 leaves exp(-5) = 0.7 % holes a side
    interior = np.all(np.abs(centres[:, :2]) < 0.6 - points.radius, axis=1)
    assert np.count_nonzero(both[interior] == 3) > 0.97 * np.count_nonzero(interior)
    assert np.array_equal(face, side == 0)  # the ray (-z) meets the front side's front, the back side's back
    # front to back: every front-side node before every back-side node of its pixel, 2 mm apart
    order = np.lexsort((np.arange(len(key)), key))  # read_tile's order within a pixel is list order
    k, sd, dp = key[order], side[order], depth[order]
    same = k[1:] == k[:-1]
    assert not np.any(same & (sd[1:] < sd[:-1])), "a back-side node listed before a front-side one"
    step = same & (sd[1:] > sd[:-1])
    assert np.allclose(dp[1:][step] - dp[:-1][step], 0.002, atol=1e-5)
    # nodes of one side share its plane (the two coplanar triangles' discs overlap on the diagonal)
    assert np.all(np.abs(dp[1:][same & ~step] - dp[:-1][same & ~step]) < 1e-5)


def test_tiled_splats_give_the_untiled_lists(device, commands):
    """A node cap that forces tiling (the seed's multi-pass tiling) changes nothing."""
    from tests.gpu.bundle_lists import collect

    rng = np.random.default_rng(7)
    tris = hard_scene(rng)
    geometry, local, points, tracer = splat_tracer(device, commands, tris, 3000, rng)
    direction = unit([0.2, 0.9, -0.4])
    with geometry, tracer:
        whole = collect(tracer, direction)
        with RayBundleTracer(device, geometry, RES, max_nodes=int(tracer.count_blocks().sum()) // 2,
                             raster=splat_raster(points)) as tiled_tracer:
            tiled = collect(tiled_tracer, direction)
    assert whole.tiles == 1 and tiled.tiles > 1
    # the same surfaces at the same depths in every pixel. The merge compares a splat with
    # the node its pixel's list ends in when it arrives, and the GPU's append order varies
    # from run to run: which of two coplanar triangles keeps the node, and whether a splat
    # arriving after another surface's leaves an exact duplicate, are not fixed, so ids and
    # duplicates are left out
    def surfaces(lists):
        rows = np.stack([lists.x, lists.y, lists.front_facing, np.round(lists.depth, 5)], axis=1).astype(np.float64)
        return np.unique(rows, axis=0)
    a, b = surfaces(whole), surfaces(tiled)
    assert a.shape == b.shape and np.array_equal(a, b)
