"""Refinement patches: the pieces of the meshes that the light map's resolution is chosen
for (rbvk.bake.refinement).

A mesh as large as the scene (a floor, a terrain) is one texel density in Unity's or
Bakery's "scale in lightmap"; but the light that needs finer texels is local (the contact
shadow where a panel stands in the floor, the hot spot under a lamp), and refining all of
a 10 m floor for a corner of it costs 16x its texels. So the refinement measures and
scales patches: each mesh's polygons grouped by the cell of a grid over the mesh's own
bounding box that holds their centroid, as many whole cells along each side as fit
PATCH_TEXELS default texels. A mesh less than two cells across is one patch (most meshes
below the scene's size: a chart border across a small mesh buys nothing and may fall where
another mesh passes through it); point-instanced meshes are never split (their instances
share one unwrap, rbvk.bake.atlas).

The refined atlas charts each mesh's patches of one texel scale together
(`atlas_groups`): a mesh refined evenly keeps xatlas's charts, and a mesh refined in
parts gets a chart border only where its density changes. The patches of a mesh cut into
several have their scales rounded to half octaves first
(rbvk.bake.refinement.Refinement.steps_per_octave) so that neighbouring patches of nearly
the same need share their charts; a mesh of one patch keeps its scale as solved.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PATCH_TEXELS = 16  # a patch cell's edge in default texels


@dataclass
class Patches:
    """`of_triangle` (T,) each triangle's patch, `mesh` (P,) each patch's mesh."""
    of_triangle: np.ndarray
    mesh: np.ndarray

    @property
    def count(self) -> int:
        return len(self.mesh)

    def split(self) -> np.ndarray:
        """(P,) whether each patch's mesh is cut into several."""
        return np.bincount(self.mesh)[self.mesh] > 1


def mesh_patches(triangles: np.ndarray, groups: np.ndarray, faces: np.ndarray, texel: float,
                 whole: np.ndarray | None = None) -> Patches:
    """Patches of `triangles` (T, 3, 3) of meshes `groups` (T,), each mesh on a grid of
    cells at least PATCH_TEXELS * `texel` across over its bounding box, by the centroid of each triangle's polygon (`faces`
    (T,) its face in its mesh: a polygon is never split, its corners carry one st);
    triangles where `whole` (T,) bool holds keep their mesh as one patch. Numbered mesh
    by mesh, cells in lexicographic order: the same scene gives the same patches."""
    cell = PATCH_TEXELS * float(texel)
    _, polygon = np.unique(np.stack([groups, faces], axis=1), axis=0, return_inverse=True)
    polygon = polygon.reshape(-1)
    centroid = triangles.mean(axis=1)
    count = np.bincount(polygon)
    centre = np.stack([np.bincount(polygon, centroid[:, k]) for k in range(3)], axis=1)[polygon] / count[polygon, None]
    keys = np.zeros((len(triangles), 3), np.int64)
    corners = triangles.reshape(len(triangles), 9)
    for g in np.unique(groups):
        mine = groups == g
        lo = corners[mine].reshape(-1, 3).min(axis=0)
        extent = corners[mine].reshape(-1, 3).max(axis=0) - lo
        cells = np.maximum(np.floor(extent / cell), 1)  # whole cells across the mesh's box, evenly spaced
        keys[mine] = np.clip(np.floor((centre[mine] - lo) / np.maximum(extent, 1e-30) * cells), 0, cells - 1)
    if whole is not None:
        keys[whole] = 0
    table = np.concatenate([groups[:, None].astype(np.int64), keys], axis=1)
    unique, of_triangle = np.unique(table, axis=0, return_inverse=True)
    return Patches(of_triangle.reshape(-1).astype(np.int64), unique[:, 0])


def atlas_groups(patches: Patches, scales: np.ndarray, meshes: int) -> tuple[np.ndarray, np.ndarray]:
    """(groups (T,), group_scale (G,)) for rbvk.bake.atlas.build_atlas: one group per mesh
    and texel scale among its patches' `scales` (P,). A mesh's coarsest scale keeps the
    mesh's own number (point instances' unwraps are looked up by it); its other scales
    are numbered from `meshes` up."""
    scales = np.asarray(scales, float)
    group_of_patch = patches.mesh.copy()
    group_scale = np.ones(meshes)
    extra: list[float] = []
    for m in np.unique(patches.mesh):
        mine = np.flatnonzero(patches.mesh == m)
        distinct = np.unique(scales[mine])
        group_scale[m] = distinct[0]
        for s in distinct[1:]:
            group_of_patch[mine[scales[mine] == s]] = meshes + len(extra)
            extra.append(float(s))
    return group_of_patch[patches.of_triangle], np.concatenate([group_scale, extra])


def mesh_scales(patches: Patches, scales: np.ndarray, meshes: int) -> np.ndarray:
    """(meshes,) the finest texel scale among each mesh's patches (1 for none)."""
    out = np.ones(meshes)
    np.maximum.at(out, patches.mesh, scales)
    return out
