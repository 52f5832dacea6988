"""Displaced test scenes, shared by the displaced-bake tests and bench_tessellation:
a subdivided plane with a height map, and its CPU pre-tessellation into the same atlas."""
from __future__ import annotations

import numpy as np

from rbvk.bake.atlas import Atlas, rasterize_atlas
from rbvk.bundle.geometry import Displacement
from rbvk.bundle.tessellation import pretessellate


def grid_triangles(edges: np.ndarray) -> np.ndarray:
    """Two counter-clockwise triangles (normal +z) per cell of the grid at z = 0 whose
    cell edges are `edges` along both x and y."""
    tris = []
    for j in range(len(edges) - 1):
        for i in range(len(edges) - 1):
            a = [edges[i], edges[j], 0.0]
            b = [edges[i + 1], edges[j], 0.0]
            c = [edges[i + 1], edges[j + 1], 0.0]
            d = [edges[i], edges[j + 1], 0.0]
            tris += [[a, b, c], [a, c, d]]
    return np.array(tris)


def grid_plane(size: float = 2.0, quads: int = 8):
    """(triangles (2 quads^2, 3, 3), height-map uvs) of the square [-size/2, size/2]^2
    at z = 0, normal +z, in quads x quads cells; uv = (x, y) / size + 1/2."""
    tris = grid_triangles(np.linspace(-size / 2, size / 2, quads + 1))
    return tris, tris[..., :2] / size + 0.5


def sinusoid_map(texels: int = 256, periods: int = 2) -> np.ndarray:
    """h(u) = 0.5 + 0.5 sin(2 pi periods u) at the texel centres (rows: v, columns: u)."""
    u = (np.arange(texels) + 0.5) / texels
    return np.broadcast_to(0.5 + 0.5 * np.sin(2 * np.pi * periods * u), (texels, texels)).copy()


def mesa_map(texels: int = 64, lo: float = 0.35, hi: float = 0.65) -> np.ndarray:
    """1 on the square [lo, hi]^2 of uv, 0 elsewhere (a step the linear sampler ramps
    over one texel)."""
    c = (np.arange(texels) + 0.5) / texels
    inside = (c >= lo) & (c <= hi)
    return (inside[:, None] & inside[None, :]).astype(np.float64)


def displaced_plane(height_map: np.ndarray, scale: float, quads: int = 8, size: float = 2.0):
    tris, uvs = grid_plane(size, quads)
    normals = np.broadcast_to([0.0, 0.0, 1.0], tris.shape).copy()
    return tris, Displacement(normals, uvs, height_map, scale=scale, tess_level=None)


def pretessellated(tris: np.ndarray, disp: Displacement, atlas: Atlas, level: int):
    """The CPU alternative to GPU tessellation: every triangle cut into level^2 flat
    micro-triangles on the same displaced surface, and the atlas re-rasterized from
    them (each micro-triangle's light-map uvs interpolated from its parent's), so the
    two bakes share texels. Returns (micro-triangles, micro atlas)."""
    micro, parent, bary = pretessellate(tris, np.asarray(disp.normals), np.asarray(disp.uvs), disp, level)
    micro_uvs = np.einsum("kci,kij->kcj", bary, atlas.uvs[parent])
    return micro, rasterize_atlas(micro, micro_uvs, atlas.width, atlas.height)
