"""Texel density per mesh from the resolution error (rbvk.bake.refinement), against the
closed form of one mesh with error and its texel budget (no GPU)."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.refinement import MAX_SCALE, MeshErrors, Refinement, group_scales, scales_meeting
from rbvk.bake.resolution import resolution_error

H, W = 32, 64


def two_meshes(curvature: float):
    """Left half mesh 0 with E = 1 + c y^2 down its rows (constant across its border with
    the gutter, so all its error is curvature), right half mesh 1 flat."""
    y = np.arange(H, dtype=float)
    e = np.ones((H, W, 3))
    e[:, : W // 2] += curvature * y[:, None, None] ** 2
    groups = np.zeros((H, W), np.int64)
    groups[:, W // 2:] = 1
    known = np.ones((H, W), bool)
    known[:, W // 2 - 1: W // 2 + 1] = False  # a gutter between the charts
    return e, groups, known


def scales_of(curvature, goal, budget=10 ** 9):
    e, groups, known = two_meshes(curvature)
    albedo, emission, weight = np.full_like(e, 0.5), np.zeros_like(e), np.ones((H, W))
    before = resolution_error(e, np.zeros_like(e), albedo, emission, weight, known)
    scales, predicted = group_scales(e, np.zeros_like(e), albedo, emission, weight, known,
                                     Refinement(np.where(known, groups, -1), goal, budget))
    return before, scales, predicted, known


def test_the_mesh_with_the_error_gets_finer_to_meet_the_goal():
    """One mesh carries all the error e: its texels s = sqrt(e / goal) times finer meet
    the goal exactly (error ~ h^2), the flat one keeps the default."""
    before, scales, predicted, _ = scales_of(0.002, 5e-5)
    assert before > 1e-4
    assert scales[1] == 1.0
    assert scales[0] == pytest.approx(np.sqrt(before / 5e-5), rel=1e-3)
    assert predicted == pytest.approx(5e-5, rel=1e-3)


def test_no_refinement_below_the_goal_and_the_caps():
    before, scales, predicted, _ = scales_of(0.002, 1.0)
    np.testing.assert_array_equal(scales, 1.0)
    assert predicted == pytest.approx(before)
    # an unreachable goal: MAX_SCALE at most
    _, scales, predicted, _ = scales_of(0.002, 1e-9)
    assert scales[0] == MAX_SCALE and scales[1] == 1.0 and predicted > 1e-9
    # the texel budget binds: mesh 0's texels times s^2 plus mesh 1's within it
    known = two_meshes(0.002)[2]
    texels = known[:, : W // 2].sum(), known[:, W // 2:].sum()
    budget = int(texels[0] * 2.0 ** 2 + texels[1])
    _, scales, _, _ = scales_of(0.002, 1e-9, budget)
    assert texels[0] * scales[0] ** 2 + texels[1] <= budget and scales[0] == pytest.approx(2.0, rel=1e-3)


def test_resample_carries_a_linear_field_between_atlases():
    """A field linear in world position, stored at the texel centres of a coarse atlas,
    read at a 4x finer atlas's texel centres (another chart layout of the same
    triangles: mirrored in u) is the field there (bilinear lookups are exact for linear
    fields), up to the chart border where the coarse lookup clamps."""
    from rbvk.bake.atlas import rasterize_atlas, surface_points
    from rbvk.bake.refinement import resample

    floor = np.array([[[0, 0, 0], [0, 0, 2], [2, 0, 2]], [[0, 0, 0], [2, 0, 2], [2, 0, 0]]], float)
    coarse_uv = floor[..., [0, 2]] / 2 * 0.8 + 0.1
    fine_uv = np.stack([0.9 - floor[..., 0] / 2 * 0.8, floor[..., 2] / 2 * 0.8 + 0.1], axis=-1)
    coarse, fine = rasterize_atlas(floor, coarse_uv, 10, 10), rasterize_atlas(floor, fine_uv, 40, 40)

    def field(atlas):
        ys, xs = np.nonzero(atlas.covered)
        uv = np.stack([(xs + 0.5) / atlas.width, (ys + 0.5) / atlas.height], axis=1)
        p = surface_points(atlas, floor, atlas.texel_triangle[ys, xs], uv)[:, 0, :3]
        out = np.zeros((atlas.height, atlas.width, 3))
        out[ys, xs] = (1 + 0.3 * p[:, 0] - 0.2 * p[:, 2])[:, None]
        return out

    got = resample(field(coarse), coarse, fine)
    want = field(fine)
    ys, xs = np.nonzero(fine.covered)
    inner = (xs >= 6) & (xs < 34) & (ys >= 6) & (ys < 34)  # more than half a coarse texel inside
    np.testing.assert_allclose(got[ys[inner], xs[inner]], want[ys[inner], xs[inner]], atol=1e-9)
    assert np.abs(got[ys, xs] - want[ys, xs]).max() < 0.06  # the border: clamped to the outer texel centres


def test_a_linear_field_up_to_the_chart_border_needs_no_refinement():
    """A field linear across mesh 0's columns, up to its border with the gutter: the
    written gutter continues it (rbvk.bake.textures.with_gutter), so a lookup misses
    nothing anywhere, the estimate is 0 and nothing is refined (when the gutter held the
    border value, its chart-border part had refined the Cornell box's floor)."""
    x = np.arange(W // 2, dtype=float)
    e = np.ones((H, W, 3))
    e[:, : W // 2] += 0.05 * x[None, :, None]
    groups = np.zeros((H, W), np.int64)
    groups[:, W // 2:] = 1
    known = np.ones((H, W), bool)
    known[:, W // 2 - 1: W // 2 + 1] = False
    albedo, emission, weight = np.full_like(e, 0.5), np.zeros_like(e), np.ones((H, W))
    before = resolution_error(e, np.zeros_like(e), albedo, emission, weight, known)
    scales, predicted = group_scales(e, np.zeros_like(e), albedo, emission, weight, known,
                                     Refinement(np.where(known, groups, -1), 1e-6, 10 ** 9))
    assert before == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_array_equal(scales, 1.0)
    assert predicted == pytest.approx(0.0, abs=1e-12)


def test_a_sub_texel_excess_refines_as_h():
    """Mesh 0 carries only an excess the probes measured (its error goes as h: X / s),
    mesh 1 only curvature (S / s^4), each alone: the scales that meet the goal are
    X / goal and (S / goal)^(1/4); together, the one stationary point of texels against
    error, where N_g s_g = lambda (2 S_g / s_g^5 + X_g / (2 s_g^2)) with one lambda."""
    scale = 1.0
    texels = np.array([100.0, 100.0])
    refinement = Refinement(np.zeros((1, 1), np.int64), 0.1, 10 ** 9)
    goal_sum = 0.1 ** 2 * scale
    only_excess = MeshErrors(np.zeros(2), np.zeros(2), texels, scale, np.array([2.5 * goal_sum, 0.0]))
    scales, predicted = scales_meeting(only_excess, refinement)
    assert scales[0] == pytest.approx(2.5, rel=1e-6) and scales[1] == 1.0
    assert predicted == pytest.approx(0.1, rel=1e-6)
    only_curvature = MeshErrors(np.array([0.0, 16 * goal_sum]), np.zeros(2), texels, scale, np.zeros(2))
    scales, _ = scales_meeting(only_curvature, refinement)
    assert scales[0] == 1.0 and scales[1] == pytest.approx(2.0, rel=1e-6)
    both = MeshErrors(np.array([0.0, 16 * goal_sum]), np.zeros(2), texels, scale, np.array([2.5 * goal_sum, 0.0]))
    scales, predicted = scales_meeting(both, refinement)
    assert predicted == pytest.approx(0.1, rel=1e-6)
    lam = texels[0] * scales[0] / (2.5 * goal_sum / (2 * scales[0] ** 2))
    assert texels[1] * scales[1] == pytest.approx(lam * 2 * 16 * goal_sum / scales[1] ** 5, rel=1e-6)
    assert scales[0] > 2.5 and scales[1] > 2.0  # each finer than alone: the other's share of the goal
