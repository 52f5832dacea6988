"""Bundle deposits moved to the texel centres (rbvk.bake.texel_centres), against a
linear light field whose area means over each texel's covered part are known exactly
(a linear field's mean is its value at the centroid). No GPU."""
from __future__ import annotations

import numpy as np

from rbvk.bake.atlas import build_atlas
from rbvk.bake.texel_centres import at_texel_centres, centroid_offsets


def quad_atlas():
    """A 1 m x 0.7 m quad in one chart at 0.1 m a texel (xatlas puts its edges through
    the border texels' centres)."""
    p = np.array([[0, 0, 0], [1, 0, 0], [1, 0.7, 0], [0, 0.7, 0]], float)
    triangles = np.stack([p[[0, 1, 2]], p[[0, 2, 3]]])
    return build_atlas(triangles, np.zeros(2, np.int64), 0.1)


def linear(x, y):
    return 2.0 + 0.3 * x - 0.2 * y


def test_a_linear_field_is_read_at_the_texel_centres():
    atlas = quad_atlas()
    covered = atlas.covered
    offsets = centroid_offsets(atlas.subsample_triangle, covered)
    ys, xs = np.mgrid[0:atlas.height, 0:atlas.width].astype(float)
    measured = linear(xs + offsets[..., 0], ys + offsets[..., 1])[..., None].repeat(3, axis=2)
    want = linear(xs, ys)
    border = covered & (np.abs(offsets).max(axis=2) > 0.2)
    assert border.sum() > 20 and (covered & ~border).sum() > 20  # half-covered edges, full insides
    assert np.abs(measured[..., 0] - want)[border].max() > 0.05  # what the lookup read before
    moved = at_texel_centres(measured, offsets, covered)
    np.testing.assert_allclose(moved[..., 0][covered], want[covered], atol=1e-9)
    np.testing.assert_array_equal(moved[~covered], measured[~covered])


def test_a_jump_at_the_border_is_not_extrapolated_below_zero():
    """A contact shadow's jump between the border texel and its neighbour: the line
    through them would read far below 0 at the edge; it stays at 0."""
    atlas = quad_atlas()
    covered = atlas.covered
    offsets = centroid_offsets(atlas.subsample_triangle, covered)
    dark_edge = covered & (offsets[..., 0] > 0.2)  # the left border column
    image = np.where(dark_edge, 0.1, 10.0)[..., None] * np.ones(3)
    moved = at_texel_centres(image, offsets, covered)
    assert moved[covered].min() >= 0.0 and np.all(moved[dark_edge] == 0.0)


def test_a_slope_lost_in_the_noise_is_not_moved():
    """With each texel's noise given, a move far below its own noise is not made (it would
    only add noise), one far above it is made whole."""
    atlas = quad_atlas()
    covered = atlas.covered
    offsets = centroid_offsets(atlas.subsample_triangle, covered)
    ys, xs = np.mgrid[0:atlas.height, 0:atlas.width].astype(float)
    measured = linear(xs + offsets[..., 0], ys + offsets[..., 1])[..., None].repeat(3, axis=2)
    plain = at_texel_centres(measured, offsets, covered)
    quiet = at_texel_centres(measured, offsets, covered, np.full_like(measured, 1e-12))
    loud = at_texel_centres(measured, offsets, covered, np.full_like(measured, 1e2))
    np.testing.assert_allclose(quiet, plain, atol=1e-6)
    np.testing.assert_array_equal(loud, measured)
