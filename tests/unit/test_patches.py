"""Refinement patches (rbvk.bake.patches): a large mesh cut along its polygons into cells
of its own bounding box, a small one kept whole, and the atlas's chart groups per mesh
and texel scale (no GPU)."""
from __future__ import annotations

import numpy as np

from rbvk.bake.patches import PATCH_TEXELS, Patches, atlas_groups, mesh_patches


def grid(n: int, size: float, y: float = 0.0):
    """(triangles (2 n^2, 3, 3), faces (2 n^2,)): an n x n grid of quads over size^2 at height y."""
    edge = np.linspace(0, size, n + 1)
    tris, faces = [], []
    for j in range(n):
        for i in range(n):
            a, b = [edge[i], y, edge[j]], [edge[i + 1], y, edge[j]]
            c, d = [edge[i + 1], y, edge[j + 1]], [edge[i], y, edge[j + 1]]
            tris += [[a, b, c], [a, c, d]]
            faces += [j * n + i] * 2
    return np.array(tris, float), np.array(faces)


def test_a_large_mesh_is_cut_along_its_polygons_a_small_one_kept_whole():
    texel = 0.1
    floor, floor_faces = grid(10, 10.0)  # 10 m: 6 cells of 1.6 m across
    panel, panel_faces = grid(4, 1.0, y=0.5)  # 1 m: under two cells, one patch
    triangles = np.concatenate([floor, panel])
    groups = np.repeat([0, 1], [len(floor), len(panel)])
    faces = np.concatenate([floor_faces, panel_faces])
    patches = mesh_patches(triangles, groups, faces, texel)
    floor_patches = np.unique(patches.of_triangle[groups == 0])
    assert len(floor_patches) == int(10.0 // (PATCH_TEXELS * texel)) ** 2
    assert len(np.unique(patches.of_triangle[groups == 1])) == 1
    assert np.array_equal(patches.mesh[patches.of_triangle], groups)
    # the two triangles of every polygon share a patch
    assert np.array_equal(patches.of_triangle[0::2], patches.of_triangle[1::2])
    assert patches.split()[patches.of_triangle[0]] and not patches.split()[patches.of_triangle[-1]]
    # kept whole on request (point instances): one patch
    kept = mesh_patches(triangles, groups, faces, texel, whole=groups == 0)
    assert len(np.unique(kept.of_triangle[groups == 0])) == 1
    # the same scene, the same numbering
    again = mesh_patches(triangles, groups, faces, texel)
    assert np.array_equal(again.of_triangle, patches.of_triangle)


def test_atlas_groups_chart_a_meshs_patches_of_one_scale_together():
    """Mesh 0 in three patches at scales 1, 2, 2; mesh 1 in one at 1.5: mesh 0's coarsest
    scale keeps its number, its finer patches share one new group; mesh 1 keeps its own."""
    patches = Patches(np.array([0, 0, 1, 2, 3, 3]), np.array([0, 0, 0, 1]))
    groups, scale = atlas_groups(patches, np.array([1.0, 2.0, 2.0, 1.5]), meshes=2)
    np.testing.assert_array_equal(groups, [0, 0, 2, 2, 1, 1])
    np.testing.assert_allclose(scale, [1.0, 1.5, 2.0])
