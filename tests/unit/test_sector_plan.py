"""Sector planning and the side-by-side atlas of rbvk.bake.sectors (no GPU)."""
from __future__ import annotations

import numpy as np

from rbvk.bake.atlas import build_atlas
from rbvk.bake.sectors import beside, coarse_texel_size, estimated_texels, plan_sectors, subset_atlas


def row_of_plates(n=8, size=1.0, gap=1.0):
    """n unit squares (2 triangles each, one mesh each) along x."""
    tris = []
    for i in range(n):
        x0 = i * (size + gap)
        a, b, c, d = ([x0, 0, 0], [x0 + size, 0, 0], [x0 + size, 0, size], [x0, 0, size])
        tris += [[a, c, b], [a, d, c]]
    return np.asarray(tris, float), np.repeat(np.arange(n), 2)


def test_sectors_fit_the_budget_and_cover_every_mesh_once():
    tris, groups = row_of_plates()
    need = estimated_texels(tris, groups, 0.05)
    budget = int(2.5 * need[0])
    sectors = plan_sectors(tris, groups, 0.05, budget)
    assert len(sectors) >= 4
    assert sorted(np.concatenate([s.groups for s in sectors]).tolist()) == list(range(8))
    for s in sectors:
        assert sum(need[int(g)] for g in s.groups) <= budget
        # spatial: a sector's plates are neighbours along the row
        assert np.ptp(s.groups) == len(s.groups) - 1
        pts = tris[s.triangles].reshape(-1, 3)
        assert np.all(np.linalg.norm(pts - s.center, axis=1) <= s.radius)
    # the real atlas of a sector respects the budget the estimate planned for
    s = sectors[0]
    atlas = build_atlas(tris[s.triangles], groups[s.triangles], 0.05)
    assert atlas.width * atlas.height <= budget


def test_one_sector_when_the_scene_fits():
    tris, groups = row_of_plates(3)
    assert len(plan_sectors(tris, groups, 0.05, 10 ** 7)) == 1


def test_coarse_texel_fits_a_quarter_of_the_budget():
    tris, groups = row_of_plates()
    budget = 4000
    coarse = coarse_texel_size(tris, groups, 0.02, budget)
    assert sum(estimated_texels(tris, groups, coarse).values()) <= 0.25 * budget * 1.1


def test_side_by_side_atlas_maps_each_triangle_into_its_block():
    tris, groups = row_of_plates(4)
    coarse = build_atlas(tris, groups, 0.1)
    inside = np.flatnonzero(groups < 2)
    fine = subset_atlas(build_atlas(tris[inside], groups[inside], 0.05), inside, len(tris))
    in_sector = np.zeros(len(tris), bool)
    in_sector[inside] = True
    merged, held = beside(fine, coarse, in_sector)
    assert merged.width == fine.width + coarse.width
    split = fine.width / merged.width
    assert np.all(merged.uvs[in_sector][..., 0] <= split + 1e-9)
    assert np.all(merged.uvs[~in_sector][..., 0] >= split - 1e-9)
    # owners: sector triangles only on the left, held far-field triangles only on the right
    left, right = merged.texel_triangle[:, :fine.width], merged.texel_triangle[:, fine.width:]
    assert set(np.unique(left[left >= 0])) <= set(inside)
    assert not set(np.unique(right[right >= 0])) & set(inside)
    assert np.array_equal(held, merged.covered & (np.arange(merged.width) >= fine.width)[None])
    # world area is conserved: each triangle's texel areas sum to its area in its block
    area = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
    got = np.bincount(merged.texel_triangle[merged.covered], weights=merged.texel_area[merged.covered],
                      minlength=len(tris))
    assert np.allclose(got.reshape(-1, 2).sum(axis=1), area.reshape(-1, 2).sum(axis=1), rtol=0.1)
