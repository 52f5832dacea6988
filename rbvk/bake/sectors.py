"""Vast scenes: bake sector by sector (the seed's "adaptive solution for vast scenes").

A light-map atlas of the whole scene at the output texel size may not fit the device.
Then, as the seed does:

1. **coarse**: the whole scene is baked once into a low-resolution temporary atlas with
   sparse bundles: every surface's outgoing radiance, all bounces, at a coarse texel;
2. per **sector** (meshes grouped by position until each group's atlas fits): an atlas
   of the sector's meshes at the output texel size, side by side with the coarse atlas
   of everything else, whose texels are *held* at the coarse radiance (the far field);
   bundles aimed at the sector's bounding sphere (dense: a bundle pixel no larger than
   a texel) carry that far field and the sector's own light into its texels.

Rays through a sector still cross every surface along them (the tracer never clips
depth), so each sector texel sees the whole scene: only the far field's resolution is
coarse. Every sector's light maps are written as their own textures.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..bundle.frame import bounding_sphere
from .atlas import Atlas

# xatlas packs charts with padding and gaps: texels of an atlas per texel of surface area,
# measured on the test scenes (1.3-1.9); the larger keeps sectors inside the budget.
PACKING = 2.0


@dataclass
class Sector:
    groups: np.ndarray  # chart groups (meshes) baked at full resolution in this sector
    triangles: np.ndarray  # their triangle indices into the scene
    center: np.ndarray  # bounding sphere of those triangles (world, metres)
    radius: float


PER_MESH = 64  # texels a mesh costs at any texel size (its charts' padding)


def estimated_texels(triangles: np.ndarray, groups: np.ndarray, texel: float) -> dict[int, float]:
    """Atlas texels each group needs at `texel` metres a texel (area over texel area,
    times the packing overhead, plus its padding)."""
    return {g: PACKING * a / texel ** 2 + PER_MESH for g, a in _group_areas(triangles, groups).items()}


def _group_areas(triangles, groups) -> dict[int, float]:
    area = 0.5 * np.linalg.norm(np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0]),
                                axis=1)
    ids = np.unique(groups)
    per_group = np.bincount(np.searchsorted(ids, groups), weights=area, minlength=len(ids))
    return {int(g): float(a) for g, a in zip(ids, per_group)}


def plan_sectors(triangles: np.ndarray, groups: np.ndarray, texel: float, max_texels: int) -> list[Sector]:
    """Split the meshes into sectors whose atlases each fit `max_texels`: recursively
    halve a set of meshes at the median of their centres along its longest extent. A
    single mesh over the budget stays a sector of its own (the caller warns)."""
    need = estimated_texels(triangles, groups, texel)
    ids = np.array(sorted(need))
    centres = np.array([triangles[groups == g].reshape(-1, 3).mean(axis=0) for g in ids])
    sectors: list[np.ndarray] = []

    def split(members: np.ndarray) -> None:
        if sum(need[int(g)] for g in ids[members]) <= max_texels or len(members) == 1:
            sectors.append(ids[members])
            return
        c = centres[members]
        axis = int(np.argmax(c.max(axis=0) - c.min(axis=0)))
        order = members[np.argsort(c[:, axis], kind="stable")]
        half = len(order) // 2
        split(order[:half])
        split(order[half:])

    split(np.arange(len(ids)))
    out = []
    for members in sectors:
        tri = np.flatnonzero(np.isin(groups, members))
        centre, radius = bounding_sphere(triangles[tri].reshape(-1, 3))
        out.append(Sector(members, tri, centre, float(radius)))
    return out


def coarse_texel_size(triangles: np.ndarray, groups: np.ndarray, texel: float, max_texels: int) -> float:
    """The temporary atlas's texel: the whole scene in a quarter of the budget (the rest
    is left for a sector's own atlas beside it), never finer than `texel`."""
    areas = _group_areas(triangles, groups)
    room = max(0.25 * max_texels - PER_MESH * len(areas), 0.05 * max_texels)
    return max(texel, float(np.sqrt(PACKING * sum(areas.values()) / room)))


def subset_atlas(atlas: Atlas, triangles: np.ndarray, count: int) -> Atlas:
    """An atlas built over `triangles` (indices into the scene's `count` triangles)
    re-expressed over the whole scene: its owners become scene triangle ids, others get
    zero UVs (they are not in it)."""
    uvs = np.zeros((count, 3, 2))
    uvs[triangles] = atlas.uvs
    owner = np.where(atlas.texel_triangle >= 0, triangles[np.maximum(atlas.texel_triangle, 0)], -1)
    return Atlas(atlas.width, atlas.height, uvs, atlas.texel_area, owner)


def beside(fine: Atlas, coarse: Atlas, in_sector: np.ndarray) -> tuple[Atlas, np.ndarray]:
    """One atlas with `fine` (the sector's triangles, scene ids) on the left and `coarse`
    (everything else) on the right. Returns it and the mask of its coarse texels (to be
    held at the coarse solution). Triangles in the sector use the fine UVs, the others
    the coarse ones; coarse texels of sector triangles are left uncovered."""
    w, h = fine.width + coarse.width, max(fine.height, coarse.height)
    uvs = np.where(in_sector[:, None, None],
                   fine.uvs * [fine.width / w, fine.height / h],
                   (coarse.uvs * [coarse.width, coarse.height] + [fine.width, 0]) / [w, h])
    area = np.zeros((h, w))
    owner = np.full((h, w), -1, np.int64)
    area[:fine.height, :fine.width] = fine.texel_area
    owner[:fine.height, :fine.width] = fine.texel_triangle
    far = (coarse.texel_triangle >= 0) & ~in_sector[np.maximum(coarse.texel_triangle, 0)]
    area[:coarse.height, fine.width:] = np.where(far, coarse.texel_area, 0.0)
    owner[:coarse.height, fine.width:] = np.where(far, coarse.texel_triangle, -1)
    held = np.zeros((h, w), bool)
    held[:coarse.height, fine.width:] = far
    return Atlas(w, h, uvs, area, owner), held


def far_field(coarse_radiance: np.ndarray, fine: Atlas, coarse: Atlas, shape: tuple[int, int]) -> np.ndarray:
    """The coarse solution's outgoing radiance placed where `beside` puts the coarse
    atlas, (H, W, 3)."""
    out = np.zeros(shape + (3,))
    out[:coarse.height, fine.width:fine.width + coarse.width] = coarse_radiance
    return out


def crop(result, fine: Atlas):
    """The sector's own texels (the left block) of a bake over `beside`'s atlas."""
    from dataclasses import replace

    def left(a):
        return None if a is None else a[:fine.height, :fine.width]

    return replace(result, irradiance=left(result.irradiance), radiance=left(result.radiance), sh=left(result.sh))
