"""Imperfect shadow maps against numpy ray casting: VPLs on the walls of an open box with
a floating occluder, visibility of points on every surface, reported as a
misclassification rate with a bound."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.layouts import VPL
from rbvk.passes.ism import ImperfectShadowMaps
from rbvk.render.gi.points import sample_surface_points, triangle_normals
from tests.gi.scenes import floor, quad
from tests.reference.visibility import segments_blocked

pytestmark = pytest.mark.gpu


def occluder_scene() -> np.ndarray:
    """A 2 m floor, a back and a left wall, and a 0.8 m plate floating 0.5 m up."""
    return np.concatenate([
        floor(),
        quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        quad([-1.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        quad([0.1, 0.5, 0.1], [0.4, 0.0, 0.0], [0.0, 0.0, 0.4]),
    ])


def _vpls_on(rng, count):
    """VPLs on the back wall (+z normal) and the left wall (+x normal), above the plate."""
    out = VPL.zeros(count)
    half = count // 2
    out["position"][:half, :3] = np.stack([rng.uniform(-0.9, 0.9, half), rng.uniform(0.6, 1.9, half),
                                           np.full(half, -1.0)], 1)
    out["normal"][:half, :3] = [0.0, 0.0, 1.0]
    rest = count - half
    out["position"][half:, :3] = np.stack([np.full(rest, -1.0), rng.uniform(0.6, 1.9, rest),
                                           rng.uniform(-0.9, 0.9, rest)], 1)
    out["normal"][half:, :3] = [1.0, 0.0, 0.0]
    out["flux"][:, :3] = 1.0
    return out


def _misclassification(device, commands, points_for_maps, tris, rng, point_radius=0.0):
    vpls = _vpls_on(rng, 64)
    receivers, receiver_tris = sample_surface_points(tris, 400, rng, return_triangles=True)
    normals = triangle_normals(tris)[receiver_tris]
    vi, ri = np.meshgrid(np.arange(len(vpls)), np.arange(len(receivers)), indexing="ij")
    vi, ri = vi.ravel(), ri.ravel()
    a, b = vpls["position"][vi, :3].astype(np.float64), receivers[ri]
    in_front = np.einsum("nk,nk->n", b - a, vpls["normal"][vi, :3]) > 1e-3 * np.linalg.norm(b - a, axis=1)
    vi, ri, a, b = vi[in_front], ri[in_front], a[in_front], b[in_front]
    truth = ~segments_blocked(a, b, tris)
    with ImperfectShadowMaps(device, commands, points_for_maps, len(vpls), 64, point_radius=point_radius) as ism:
        ism.run(vpls)
        got = ism.visibility(b, normals[ri], vi) > 0.5
        maps = ism.maps()
    return float(np.mean(got != truth)), truth, got, maps


@pytest.mark.parametrize("footprint", [0.0, 1.0], ids=["texel_splats", "disc_splats"])
def test_ism_visibility_matches_ray_casting(device, commands, footprint):
    rng = np.random.default_rng(3)
    tris = occluder_scene()
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1).sum()
    radius = footprint * np.sqrt(area / (np.pi * 16384))  # the disc each of the 16384 points stands for
    rate, truth, got, maps = _misclassification(device, commands, sample_surface_points(tris, 16384, rng), tris, rng,
                                                radius)
    assert 0.15 < truth.mean() < 0.95  # both classes are well represented
    assert (~truth).sum() > 1500
    print(f"ISM misclassification {rate:.4f} over {len(truth)} pairs; "
          f"missed occlusion {np.mean(got[~truth]):.4f}, false occlusion {np.mean(~got[truth]):.4f}")
    assert rate < 0.04  # measured 0.021 on lavapipe
    assert np.isfinite(maps).mean() > 0.75  # pull-push filled the disc (and corners) of the maps


def test_ism_without_the_occluder_points_misses_its_shadow(device, commands):
    """The bound above is not loose: maps splatted without the plate's points leak light."""
    rng = np.random.default_rng(3)
    tris = occluder_scene()
    rate, truth, got, _ = _misclassification(device, commands, sample_surface_points(tris[:6], 16384, rng), tris, rng)
    print(f"ISM misclassification without the occluder's points {rate:.4f}")
    assert rate > 0.08  # measured 0.111, against 0.021 with them


def _pull_push(splat: np.ndarray) -> np.ndarray:
    """numpy pull-push of one map: pull = mean of the non-empty children, push = an empty
    texel takes its parent's value."""
    levels = [splat.astype(np.float64)]
    while len(levels[-1]) > 1:
        fine = levels[-1]
        blocks = fine.reshape(len(fine) // 2, 2, len(fine) // 2, 2).transpose(0, 2, 1, 3).reshape(len(fine) // 2,
                                                                                                 len(fine) // 2, 4)
        finite = np.isfinite(blocks)
        count = finite.sum(axis=2)
        total = np.where(finite, blocks, 0.0).sum(axis=2)
        levels.append(np.where(count > 0, total / np.maximum(count, 1), np.inf))
    for level in range(len(levels) - 2, -1, -1):
        parent = np.repeat(np.repeat(levels[level + 1], 2, axis=0), 2, axis=1)
        levels[level] = np.where(np.isfinite(levels[level]), levels[level], parent)
    return levels[0]


def test_pull_push_matches_numpy_and_splats_are_nearest_points(device, commands):
    rng = np.random.default_rng(11)
    tris = occluder_scene()
    points = sample_surface_points(tris, 3000, rng)  # sparse: many holes to fill
    vpls = _vpls_on(rng, 4)
    with ImperfectShadowMaps(device, commands, points, len(vpls), 32) as ism:
        ism.run(vpls)
        splats = ism.splats.read(commands, np.float32, 4 * 32 * 32).reshape(4, 32, 32)
        maps = ism.maps()
        assert ism.atlas(2).shape == (64, 64)
    for v in range(4):
        assert np.isinf(splats[v]).mean() > 0.2
        np.testing.assert_allclose(maps[v], _pull_push(splats[v]), rtol=1e-6)
    # each splat is the distance of some scene point in front of the VPL
    p, n = vpls["position"][0, :3].astype(np.float64), vpls["normal"][0, :3].astype(np.float64)
    d = np.linalg.norm(points - p, axis=1)
    front = (points - p) @ n > 1e-6 * d  # not the VPL's own wall
    stored = splats[0][np.isfinite(splats[0])]
    assert np.all(np.min(np.abs(stored[:, None] - d[front][None, :]), axis=1) < 1e-5)
    assert np.isclose(stored.min(), d[front].min(), rtol=1e-6)


def test_point_stride_gives_each_map_its_own_point_subset(device, commands):
    rng = np.random.default_rng(12)
    points = sample_surface_points(occluder_scene(), 2000, rng)
    vpls = _vpls_on(rng, 4)
    with ImperfectShadowMaps(device, commands, points, len(vpls), 32, point_stride=2) as ism:
        ism.run(vpls)
        splats = ism.splats.read(commands, np.float32, 4 * 32 * 32).reshape(4, 32, 32)
    for v in range(4):
        p, n = vpls["position"][v, :3].astype(np.float64), vpls["normal"][v, :3].astype(np.float64)
        d = np.linalg.norm(points - p, axis=1)
        front = ((points - p) @ n > 1e-6 * d) & (np.arange(len(points)) % 2 == v % 2)
        stored = splats[v][np.isfinite(splats[v])]
        assert np.all(np.min(np.abs(stored[:, None] - d[front][None, :]), axis=1) < 1e-5)  # only its subset
        assert np.isclose(stored.min(), d[front].min(), rtol=1e-6)
