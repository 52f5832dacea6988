"""The ray-bundle primitive against the independent numpy ray caster, and hard cases."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.directions import bundle_directions
from rbvk.bundle.frame import make_frame
from tests.gpu.bundle_lists import compare, depth_tolerance, trace_gpu
from tests.gpu.displaced_scenes import grid_triangles
from tests.reference.raycast import closed_mesh_icosphere, random_scene, reference_bundle

pytestmark = pytest.mark.gpu


def unit(v):
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


def check_against_reference(device, commands, tris, direction, resolution, **kw):
    gpu = trace_gpu(device, commands, tris, direction, resolution, **kw)
    ref = reference_bundle(gpu.frame, tris)
    compared, problems = compare(gpu, ref, tris)
    assert not problems, problems
    assert gpu.lists_sorted, "a list does not run front to back in (depth, triangle) order"
    return gpu, ref, compared


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_scenes_match_numpy_ray_casting(device, commands, seed):
    rng = np.random.default_rng(seed)
    tris = random_scene(rng, 400, size=0.4)
    for direction in bundle_directions(3, seed):
        gpu, ref, compared = check_against_reference(device, commands, tris, direction, 96)
        assert compared > 0.9 * 96 * 96
        assert len(ref.depth) > 2000, "scene too sparse to be a test"
        assert gpu.max_list >= 4


@pytest.mark.parametrize("order", ["random", "front first", "back first", "ties"])
def test_lists_run_front_to_back_along_each_ray(device, commands, order):
    """Stacked parallel triangles: lists of 40 nodes sorted in depth order by the walk,
    whatever order the raster appended them in (the walk's insertion sort takes a node
    at the list's tail, at its head, or after a scan: each path), ties by triangle id."""
    layers = 40
    base = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    rng = np.random.default_rng(3)
    z = {"random": rng.permutation(layers), "front first": np.arange(layers), "back first": np.arange(layers)[::-1],
         "ties": rng.permutation(layers) // 2 * 2}[order] * 0.01  # triangle id order against depth order
    if order == "ties":  # pairs of coincident triangles: equal depths, sorted by triangle id
        tris = np.stack([base + [0, 0, zi] for zi in z])
        gpu = trace_gpu(device, commands, tris, unit([0.0, 0.0, 1.0]), 32)
        assert gpu.lists_sorted and gpu.max_list == layers
        return
    tris = np.stack([base + [0, 0, zi] for zi in z])
    gpu, ref, _ = check_against_reference(device, commands, tris, unit([0.05, 0.02, 1.0]), 32)
    assert gpu.max_list == layers
    centre = (gpu.x == 16) & (gpu.y == 16)
    assert np.array_equal(gpu.tri_id[centre], np.argsort(z))  # front to back


def test_front_facing_means_ray_meets_the_front_side(device, commands):
    ccw = np.array([[[-1, -1, 0], [1, -1, 0], [0, 1, 0]]], float)  # normal +z
    toward = trace_gpu(device, commands, ccw, unit([0, 0, -1]), 16)  # ray travels -z: meets front
    away = trace_gpu(device, commands, ccw, unit([0, 0, 1]), 16)
    assert toward.front_facing.size > 0 and toward.front_facing.all()
    assert away.front_facing.size > 0 and not away.front_facing.any()


def test_edge_on_triangle_gives_no_fragments(device, commands):
    # d = +z; a triangle in the plane y = 0.3 contains d: zero projected area.
    edge_on = np.array([[[-1, 0.3, -1], [1, 0.3, -1], [0, 0.3, 1]]], float)
    other = np.array([[[-1, -1, 0.5], [1, -1, 0.5], [0, 1, 0.5]]], float)
    gpu = trace_gpu(device, commands, np.concatenate([edge_on, other]), unit([0, 0, 1]), 64)
    assert gpu.tri_id.size > 0
    assert not np.any(gpu.tri_id == 0)


def test_grazing_directions_match_reference(device, commands):
    """Bundles nearly parallel to large faces (1e-3 rad): thin slivers, long edges."""
    tris = closed_mesh_icosphere(2)
    flat = np.array([[[-1, -1, 0], [1, -1, 0], [1, 1, 0]], [[-1, -1, 0], [1, 1, 0], [-1, 1, 0]]], float)
    scene = np.concatenate([tris, flat * 1.5])
    check_against_reference(device, commands, scene, unit([1.0, 0.3, 1e-3]), 128)


def test_closed_mesh_counts_each_ray_twice(device, commands):
    """A watertight sphere: every ray inside the silhouette meets it exactly twice,
    front face first; no fragment doubled or lost along shared edges and vertices."""
    sphere = closed_mesh_icosphere(3)
    for direction in bundle_directions(4, 7):
        gpu = trace_gpu(device, commands, sphere, direction, 128)
        ref = reference_bundle(gpu.frame, sphere)
        counts = gpu.counts
        assert np.all(counts % 2 == 0), "odd count: a shared edge was counted twice or missed"
        inside = (ref.counts == 2) & ~ref.ambiguous
        assert np.all(counts[inside] == 2)
        first = np.ones(gpu.x.size, bool)
        first[1:] = (gpu.x[1:] != gpu.x[:-1]) | (gpu.y[1:] != gpu.y[:-1])
        clear = inside[gpu.y, gpu.x]  # away from edges, where the order is unambiguous
        assert gpu.front_facing[first & clear].all() and not gpu.front_facing[~first & clear].any()


def test_shared_edges_through_pixel_centres(device, commands):
    """A grid of quads whose edges, diagonals and vertices all lie exactly on pixel
    centres: the fill rule must give every covered pixel exactly one fragment."""
    R, radius = 64, 4.0
    step = 2 * radius / R  # 0.125: pixel centres at -4 + (k + 0.5) * 0.125, exact in float32
    # d = +z gives u = (0,-1,0), v = (1,0,0); a plane z = 0 spanning pixel centres 8..56.
    coords = -radius + (np.arange(8, 57, 4) + 0.5) * step
    tris = grid_triangles(coords)
    gpu = trace_gpu(device, commands, tris, unit([0, 0, 1]), R, bounds=(np.zeros(3), radius))
    counts = gpu.counts
    assert counts.max() == 1, "a pixel on a shared edge got two fragments"
    # Every pixel centre strictly inside the grid's outline is covered exactly once,
    # although it lies on an edge, a diagonal or a vertex of the mesh.
    outline = np.zeros_like(counts, bool)
    outline[8:57, 7:56] = True  # pixel centres covered by the grid, its border included
    interior = np.zeros_like(counts, bool)
    interior[9:56, 8:55] = True
    assert np.all(counts[interior] == 1)
    assert not counts[~outline].any()


def test_sub_pixel_triangles(device, commands):
    """Triangles a tenth of a pixel across: only those covering a pixel centre count."""
    rng = np.random.default_rng(5)
    gpu_probe = make_frame([0, 0, 1], np.zeros(3), 1.0, 128)
    tris = random_scene(rng, 20000, size=0.1 * gpu_probe.pixel_size, extent=0.6)
    gpu, ref, compared = check_against_reference(device, commands, tris, unit([0.2, 0.1, 1.0]), 128)
    assert 0 < len(ref.depth) < len(tris)


def test_coplanar_faces_are_both_kept_in_id_order(device, commands):
    tri = np.array([[-1, -1, 0], [1, -1, 0], [0, 1, 0]], float)
    tris = np.stack([tri, tri, tri[::-1]])  # two identical faces and a flipped twin
    gpu = trace_gpu(device, commands, tris, unit([0.1, 0.2, 1.0]), 32)
    counts = gpu.counts
    assert set(np.unique(counts)) <= {0, 3}
    centre = (gpu.x == 16) & (gpu.y == 16)
    ids = list(gpu.tri_id[centre])
    assert sorted(ids) == [0, 1, 2]
    assert ids.index(0) < ids.index(1), "exact depth ties are ordered by triangle id"
    assert np.ptp(gpu.depth[centre]) <= depth_tolerance(gpu.frame, tris, np.array([2]))[0]


@pytest.mark.parametrize("offset", [1e4, -1e4])
def test_scene_far_from_origin_keeps_depth_precision(device, commands, offset):
    """10 km from the origin, a float32 world position resolves ~1 mm; positions are
    centre-relative on the GPU, so depth stays at ~1e-6 m."""
    rng = np.random.default_rng(9)
    tris = random_scene(rng, 300, size=0.4) + np.array([offset, -offset, offset])
    gpu, ref, _ = check_against_reference(device, commands, tris, unit([0.3, -0.4, 0.8]), 96)
    assert np.abs(gpu.depth).max() < gpu.frame.radius  # depths are centre-relative


@pytest.mark.parametrize("resolution", [1, 2, 3, 7])
def test_tiny_bundle_resolutions(device, commands, resolution):
    rng = np.random.default_rng(resolution)
    tris = random_scene(rng, 200, size=0.8)
    check_against_reference(device, commands, tris, unit([0.3, 0.5, -0.8]), resolution)


def test_huge_bundle_resolution(device, commands):
    """R = 4096: one large triangle, 8 M fragments; counts agree with the reference."""
    tri = np.array([[[-1, -1, 0.1], [1, -1, -0.1], [0, 1, 0.0]]])
    gpu = trace_gpu(device, commands, tri, unit([0.0, 0.0, 1.0]), 4096)
    ref = reference_bundle(gpu.frame, tri)
    good = ~ref.ambiguous
    assert np.array_equal(gpu.counts[good], ref.counts[good])
    assert gpu.counts.sum() > 4_000_000


def test_tiling_gives_the_same_lists_as_one_pass(device, commands):
    rng = np.random.default_rng(11)
    tris = random_scene(rng, 600, size=0.5)
    d = unit([0.4, 0.1, 0.9])
    one = trace_gpu(device, commands, tris, d, 256)
    tiled = trace_gpu(device, commands, tris, d, 256, max_nodes=one.depth.size // 5)
    assert one.tiles == 1 and tiled.tiles >= 4
    # Same viewport transform in every tile: identical lists, fill-rule decisions included.
    for field in ("x", "y", "tri_id", "front_facing"):
        assert np.array_equal(getattr(one, field), getattr(tiled, field)), field
    # Depth is interpolated from the framebuffer origin, which a tile moves: equal within
    # the rasterizer's interpolation error bound.
    tol = depth_tolerance(one.frame, tris, one.tri_id)
    assert np.all(np.abs(one.depth - tiled.depth) <= 2 * tol)


def test_node_buffer_is_sized_from_the_count(device, commands):
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from tests.gpu.bundle_lists import collect

    rng = np.random.default_rng(13)
    tris = random_scene(rng, 300, size=0.4)
    with BundleGeometry(device, commands, tris) as geometry, RayBundleTracer(device, geometry, 64) as tracer:
        dirs = bundle_directions(12, 1)
        first = collect(tracer, dirs[0])
        assert tracer.capacity == first.depth.size, "node buffer must be exactly the counted fragments"
        for d in dirs[1:]:
            got = collect(tracer, d)
            ref = reference_bundle(got.frame, tris)
            _, problems = compare(got, ref, tris)
            assert not problems
            assert tracer.capacity >= got.depth.size
        overflowed = [s for s in tracer.stats[1:] if s.counted]
        assert overflowed, "some direction must have outgrown the first count (overflow path)"
        assert tracer.capacity == max(s.fragments for s in tracer.stats)


def test_empty_scene(device, commands):
    gpu = trace_gpu(device, commands, np.zeros((0, 3, 3)), unit([0, 0, 1]), 16)
    assert gpu.depth.size == 0


def test_batched_directions_match_one_at_a_time(device, commands):
    """trace_batch: one count and one build submission for many directions; each
    direction's fragment count equals tracing it alone, and the last one's lists match."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from tests.gpu.bundle_lists import read_tile

    rng = np.random.default_rng(21)
    tris = random_scene(rng, 300, size=0.4)
    dirs = bundle_directions(9, 4)
    with BundleGeometry(device, commands, tris) as geometry, RayBundleTracer(device, geometry, 64) as tracer:
        stats = tracer.trace_batch(dirs)
        assert [s.fragments for s in stats] == [
            trace_gpu(device, commands, tris, d, 64).depth.size for d in dirs]
        assert tracer.capacity == max(s.fragments for s in stats)
        assert all({"clear", "raster_append", "walk", "count"} <= set(s.gpu_ms) for s in stats)
        from rbvk.bundle.tiling import Tile
        from rbvk.bundle.tracer import BundleTile

        last = BundleTile(tracer, tracer.frame, Tile(0, 0, 64, 64), stats[-1].fragments, 0)
        chunks, ordered = read_tile(last)
        assert ordered
        alone = trace_gpu(device, commands, tris, dirs[-1], 64)
        x, y, depth, tri, face = (np.concatenate(a) for a in zip(*chunks))
        order = np.lexsort((tri, depth, x, y))
        assert np.array_equal(tri[order], alone.tri_id) and np.array_equal(face[order], alone.front_facing)


def test_batch_falls_back_to_tiles_when_lists_do_not_fit(device, commands):
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer

    rng = np.random.default_rng(22)
    tris = random_scene(rng, 300, size=0.4)
    dirs = bundle_directions(3, 5)
    expected = [trace_gpu(device, commands, tris, d, 128).depth.size for d in dirs]
    with BundleGeometry(device, commands, tris) as geometry, \
            RayBundleTracer(device, geometry, 128, max_nodes=min(expected) // 4) as tracer:
        stats = tracer.trace_batch(dirs)
        assert [s.fragments for s in stats] == expected
        assert all(s.tiles > 1 for s in stats)


def test_focused_bundle_matches_numpy_ray_casting(device, commands):
    """set_focus aims the image plane at a sub-sphere (a sector of a vast scene): its
    lists are the numpy rays through that smaller plane, and they still hold every
    surface along each ray, beyond the sphere included."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from tests.gpu.bundle_lists import collect

    rng = np.random.default_rng(31)
    tris = random_scene(rng, 500, size=0.4)
    with BundleGeometry(device, commands, tris) as geometry, RayBundleTracer(device, geometry, 96) as tracer:
        centre, radius = geometry.center + np.array([0.3, -0.2, 0.1]) * geometry.radius, 0.35 * geometry.radius
        tracer.set_focus(centre, radius)
        for d in bundle_directions(3, 7):
            got = collect(tracer, d)
            assert got.frame.radius == radius
            ref = reference_bundle(got.frame, tris)
            compared, problems = compare(got, ref, tris)
            assert not problems, problems
            assert compared > 0.9 * 96 * 96 and len(ref.depth) > 1000
            outside = np.abs(got.depth - (centre - geometry.center) @ got.frame.direction) > radius
            assert outside.any(), "rays must keep surfaces beyond the focus sphere"
        tracer.set_focus()
        whole = collect(tracer, bundle_directions(1, 8)[0])
        assert whole.frame.radius == geometry.radius


def test_tiled_batch_keeps_each_directions_jitter(device, commands):
    """Bundles too big for one pass go tile by tile, and keep their sub-pixel jitter
    (the estimators that count hits per texel need it)."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer

    rng = np.random.default_rng(23)
    tris = random_scene(rng, 300, size=0.4)
    dirs = bundle_directions(4, 6)
    jitter = rng.uniform(-0.5, 0.5, (4, 2))
    with BundleGeometry(device, commands, tris, margin=2.0 / 128) as geometry:
        with RayBundleTracer(device, geometry, 128) as tracer:
            one_pass = [s.fragments for s in tracer.trace_batch(dirs, jitter)]
            plain = [s.fragments for s in tracer.trace_batch(dirs)]
        with RayBundleTracer(device, geometry, 128, max_nodes=min(one_pass) // 4) as tracer:
            stats = tracer.trace_batch(dirs, jitter)
    assert all(s.tiles > 1 for s in stats)
    assert [s.fragments for s in stats] == one_pass
    assert one_pass != plain, "the jitter must change what the bundles hit"


def test_batch_builds_without_a_count_while_the_nodes_fit(device, commands):
    """trace_batch after the first: no count pass while the node buffer fits; a batch
    that overflows it is counted and built again, with the exact lists either way."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import OVERFLOW_HEADROOM, RayBundleTracer

    rng = np.random.default_rng(13)
    tris = random_scene(rng, 300, size=0.4)
    dirs = bundle_directions(12, 1)
    alone = [trace_gpu(device, commands, tris, d, 64).depth.size for d in dirs]
    smallest = int(np.argmin(alone))
    with BundleGeometry(device, commands, tris) as geometry, RayBundleTracer(device, geometry, 64) as tracer:
        first = tracer.trace_batch(dirs[smallest:smallest + 1])
        assert first[0].counted and tracer.capacity == alone[smallest]
        grown = tracer.trace_batch(dirs)  # overflows the smallest direction's buffer
        assert all(s.counted for s in grown) and [s.fragments for s in grown] == alone
        # grown with headroom after the overflow, so that the next largest direction fits
        assert tracer.capacity == int(np.ceil(max(alone) * OVERFLOW_HEADROOM))
        again = tracer.trace_batch(dirs)
        assert not any(s.counted for s in again) and [s.fragments for s in again] == alone
        assert again[0].gpu_ms["count"] == 0.0
