"""rbvk.bake.seams: finding the edges where charts meet on one surface, and stitching the
maps there, against numpy lookups of the stitched map along the shared edge."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.bake.seams import find_seams, stitch
from rbvk.bake.textures import with_gutter


def quad(x0: float, x1: float, z: float = 0.0, reverse: bool = False) -> list:
    """Two triangles of the quad [x0, x1] x [0, 1] in the plane z, facing +z (corner order
    reversed with `reverse`, so the shared edge runs the other way round)."""
    a, b, c, d = [x0, 0, z], [x1, 0, z], [x1, 1, z], [x0, 1, z]
    tris = [[a, b, c], [a, c, d]]
    return [t[::-1] for t in tris] if reverse else tris


def wall(split: bool = True, reverse: bool = False, texel: float = 0.05):
    tris = np.array(quad(-1, 0) + quad(0, 1, reverse=reverse), float)
    if reverse:  # both faces must face the same way: mirror the reversed quad's winding back
        tris[2:] = tris[2:, [0, 2, 1]]
    groups = np.array([0, 0, 1, 1]) if split else np.zeros(4, int)
    atlas = build_atlas(tris, groups, texel)
    return tris, atlas


def noisy_map(atlas, field, rng, noise=0.02):
    """The map of `field(x, y)` at each texel's centre on its triangle, times (1 + noise)."""
    from rbvk.bake.atlas import texel_points

    tris = wall()[0]  # the same geometry for every layout here
    points = texel_points(atlas, tris)[:, 0, :3].reshape(atlas.height, atlas.width, 3)
    value = field(points[..., 0], points[..., 1])[..., None] * np.ones(3)
    value *= 1 + noise * rng.standard_normal(value.shape)
    return with_gutter(np.where(atlas.covered[..., None], value, 0.0), atlas.covered)


def test_two_meshes_side_by_side_have_one_seam_and_one_mesh_has_none():
    tris, atlas = wall(split=True)
    seams = find_seams(tris, atlas.uvs, atlas.width, atlas.height)
    assert seams.edges == 1 and seams.samples >= 2 * 20  # the 1 m edge at 0.05 m texels, 3 samples a texel
    _, whole = wall(split=False)
    assert find_seams(tris, whole.uvs, whole.width, whole.height).edges == 0  # one chart: its inner edge is no seam


def test_a_crease_is_not_a_seam():
    flat = np.array(quad(-1, 0), float)
    folded = np.array([[[0, 0, 0], [0, 0, 1], [0, 1, 1]], [[0, 0, 0], [0, 1, 1], [0, 1, 0]]], float)  # x = 0, 90 degrees
    tris = np.concatenate([flat, folded])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), 0.05)
    assert find_seams(tris, atlas.uvs, atlas.width, atlas.height).edges == 0


@pytest.mark.parametrize("reverse", [False, True])
def test_stitching_makes_both_sides_agree_at_their_average(reverse):
    rng = np.random.default_rng(7)
    tris, atlas = wall(reverse=reverse)
    seams = find_seams(tris, atlas.uvs, atlas.width, atlas.height)
    image = noisy_map(atlas, lambda x, y: 1.0 + 0.5 * y, rng)
    a, b = seams.lookups(image)
    step_before = np.sqrt(np.mean((a - b) ** 2))
    stitched = stitch(image, seams, atlas.covered)
    a2, b2 = seams.lookups(stitched)
    step_after = np.sqrt(np.mean((a2 - b2) ** 2))
    assert step_before > 0.01 and step_after < step_before / 30, (step_before, step_after)
    # the common value is the two sides' average (each side is the same light, estimated apart)
    np.testing.assert_allclose(0.5 * (a2 + b2), 0.5 * (a + b), atol=0.1 * step_before)
    # texels that no lookup on the seam reads keep their values
    read = np.zeros(atlas.width * atlas.height, bool)
    read[np.concatenate([seams.taps_a, seams.taps_b]).ravel()] = True
    unread = ~read.reshape(atlas.height, atlas.width)
    np.testing.assert_array_equal(stitched[unread], image[unread])


def test_light_that_is_already_continuous_is_left_as_it_is():
    tris, atlas = wall()
    seams = find_seams(tris, atlas.uvs, atlas.width, atlas.height)
    image = noisy_map(atlas, lambda x, y: 2.0 + x + 0.5 * y, np.random.default_rng(0), noise=0.0)
    a, b = seams.lookups(image)
    np.testing.assert_allclose(a, b, rtol=1e-6)  # both charts sample the field at the shared edge
    np.testing.assert_allclose(stitch(image, seams, atlas.covered), image, rtol=1e-6)


def test_the_lit_map_is_stitched_only_where_both_sides_share_a_material():
    tris, atlas = wall()
    seams = find_seams(tris, atlas.uvs, atlas.width, atlas.height)
    left = (atlas.texel_triangle >= 0) & (atlas.texel_triangle < 2)
    albedo = np.where(left[..., None], [0.5, 0.5, 0.5], [0.8, 0.2, 0.2])
    assert not seams.agreeing(albedo, atlas.covered).any()
    assert seams.agreeing(np.full_like(albedo, 0.5), atlas.covered).all()
    stitched = stitch(albedo, seams.where(seams.agreeing(albedo, atlas.covered)), atlas.covered)
    np.testing.assert_array_equal(stitched, albedo)  # no sample left: nothing moves
