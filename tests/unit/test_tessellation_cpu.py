"""The CPU side of displacement (rbvk.bundle.tessellation) against hand-worked answers."""
from __future__ import annotations

import numpy as np

from rbvk.bundle import tessellation as cpu
from rbvk.bundle.geometry import Displacement, draw_ranges


def test_linear_clamp_to_edge_sampling():
    h = np.array([[0.0, 1.0], [2.0, 3.0]])  # rows: v, columns: u
    uv = np.array([[0.25, 0.25], [0.75, 0.25], [0.5, 0.5], [0.0, 0.0], [1.0, 1.0], [0.5, 0.25]])
    # texel centres at 0.25 and 0.75; outside them the edge texel's value (clamp to edge)
    np.testing.assert_allclose(cpu.sample_height(h, uv), [0.0, 1.0, 1.5, 0.0, 3.0, 0.5])


def test_uniform_grid_pretessellation_covers_the_displaced_triangle():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    n = np.broadcast_to([0.0, 0, 1], tri.shape).copy()
    uv = tri[..., :2].copy()
    disp = Displacement(n, uv, np.full((4, 4), 0.5), scale=0.2)
    micro, parent, bary = cpu.pretessellate(tri, n, uv, disp, 5)
    assert micro.shape == (25, 3, 3) and np.all(parent == 0)
    np.testing.assert_allclose(micro[..., 2], 0.1)  # all corners lifted by 0.2 * 0.5
    area = 0.5 * np.linalg.norm(np.cross(micro[:, 1] - micro[:, 0], micro[:, 2] - micro[:, 0]), axis=1)
    np.testing.assert_allclose(area.sum(), 0.5)
    assert np.all(np.cross(micro[:, 1] - micro[:, 0], micro[:, 2] - micro[:, 0])[:, 2] > 0)  # input winding
    np.testing.assert_allclose(np.einsum("kci,kij->kcj", bary, tri[parent]), micro - [0, 0, 0.1], atol=1e-12)


def test_gpu_triangle_count_of_the_ring_pattern():
    # level 1: the patch itself; 2: six around the centre; 3: 12 in the ring + 1 inside
    assert [cpu.gpu_triangle_count(k) for k in (1, 2, 3, 4)] == [1, 6, 13, 24]


def test_surface_frames_of_a_ramp():
    """z = s u on a unit right triangle: normal (-s, 0, 1) / norm, stretch sqrt(1 + s^2)."""
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    n = np.broadcast_to([0.0, 0, 1], tri.shape).copy()
    u = (np.arange(64) + 0.5) / 64
    disp = Displacement(n, tri[..., :2].copy(), np.broadcast_to(u, (64, 64)).copy(), scale=0.5)
    b = np.array([[0.5, 0.25, 0.25], [0.2, 0.3, 0.5]])
    p, normal, stretch = cpu.surface_frames(np.repeat(tri, 2, 0), np.repeat(n, 2, 0), np.repeat(disp.uvs, 2, 0), b,
                                            disp, 0.01)
    np.testing.assert_allclose(p[:, 2], 0.5 * b[:, 1], atol=1e-9)
    np.testing.assert_allclose(normal, np.broadcast_to([-0.5, 0, 1] / np.sqrt(1.25), (2, 3)), atol=1e-9)
    np.testing.assert_allclose(stretch, np.sqrt(1.25), atol=1e-9)


def test_level_keeps_displaced_micro_edges_within_a_pixel():
    tri = np.array([[[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]])
    uv = tri[..., :2].copy()
    flat = Displacement(np.zeros(tri.shape), uv, np.zeros((2, 2)), scale=0.0)
    assert cpu.tessellation_level(tri, uv, flat, 0.1, 64.0) == (15.0, np.sqrt(2) / 15)  # ceil(sqrt 2 / 0.1)
    steep = Displacement(np.zeros(tri.shape), uv, np.array([[0.0, 1.0], [0.0, 1.0]]), scale=1.0)
    level, edge = cpu.tessellation_level(tri, uv, steep, 0.1, 64.0)
    # slope 2 per unit uv (one texel step over half the map), world = uv: stretch sqrt(5)
    assert level == np.ceil(np.sqrt(2) * np.sqrt(5) / 0.1) and edge <= 0.1
    assert cpu.tessellation_level(tri, uv, steep, 0.001, 64.0)[0] == 64.0  # capped


def test_smooth_normals_of_an_octahedron_point_along_the_axes():
    v = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    faces = [(0, 1, 2), (1, 3, 2), (3, 4, 2), (4, 0, 2), (1, 0, 5), (3, 1, 5), (4, 3, 5), (0, 4, 5)]
    tris = v[np.array(faces)]
    normals = cpu.smooth_normals(tris, np.zeros(len(tris), int))
    np.testing.assert_allclose(normals, tris, atol=1e-12)  # unit corners: the normal is the position


def test_draw_ranges_split_runs():
    runs = draw_ranges(np.array([True, True, False, True, False, False]))
    assert [(r.start, r.count, r.displaced, r.first_displaced) for r in runs] == [
        (0, 2, True, 0), (2, 1, False, 2), (3, 1, True, 2), (4, 2, False, 3)]
