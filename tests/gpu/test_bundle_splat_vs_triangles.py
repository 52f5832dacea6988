"""Imperfect ray-bundles (point splats) against the triangles' bundles of the same scene
(a box room with a block, a 2 mm thin wall and an edge-on-ish sliver): per pixel, the
first surface each sees. The points differ in two ways, each with its expected law:

- holes: the first surface missed, so the pixel sees what lies behind it. Points uniform
  over the area are a Poisson process, so a pixel is a hole of a flat surface with the
  Boolean model's probability exp(-coverage), whatever the point count N; near a
  silhouette fewer discs reach it, a band as wide as the disc radius r;
- bleed: a disc past a surface's edge hides what is behind, also in a band of width r,
  and r = sqrt(coverage A / (pi N)) halves when N is 4x.
"""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.directions import bundle_directions
from rbvk.bundle.geometry import BundleGeometry
from rbvk.bundle.tracer import RayBundleTracer
from rbvk.layouts import CONSTANTS
from rbvk.passes.bundle_splat import SplatPoints, splat_raster
from tests.gi.scenes import quad

pytestmark = pytest.mark.gpu
NONE, PRIM = CONSTANTS["NODE_NONE"], CONSTANTS["PRIM_MASK"]
RES = 128


def box_room():
    """Quads (two triangles each, so surface = triangle // 2): a 2 m room's floor,
    ceiling, back and side walls, a block face, and a 2 mm thin wall seen nearly edge-on."""
    return np.concatenate([
        quad([0, 0, 0], [1, 0, 0], [0, 0, -1]), quad([0, 2, 0], [1, 0, 0], [0, 0, 1]),
        quad([0, 1, -1], [1, 0, 0], [0, 1, 0]), quad([-1, 1, 0], [0, 0, 1], [0, 1, 0]),
        quad([1, 1, 0], [0, 1, 0], [0, 0, 1]), quad([0.3, 0.6, 0.2], [0.3, 0, 0], [0, 0.6, 0]),
        quad([-0.4, 0.5, -0.3], [0, 0.5, 0], [0.002, 0, 0.3]),
        quad([-0.4, 0.5, -0.302], [0.002, 0, 0.3], [0, 0.5, 0])])


def first_surfaces(tracer, directions):
    """Per direction and pixel, the first node's depth (nan: empty) and surface (-1)."""
    out = []
    for d in directions:
        (tile,) = tracer.trace(d)
        heads, nodes = tile.read()
        h = heads.ravel()
        depth, surface = np.full(h.shape, np.nan), np.full(h.shape, -1)
        hit = h != NONE
        depth[hit] = nodes["depth"][h[hit]]
        surface[hit] = (nodes["prim_facing"][h[hit]] & PRIM) // 2
        out.append((depth, surface))
    return out


def compare(reference, points, pixel):
    """(holes, bleed) as fractions of the pixels the triangles cover: first hit further
    along (or none), and first hit in front of the triangles' (or where they have none)."""
    covered = holes = bleed = 0
    for (rd, _), (pd, _) in zip(reference, points):
        hit = ~np.isnan(rd)
        far_r, far_p = np.nan_to_num(rd, nan=1e30), np.nan_to_num(pd, nan=1e30)  # empty: infinitely far
        agree = np.abs(far_p - far_r) < 2 * pixel
        covered += hit.sum()
        holes += (hit & ~agree & (far_p > far_r)).sum()
        bleed += (~agree & (far_p < far_r)).sum()
    return holes / covered, bleed / covered


@pytest.fixture(scope="module")
def room(device, commands):
    tris = box_room()
    with BundleGeometry(device, commands, tris) as geometry:
        directions = bundle_directions(8, 1)
        with RayBundleTracer(device, geometry, RES) as tracer:
            reference = first_surfaces(tracer, directions)

        def splats(count, coverage=3.0, seed=0):
            points = SplatPoints.sample(tris - geometry.center, count, 2 * geometry.radius / RES,
                                        np.random.default_rng(seed), coverage)
            with RayBundleTracer(device, geometry, RES, raster=splat_raster(points)) as tracer:
                return compare(reference, first_surfaces(tracer, directions), 2 * geometry.radius / RES), points

        yield splats, 2 * geometry.radius / RES


def test_bleed_shrinks_with_the_disc_radius_and_holes_tend_to_the_boolean_model(room):
    splats, pixel = room
    rows = []
    for count in (4096, 16384, 65536):
        (holes, bleed), points = splats(count)
        rows.append((count, points.radius / pixel, holes, bleed))
        print(f"N {count}: r {points.radius / pixel:.2f} px, holes {holes:.4f} (exp(-3) = {np.exp(-3):.4f}), "
              f"bleed {bleed:.4f}")
    for (_, _, h0, b0), (_, _, h1, b1) in zip(rows, rows[1:]):
        assert 0.35 < b1 / b0 < 0.65  # r halves: the edge bands halve
        assert h1 <= h0 + 0.002  # the silhouettes' share of holes shrinks too
    holes = rows[-1][2]
    assert abs(holes - np.exp(-3.0)) < 0.006  # r = 0.65 px: the silhouette band is small beside 5 %


def test_holes_follow_the_coverage(room):
    splats, _ = room
    for coverage in (1.5, 4.0):
        (holes, _), _ = splats(65536, coverage, seed=1)
        print(f"coverage {coverage}: holes {holes:.4f}, exp(-coverage) = {np.exp(-coverage):.4f}")
        assert abs(holes / np.exp(-coverage) - 1.0) < 0.15
