"""Bundle frame convention, bounding sphere, and the CPU reference ray-bundle.

The reference raycast (tests/reference/raycast.py) is checked against a brute-force
per-ray Moller-Trumbore intersection written independently here.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rbvk.bundle.directions import bundle_directions
from rbvk.bundle.frame import BundleFrame, bounding_sphere, make_frame
from tests.reference.raycast import (
    Fragment,
    closed_mesh_icosphere,
    random_scene,
    reference_bundle,
    reference_neighbours,
)

AXES = np.eye(3)
TIE_DIRECTIONS = [
    [0, 0, 1], [0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, 1, 0],
    [1, 1, 0], [1, 1, 1], [-1, 1, -1], [0, 1, 1], [3, -3, 1],
]


def _all_test_directions() -> np.ndarray:
    ties = np.array(TIE_DIRECTIONS, dtype=float)
    ties /= np.linalg.norm(ties, axis=1, keepdims=True)
    return np.concatenate([ties, bundle_directions(200, seed=1)])


def _frame(direction, center=(0.0, 0.0, 0.0), radius=1.0, resolution=8) -> BundleFrame:
    return make_frame(direction, center, radius, resolution)


# -- basis ------------------------------------------------------------------------------


@pytest.mark.parametrize("d", _all_test_directions())
def test_basis_is_right_handed_orthonormal(d: np.ndarray) -> None:
    f = _frame(d)
    b = f.basis
    np.testing.assert_allclose(b @ b.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(np.cross(f.u, f.v), f.direction, atol=1e-15)
    assert np.linalg.det(b) == pytest.approx(1.0, abs=1e-14)
    # within an ulp: platforms round the normalisation differently (seen on the H100 host)
    np.testing.assert_allclose(f.direction, d / np.linalg.norm(d), rtol=0, atol=4e-16)


@pytest.mark.parametrize(
    ("d", "u", "v"),
    [
        # smallest |d_i| tie between x and y -> a = e_x
        ([0, 0, 1], [0, -1, 0], [1, 0, 0]),
        ([0, 0, -1], [0, 1, 0], [1, 0, 0]),
        # tie between y and z -> a = e_y
        ([1, 0, 0], [0, 0, -1], [0, 1, 0]),
        # tie between x and z -> a = e_x
        ([0, 1, 0], [0, 0, 1], [1, 0, 0]),
    ],
)
def test_basis_axis_choice(d, u, v) -> None:
    f = _frame(d)
    np.testing.assert_allclose(f.u, u, atol=1e-15)
    np.testing.assert_allclose(f.v, v, atol=1e-15)


def test_basis_uses_axis_of_smallest_component() -> None:
    d = np.array([0.5, -0.1, 0.8])
    f = _frame(d)
    d = d / np.linalg.norm(d)
    expected_u = np.cross(AXES[1], d)
    np.testing.assert_allclose(f.u, expected_u / np.linalg.norm(expected_u), atol=1e-15)
    np.testing.assert_allclose(f.v, np.cross(d, f.u), atol=1e-15)


# -- validation ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(direction=[0, 0, 0]),
        dict(direction=[np.nan, 0, 1]),
        dict(direction=[0, 1]),
        dict(radius=0.0),
        dict(radius=-1.0),
        dict(radius=np.inf),
        dict(resolution=0),
        dict(resolution=2.5),
        dict(center=[0, 0]),
        dict(center=[0, np.inf, 0]),
    ],
)
def test_make_frame_rejects_bad_input(kwargs) -> None:
    args = dict(direction=[0, 0, 1], center=[0, 0, 0], radius=1.0, resolution=4) | kwargs
    with pytest.raises(ValueError):
        make_frame(**args)


def test_make_frame_normalises_direction() -> None:
    f = make_frame([0, 0, 5], [0, 0, 0], 1.0, 4)
    np.testing.assert_array_equal(f.direction, [0, 0, 1])


def test_frame_requires_unit_direction() -> None:
    with pytest.raises(ValueError, match="unit"):
        BundleFrame(direction=np.array([0, 0, 1.001]), center=np.zeros(3), radius=1.0, resolution=4)
    # Within 1e-6 of unit is accepted (and renormalised).
    f = BundleFrame(direction=np.array([0, 0, 1 + 5e-7]), center=np.zeros(3), radius=1.0, resolution=4)
    assert np.linalg.norm(f.direction) == pytest.approx(1.0, abs=1e-15)


def test_frame_is_immutable() -> None:
    f = _frame([1, 2, 3])
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.radius = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        f.u[0] = 1.0


# -- pixels and depth ------------------------------------------------------------------


def test_pixel_size_and_centres() -> None:
    f = make_frame([0.2, 0.3, -0.9], [1.0, 2.0, 3.0], 2.0, 4)
    assert f.pixel_size == pytest.approx(1.0)
    np.testing.assert_allclose(f.pixel_centers_1d(), [-1.5, -0.5, 0.5, 1.5])
    centres = f.pixel_centers()
    assert centres.shape == (4, 4, 2)
    for y in range(4):
        for x in range(4):
            expected = (-2.0 + (x + 0.5) * 1.0, -2.0 + (y + 0.5) * 1.0)
            np.testing.assert_allclose(centres[y, x], expected, atol=1e-15)


@pytest.mark.parametrize("d", _all_test_directions()[::20])
def test_point_at_pixel_centre_maps_back(d: np.ndarray) -> None:
    r, res = 3.0, 7
    c = np.array([10.0, -4.0, 2.0])
    f = make_frame(d, c, r, res)
    rng = np.random.default_rng(0)
    for y in range(res):
        for x in range(res):
            s = -r + (x + 0.5) * 2 * r / res
            t = -r + (y + 0.5) * 2 * r / res
            k = rng.uniform(-r, r)
            p = c + s * f.u + t * f.v + k * f.direction
            np.testing.assert_array_equal(f.pixel_of(p), [x, y])
            np.testing.assert_allclose(f.pixel_coords(p), [x + 0.5, y + 0.5], atol=1e-12)
            np.testing.assert_allclose(f.to_frame(p), [s, t, k], atol=1e-12)


def test_pixel_ray_origins() -> None:
    f = make_frame([1, -2, 0.5], [0.5, 0.5, 0.5], 2.0, 5)
    origins = f.pixel_ray_origins()
    assert origins.shape == (5, 5, 3)
    coords = f.to_frame(origins)
    np.testing.assert_allclose(coords[..., :2], f.pixel_centers(), atol=1e-14)
    np.testing.assert_allclose(coords[..., 2], -2.0, atol=1e-14)


def test_depth_convention() -> None:
    c = np.array([1.0, 2.0, 3.0])
    f = make_frame([1, 1, 0], c, 2.0, 4)
    for k in (-2.0, -0.5, 0.0, 1.25, 2.0):
        p = c + k * f.direction
        assert f.depth(p) == pytest.approx(k)
        np.testing.assert_allclose(f.to_frame(p), [0.0, 0.0, k], atol=1e-15)
    # Rays travel along +d: a point further along the ray is deeper.
    assert f.depth(c + f.direction) > f.depth(c)


def test_to_frame_from_frame_round_trip() -> None:
    f = make_frame([0.3, -0.4, 0.5], [1e4, -2e4, 3e3], 5.0, 16)
    pts = np.random.default_rng(0).normal(size=(10, 4, 3)) + f.center
    assert f.to_frame(pts).shape == (10, 4, 3)
    np.testing.assert_allclose(f.from_frame(f.to_frame(pts)), pts, rtol=0, atol=1e-10)


def test_clip_matrix_matches_vulkan_viewport() -> None:
    r, res = 2.5, 6
    f = make_frame([0.2, 0.7, -0.3], [3.0, -1.0, 4.0], r, res)
    m = f.clip_matrix()
    rng = np.random.default_rng(0)
    p = f.center + rng.uniform(-r, r, size=(50, 3)) / np.sqrt(3)
    ndc = (np.c_[p, np.ones(len(p))] @ m.T)[:, :3]
    framebuffer = (ndc[:, :2] + 1.0) * 0.5 * res  # Vulkan viewport (0, 0, R, R)
    np.testing.assert_allclose(framebuffer, f.pixel_coords(p), atol=1e-12)
    np.testing.assert_allclose(ndc[:, 2], (f.depth(p) / r + 1.0) / 2.0, atol=1e-14)


def test_clip_matrix_front_face_is_vulkan_counter_clockwise() -> None:
    f = make_frame([0.2, 0.7, -0.3], [0.0, 0.0, 0.0], 1.0, 8)
    m = f.clip_matrix()
    for tri in random_scene(np.random.default_rng(1), 50, extent=0.3, size=0.4):
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        xy = ((np.c_[tri, np.ones(3)] @ m.T)[:, :2] + 1.0) * 0.5 * f.resolution
        x, y = xy.T
        # Vulkan spec: a = -1/2 sum x_i y_{i+1} - x_{i+1} y_i; COUNTER_CLOCKWISE: a > 0 is front.
        area = -0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
        assert (area > 0) == (n @ f.direction < 0)


# -- bounding sphere -------------------------------------------------------------------


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_bounding_sphere_contains_all_points(offset: float) -> None:
    rng = np.random.default_rng(0)
    base = np.array([offset, -offset, 0.5 * offset])
    pts = base + rng.uniform(-1.0, 1.0, size=(5000, 3)) * [1.0, 0.1, 3.0]
    pts = np.concatenate([pts, base + [[1.0, 0.1, 3.0], [-1.0, -0.1, -3.0]]])  # box corners
    c, r = bounding_sphere(pts)
    dist = np.linalg.norm(pts - c, axis=1)
    assert np.all(dist < r)
    np.testing.assert_allclose(c, base, atol=1e-9)
    assert r == pytest.approx(np.sqrt(1 + 0.01 + 9), rel=2e-4)
    # Every vertex projects strictly inside the image and the depth range.
    f = make_frame([0.3, 0.2, 0.9], c, r, 64)
    coords = f.to_frame(pts)
    assert np.all(np.abs(coords) < r)


def test_bounding_sphere_accepts_triangles_and_float32() -> None:
    tris = (random_scene(np.random.default_rng(2), 30) + 1e4).astype(np.float32)
    c, r = bounding_sphere(tris)
    assert c.dtype == np.float64
    assert np.all(np.linalg.norm(tris.reshape(-1, 3).astype(np.float64) - c, axis=1) < r)


def test_bounding_sphere_single_point_has_positive_radius() -> None:
    c, r = bounding_sphere([[1e4, 2.0, 3.0]])
    np.testing.assert_array_equal(c, [1e4, 2.0, 3.0])
    assert 0 < r < 1e-3


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((4, 2)), [[0.0, np.nan, 0.0]]])
def test_bounding_sphere_rejects_bad_input(bad) -> None:
    with pytest.raises(ValueError):
        bounding_sphere(bad)


# -- reference raycast vs brute-force Moller-Trumbore ------------------------------------


def _moller_trumbore(origin: np.ndarray, d: np.ndarray, tris: np.ndarray):
    """Ray/triangle intersection against all triangles; returns (hit, t, front) per triangle."""
    v0, v1, v2 = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = v1 - v0, v2 - v0
    pvec = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pvec)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tvec = origin - v0
    bu = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, e1)
    bv = (qvec @ d) * inv
    t = np.einsum("ij,ij->i", e2, qvec) * inv
    hit = ok & (bu >= 0) & (bv >= 0) & (bu + bv <= 1)
    front = np.cross(e1, e2) @ d < 0
    return hit, t, front


def _brute_force(frame: BundleFrame, tris: np.ndarray) -> dict[tuple[int, int], list[Fragment]]:
    r, res = frame.radius, frame.resolution
    d = frame.direction
    out = {}
    for y in range(res):
        for x in range(res):
            s = -r + (x + 0.5) * 2 * r / res
            t = -r + (y + 0.5) * 2 * r / res
            origin = frame.center + s * frame.u + t * frame.v - 2 * r * d  # far behind the scene
            hit, tt, front = _moller_trumbore(origin, d, tris)
            frags = [Fragment(float(tt[i] - 2 * r), int(i), bool(front[i])) for i in np.nonzero(hit)[0]]
            out[(x, y)] = sorted(frags, key=lambda f: (f.depth, f.tri_id))
    return out


def _assert_matches_brute_force(frame: BundleFrame, tris: np.ndarray, depth_tol: float) -> int:
    """Compare reference and brute force on unambiguous pixels; returns how many hits were compared."""
    ref = reference_bundle(frame, tris)
    brute = _brute_force(frame, tris)
    compared = 0
    for (x, y), expected in brute.items():
        if ref.ambiguous[y, x]:
            continue
        got = ref.lists[(x, y)]
        assert [f.tri_id for f in got] == [f.tri_id for f in expected], (x, y)
        assert [f.front_facing for f in got] == [f.front_facing for f in expected], (x, y)
        np.testing.assert_allclose([f.depth for f in got], [f.depth for f in expected], atol=depth_tol)
        compared += len(got)
    assert ref.ambiguous.mean() < 0.2  # the comparison is not vacuous
    return compared


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_reference_matches_moller_trumbore(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tris = random_scene(rng, 150, extent=1.0, size=0.8)
    c, r = bounding_sphere(tris)
    frame = make_frame(rng.normal(size=3), c, r, 16)
    assert _assert_matches_brute_force(frame, tris, depth_tol=1e-12) > 100


def test_reference_matches_moller_trumbore_far_from_origin() -> None:
    rng = np.random.default_rng(5)
    tris = random_scene(rng, 150, extent=1.0, size=0.8) + np.array([1e4, -1e4, 5e3])
    c, r = bounding_sphere(tris)
    frame = make_frame([0.1, -0.7, 0.4], c, r, 16)
    assert _assert_matches_brute_force(frame, tris, depth_tol=1e-9) > 100


def test_reference_matches_on_closed_mesh_along_axis() -> None:
    # Axis-aligned d puts many mesh vertices and edges in special positions.
    tris = closed_mesh_icosphere(1)
    c, r = bounding_sphere(tris)
    assert _assert_matches_brute_force(make_frame([0, 0, 1], c, r, 16), tris, depth_tol=1e-12) > 50


def test_reference_pixel_subset_matches_full_grid() -> None:
    rng = np.random.default_rng(3)
    tris = random_scene(rng, 100, size=0.5)
    c, r = bounding_sphere(tris)
    frame = make_frame([1, 2, 3], c, r, 32)
    full = reference_bundle(frame, tris)
    subset = [(int(x), int(y)) for x, y in rng.integers(0, 32, size=(40, 2))]
    part = reference_bundle(frame, tris, pixels=subset)
    assert set(part.lists) == set(subset)
    for x, y in subset:
        assert part.lists[(x, y)] == full.lists[(x, y)]
        assert part.ambiguous[y, x] == full.ambiguous[y, x]
    assert part.ambiguous.sum() <= len(subset)


# -- reference properties ----------------------------------------------------------------


def test_closed_mesh_is_outward_and_watertight() -> None:
    tris = closed_mesh_icosphere(2)
    assert tris.shape == (320, 3, 3)
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert np.all(np.einsum("ij,ij->i", n, tris.mean(axis=1)) > 0)  # CCW seen from outside
    np.testing.assert_allclose(np.linalg.norm(tris, axis=2), 1.0, atol=1e-15)
    # Watertight: every directed edge appears once and its reverse once.
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]).round(12)
    fwd = {tuple(e.ravel()) for e in edges}
    rev = {tuple(e[::-1].ravel()) for e in edges}
    assert len(fwd) == len(edges) and fwd == rev


@pytest.mark.parametrize("d", [[0, 0, 1], [0.3, -0.5, 0.8]])
def test_closed_mesh_rays_enter_then_leave(d) -> None:
    tris = closed_mesh_icosphere(2)
    c, r = bounding_sphere(tris)
    frame = make_frame(d, c, r, 48)
    ref = reference_bundle(frame, tris)
    st = frame.pixel_centers()
    plane_r = np.hypot(st[..., 0], st[..., 1])
    for (x, y), frags in ref.lists.items():
        if ref.ambiguous[y, x]:
            continue
        if plane_r[y, x] < 0.9:  # inside the mesh's silhouette (inscribed radius > 0.9)
            assert len(frags) == 2
        assert len(frags) in (0, 2)
        if frags:
            assert frags[0].front_facing and not frags[1].front_facing
        if plane_r[y, x] < 0.9:  # well inside, the hits lie on either side of the centre plane
            assert frags[0].depth < 0 < frags[1].depth


def test_edge_on_triangle_gives_no_fragments_but_marks_ambiguity() -> None:
    frame = make_frame([0, 0, 1], [0, 0, 0], 1.0, 8)
    # Contains the direction d: projects to the segment s in [-0.8, 0.8] at t = 0.125,
    # which passes exactly through the row of centres y = 4 (x = 1..6 lie on it).
    tri = frame.from_frame([[[-0.8, 0.125, -0.5], [0.8, 0.125, -0.5], [0.0, 0.125, 0.5]]])
    ref = reference_bundle(frame, tri)
    assert ref.x.size == 0
    assert ref.ambiguous[4, 1:7].all() and ref.ambiguous.sum() == 6


def test_fragments_sorted_by_depth_then_tri_id() -> None:
    frame = make_frame([0, 0, 1], [0, 0, 0], 1.0, 4)
    # Clockwise seen from +z, i.e. normal -z, facing the rays that travel along +z: front.
    big = np.array([[-3, -3, 0.0], [0, 3, 0.0], [3, -3, 0.0]])
    # tri 0 and 2 at the same depth (tie broken by tri_id), tri 1 in front, tri 3 is back-facing.
    tris = np.stack([big, big - [0, 0, 0.5], big, big[::-1] + [0, 0, 0.25]])
    ref = reference_bundle(frame, tris)
    for frags in ref.lists.values():
        assert [f.tri_id for f in frags] == [1, 0, 2, 3]
        assert [f.front_facing for f in frags] == [True, True, True, False]
        np.testing.assert_allclose([f.depth for f in frags], [-0.5, 0.0, 0.0, 0.25])
    assert not ref.ambiguous.any()
    np.testing.assert_array_equal(ref.counts, 4)


def test_neighbours_match_neighbour_indices() -> None:
    rng = np.random.default_rng(4)
    tris = random_scene(rng, 200, size=0.6)
    c, r = bounding_sphere(tris)
    frame = make_frame([0.5, 0.5, -0.2], c, r, 24)
    ref = reference_bundle(frame, tris)
    in_front, behind = ref.neighbour_indices()
    flat = [Fragment(*f) for f in zip(ref.depth.tolist(), ref.tri_id.tolist(), ref.front_facing.tolist())]
    nb = reference_neighbours(ref.lists)
    i = 0
    for y in range(frame.resolution):
        for x in range(frame.resolution):
            for entry in nb[(x, y)]:
                assert entry.fragment == flat[i]
                assert entry.in_front == (flat[in_front[i]] if in_front[i] >= 0 else None)
                assert entry.behind == (flat[behind[i]] if behind[i] >= 0 else None)
                i += 1
    assert i == len(flat) > 100
    assert np.count_nonzero(ref.counts >= 3) > 5  # neighbours in the middle of lists exist
