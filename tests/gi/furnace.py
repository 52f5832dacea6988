"""Closed scenes of uniform albedo for the multi-bounce eye paths, and their answers.

In a closed scene of uniform albedo a lit by a point light of intensity I, all power
reflected lands on some surface again, so the irradiance of bounce b integrated over
every surface is a^b 4 pi I: its area mean is a^b 4 pi I / A, whatever the shape (the
furnace argument, for any closed geometry). Inside a sphere (radius R) every point sees
every other with cos_x cos_y / d^2 = 1 / (4 R^2), so bounce b's irradiance is even the same
at every point: a^b I / R^2. `nystrom_bounces` computes the tessellated sphere's values
directly (numpy, no visibility needed in a convex scene)."""
from __future__ import annotations

import numpy as np

from rbvk.usd_io.lights import Light
from tests.gi.scenes import quad


def icosphere(subdivisions: int, radius: float = 1.0) -> np.ndarray:
    """(T, 3, 3) triangles of a subdivided icosahedron, vertices on the sphere."""
    t = (1.0 + 5 ** 0.5) / 2.0
    v = np.array([[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
                  [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], np.float64)
    f = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    tris = v[np.array(f)]
    for _ in range(subdivisions):
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(s, 1) for s in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return radius * tris / np.linalg.norm(tris, axis=2, keepdims=True)


def box_with_plate(half: float = 1.0, gap: float = 0.005) -> np.ndarray:
    """A closed cube |x|, |y|, |z| <= half and, inside it, a thin (zero-thickness, two-sided)
    square plate parallel to the floor, `gap` above it, touching nothing: the hard case of
    eye vertices a few millimetres from another surface, far below a bundle pixel."""
    h = half
    walls = [quad([0, -h, 0], [h, 0, 0], [0, 0, h]), quad([0, h, 0], [h, 0, 0], [0, 0, h]),
             quad([-h, 0, 0], [0, h, 0], [0, 0, h]), quad([h, 0, 0], [0, h, 0], [0, 0, h]),
             quad([0, 0, -h], [h, 0, 0], [0, h, 0]), quad([0, 0, h], [h, 0, 0], [0, h, 0])]
    plate = quad([0.2 * h, -h + gap, 0.1 * h], [0.4 * h, 0, 0], [0, 0, 0.4 * h])
    return np.concatenate(walls + [plate])


def point_light(position, intensity: float, radius: float = 0.01) -> tuple[Light, float]:
    """A treat-as-point SphereLight of radiant intensity `intensity` (W/sr) at `position`
    (UsdLux: I = L pi r^2), and that intensity."""
    m = np.eye(4)
    m[3, :3] = position
    radiance = intensity / (np.pi * radius ** 2)
    return Light("sphere", "/Bulb", "SphereLight", m, np.full(3, radiance), radius=radius, treat_as_point=True), \
        intensity


def surface_points(tris: np.ndarray, per_triangle: int, rng, closed_inward_centre=None, two_sided=()):
    """Stratified random points, `per_triangle` on each triangle (area-weighted: weights
    area / per_triangle), normals facing the inside of the closed scene (towards
    `closed_inward_centre`, or for the triangles in `two_sided` both ways: each point
    twice). Returns position (N, 3), normal (N, 3), weight (N,)."""
    pos, nrm, wts = [], [], []
    for i, (a, b, c) in enumerate(tris):
        n = np.cross(b - a, c - a)
        area = 0.5 * np.linalg.norm(n)
        n = n / np.linalg.norm(n)
        r1, r2 = rng.random(per_triangle), rng.random(per_triangle)
        s = np.sqrt(r1)
        p = (1 - s)[:, None] * a + (s * (1 - r2))[:, None] * b + (s * r2)[:, None] * c
        sides = (n, -n) if i in two_sided else (n if np.dot(closed_inward_centre - a, n) > 0 else -n,)
        for side in sides:
            pos.append(p)
            nrm.append(np.broadcast_to(side, p.shape))
            wts.append(np.full(per_triangle, area / per_triangle))
    return np.concatenate(pos), np.concatenate(nrm), np.concatenate(wts)


def nystrom_bounces(position, normal, weight, light_position, intensity: float, albedo: float, bounces: int):
    """Irradiance of bounces 0 (direct) .. `bounces` at the points of a convex closed scene
    (every point sees every other): E_0 = I cos / r^2, E_{b+1}(x_i) = a / pi sum_j E_b(x_j)
    cos_i cos_j / d_ij^2 w_j. Returns (bounces + 1, N)."""
    to_light = light_position - position
    r2 = np.einsum("nk,nk->n", to_light, to_light)
    e = [intensity * np.maximum(np.einsum("nk,nk->n", normal, to_light), 0.0) / r2 ** 1.5]
    d = position[None, :, :] - position[:, None, :]  # x_j - x_i
    d2 = np.einsum("ijk,ijk->ij", d, d)
    np.fill_diagonal(d2, np.inf)
    cos_i = np.maximum(np.einsum("ik,ijk->ij", normal, d), 0.0)
    cos_j = np.maximum(-np.einsum("jk,ijk->ij", normal, d), 0.0)
    kernel = cos_i * cos_j / d2 ** 2 * weight[None, :]
    for _ in range(bounces):
        e.append(albedo / np.pi * kernel @ e[-1])
    return np.array(e)
