"""Texel classification of the light-leak fix (rbvk.bake.texel_validity) with the
exact numpy back-face test: which texels move, keep part of themselves, or are filled."""
from __future__ import annotations

import numpy as np

from rbvk.bake import texel_validity as tv
from rbvk.bake.atlas import SUPERSAMPLE, rasterize_atlas


def quad(corner, e0, e1):
    c, a, b = (np.asarray(v, float) for v in (corner, e0, e1))
    return np.array([[c, c + a, c + a + b], [c, c + a + b, c + b]])


def closed_box(lo, hi):
    """12 outward triangles of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    x, y, z = np.diag(hi - lo)
    return np.concatenate([quad(lo, y, x), quad(lo + z, x, y), quad(lo, z, y), quad(lo + x, y, z), quad(lo, x, z),
                           quad(lo + y, z, x)])


def test_floor_texels_under_a_box_are_moved_trimmed_or_invalid_exactly_where_the_box_stands():
    """A 2 m floor in a hand-made 20 x 20 texel atlas (10 cm texels, u along x, v along
    z) under a closed box covering x, z in [-0.33, 0.27]: the footprint's edges cut
    texels. Each sub-cell must be kept exactly when its centre lies outside the
    footprint; texels without such a cell are invalid; texels whose centre is under the
    box but which have an open cell move their sample point to one outside it."""
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    lo, hi = -0.33, 0.27
    tris = np.concatenate([floor, closed_box([lo, 0, lo], [hi, 0.5, hi])])
    n = 20
    uvs = np.zeros((len(tris), 3, 2))
    uvs[:2] = (floor[..., [0, 2]] + 1) / 2  # u = (x + 1) / 2, v = (z + 1) / 2
    uvs[2:] = 0.0  # the box gets no texels (zero UV area): only the floor is classified
    atlas = rasterize_atlas(tris, uvs, n, n)
    lift = tv.LIFT_PIXELS * 0.01
    validity = tv.classify_texels(atlas, tris, lambda p: tv.backface_fractions_numpy(
        p, tris, tv.probe_directions(0), lift, tv.NEAR_PIXELS * 0.01))

    s = SUPERSAMPLE
    centres = (np.arange(n * s) + 0.5) / (n * s) * 2 - 1  # sub-cell centres in x (columns), z (rows)
    inside = (centres > lo) & (centres < hi)
    under = (inside[:, None] & inside[None, :]).reshape(n, s, n, s).transpose(0, 2, 1, 3).reshape(n, n, s * s)
    expected_mask = ((~under) * (1 << np.arange(s * s))).sum(axis=2)
    expected_valid = expected_mask > 0
    np.testing.assert_array_equal(validity.valid, expected_valid)
    np.testing.assert_array_equal(validity.mask[expected_valid], expected_mask[expected_valid])
    np.testing.assert_allclose(validity.visible_area[expected_valid], (~under).sum(axis=2)[expected_valid] * 0.01 / 16)
    # moved sample points lie on the floor outside the footprint
    pts = validity.points.reshape(n, n, 2, 4)[..., 0, :3]
    texel_centre = (np.arange(n) + 0.5) / n * 2 - 1
    centre_under = ((texel_centre > lo) & (texel_centre < hi))
    moved = centre_under[:, None] & centre_under[None, :] & expected_valid
    assert validity.moved == moved.sum() > 0 and validity.invalid == (~expected_valid).sum() > 0
    x, z = pts[moved][:, 0], pts[moved][:, 2]
    assert np.all((x < lo) | (x > hi) | (z < lo) | (z > hi))
    assert validity.trimmed == (expected_valid & ~moved & (expected_mask != tv.ALL_CELLS)).sum()


def test_fill_gives_invalid_texels_their_darkest_valid_neighbour_within_the_chart():
    from rbvk.bake.textures import dilate

    image = np.zeros((3, 5, 3))
    image[:, 0], image[:, 4] = 1.0, 5.0  # two valid columns, three invalid between
    covered = np.ones((3, 5), bool)
    covered[:, 3] = True
    known = np.zeros((3, 5), bool)
    known[:, [0, 4]] = True
    out = dilate(image, known, texels=10, region=covered, darkest=True)
    np.testing.assert_array_equal(out[:, 1, 0], 1.0)
    np.testing.assert_array_equal(out[:, 2, 0], 1.0)  # touches 1-filled and 5-filled: takes the darker
    np.testing.assert_array_equal(out[:, 3, 0], 5.0)
    covered[:, 2] = False  # a gutter: nothing grows across it
    out = dilate(image, known, texels=10, region=covered, darkest=True)
    np.testing.assert_array_equal(out[:, 2], 0.0)


def test_crossings_are_cuts_not_contacts():
    """A box resting on a floor, coplanar quads and a shared edge touch without crossing;
    a box sunk 10 cm into the floor crosses it (each of its 8 side triangles the floor's
    two, by the planes' common line)."""
    from rbvk.bake.crossings import find_crossings

    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    assert not find_crossings(np.concatenate([floor, closed_box([-0.3, 0, -0.3], [0.3, 0.5, 0.3])])).any
    assert not find_crossings(np.concatenate([floor, quad([-0.5, 0, -0.5], [0, 0, 1], [1, 0, 0])])).any
    assert not find_crossings(np.concatenate([floor, quad([1, 0, -1], [0, 1, 0], [0, 0, 2])])).any
    sunk = find_crossings(np.concatenate([floor, closed_box([-0.3, -0.1, -0.3], [0.3, 0.5, 0.3])]))
    crossing = sunk.crossing()
    assert crossing[:2].all() and crossing[2:].sum() == 8  # the 4 sides' triangles, not the top or bottom


def test_a_quad_through_a_floor_keeps_only_its_part_above():
    """A 1 m quad tilted 45 degrees passes through a single-sided floor (luxtest
    rect.usda's smallAngledRect): 9 of its 40 rows of sub-cells lie below the floor.
    Every one of them must be cut off, the two texel rows wholly below must be invalid
    and the straddling row must keep exactly its 3 sub-cell rows above, with the
    lifted ray test alone (`near` None) the sub-cells within the lift of the floor
    stay open and the straddling texels blend the dark underside into the lit strip."""
    floor = quad([-5, 0, -5], [0, 0, 10], [10, 0, 0])  # normal +y
    tilted = quad([-0.5, -0.15, -1.35], [0, 0.7, 0.7], [1, 0, 0])  # normal (0, 0.71, -0.71): up, towards -z
    assert np.cross(tilted[0, 1] - tilted[0, 0], tilted[0, 2] - tilted[0, 0])[1] > 0
    tris = np.concatenate([floor, tilted])
    n = 10
    uvs = np.zeros((len(tris), 3, 2))
    uvs[2:, :, 0] = tilted[..., 0] + 0.5  # u along x
    uvs[2:, :, 1] = (tilted[..., 1] + 0.15) / 0.7  # v up the slope
    atlas = rasterize_atlas(tris, uvs, n, n)
    pixel = 0.02
    reference = lambda p: tv.backface_fractions_numpy(  # noqa: E731
        p, tris, tv.probe_directions(0), tv.LIFT_PIXELS * pixel, tv.NEAR_PIXELS * pixel)
    s = SUPERSAMPLE
    below_rows = int(np.sum((np.arange(n * s) + 0.5) / (n * s) < 0.15 / 0.7))
    assert below_rows == 9
    above = np.ones((n, n, s * s), bool)
    for k in range(below_rows):
        above[k // s, :, (k % s) * s:(k % s + 1) * s] = False
    expected_mask = (above * (1 << np.arange(s * s))).sum(axis=2)

    fixed = tv.classify_texels(atlas, tris, reference, near=tv.NEAR_PIXELS * pixel)
    np.testing.assert_array_equal(fixed.valid, expected_mask > 0)
    np.testing.assert_array_equal(fixed.mask[fixed.valid], expected_mask[fixed.valid])
    assert (~fixed.valid[:2]).all() and fixed.valid[2:].all() and fixed.trimmed == n

    lifted = tv.classify_texels(atlas, tris, reference)  # the lift leaves the sub-cells near the floor open
    assert (lifted.mask[fixed.valid] != expected_mask[fixed.valid]).any()
