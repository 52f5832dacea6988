"""`rbvk render` of what the bake did not bake: meshes lit from the layer's light probes.

A mesh without a light map (`rbvk:lightmap:file`), in a stage whose bake wrote light
probes (`rbvk bake --probes`, the Points prim usd_io.bake_layer.LIGHT_PROBES_PRIM), is
lit as engines light what moves: by the probes' SH of the incident radiance, interpolated
trilinearly between the eight probes of the grid cell around each surface point and
evaluated at its normal (E(n) = sum A_l c_lm Y_lm(n), rbvk.bake.sh_maps.irradiance).
The render evaluates it per texel of a light map of its own, unwrapped at render time
(`probe_lit_atlas`), which the renderer then reads like a baked one: as the object
moves, each frame's render unwraps and lights it where it is. The probes see the scene
as baked, not the moving object itself (no self-shadowing, nothing it adds to the
room), and their grid is coarse: a wall between two probes lets some light through
(the usual probe leak); probes dropped inside geometry take their kept neighbours'
values.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..vk.errors import RbvkError

TEXELS_ACROSS = 32  # a probe-lit mesh's own light map: its bounding box's longest edge in texels


@dataclass
class ProbeField:
    """The probe grid as a dense block: SH (nx, ny, nz, 9, 3) of every cell (dropped cells
    filled from kept neighbours), cell (0, 0, 0)'s centre and the spacing, in metres."""

    sh: np.ndarray
    origin: np.ndarray
    spacing: float

    def irradiance(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """(n, 3) irradiance at world points (n, 3) (metres) for unit normals (n, 3): the
        SH trilinearly interpolated, clamped to the grid's outer cells."""
        from ..bake.sh_maps import irradiance

        dims = np.array(self.sh.shape[:3])
        g = np.clip((np.asarray(points, float) - self.origin) / self.spacing, 0, dims - 1)
        i0 = np.minimum(np.floor(g).astype(np.int64), np.maximum(dims - 2, 0))
        f = g - i0
        sh = np.zeros((len(g), 9, 3))
        for corner in np.ndindex(2, 2, 2):
            c = np.array(corner)
            idx = np.minimum(i0 + c, dims - 1)
            w = np.prod(np.where(c, f, 1 - f), axis=1)
            sh += w[:, None, None] * self.sh[idx[:, 0], idx[:, 1], idx[:, 2]]
        return irradiance(sh, np.asarray(normals, float))


def load_probe_field(stage) -> ProbeField | None:
    """The stage's light probes (None without the Points prim), as a ProbeField."""
    from pxr import UsdGeom

    from ..usd_io.bake_layer import LIGHT_PROBES_PRIM

    prim = stage.GetPrimAtPath(LIGHT_PROBES_PRIM)
    if not prim or not prim.IsA(UsdGeom.Points):
        return None
    where = f"{stage.GetRootLayer().identifier}: {LIGHT_PROBES_PRIM}"
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    api = UsdGeom.PrimvarsAPI(prim)
    values = {name: prim.GetAttribute(f"rbvk:probe:{name}").Get() for name in ("gridOrigin", "gridSpacing", "gridDims")}
    sh, index = api.GetPrimvar("rbvk:probe:sh"), api.GetPrimvar("rbvk:probe:gridIndex")
    if any(v is None for v in values.values()) or not sh or not index or sh.Get() is None or index.Get() is None:
        raise RbvkError(f"{where}: rbvk:probe:gridOrigin, gridSpacing, gridDims, primvars:rbvk:probe:sh and "
                        "gridIndex: missing (not written by rbvk bake --probes)")
    dims = tuple(int(n) for n in values["gridDims"])
    coefficients = np.asarray(sh.Get(), float).reshape(-1, 9, 3)
    cells = np.asarray(index.Get(), np.int64)
    if len(cells) != len(coefficients) or len(cells) == 0 or cells.min() < 0 or cells.max() >= np.prod(dims):
        raise RbvkError(f"{where}: primvars:rbvk:probe:gridIndex: {len(cells)} cells for {len(coefficients)} probes "
                        f"of a {dims} grid")
    grid = np.zeros((int(np.prod(dims)), 9, 3))
    known = np.zeros(len(grid), bool)
    grid[cells], known[cells] = coefficients, True
    return ProbeField(_filled(grid.reshape(dims + (9, 3)), known.reshape(dims)),
                      np.asarray(values["gridOrigin"], float) * mpu, float(values["gridSpacing"]) * mpu)


def _filled(grid: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Dropped cells take the mean of their known face neighbours, ring by ring."""
    grid, known = grid.copy(), known.copy()
    while not known.all():
        total, count = np.zeros_like(grid), np.zeros(known.shape)
        for axis in range(3):
            for step in (1, -1):
                shifted = np.roll(known, step, axis)
                values = np.roll(grid, step, axis)
                edge = [slice(None)] * 3
                edge[axis] = 0 if step == 1 else -1
                shifted[tuple(edge)] = False  # no wrapping around
                total += np.where(shifted[..., None, None], values, 0.0)
                count += shifted
        new = ~known & (count > 0)
        grid[new] = total[new] / count[new][:, None, None]
        known |= new
    return grid


def probe_lit_atlas(triangles: np.ndarray, groups: np.ndarray, field: ProbeField):
    """(uvs (T, 3, 2) in [0, 1] (u right, v down), irradiance image (H, W, 3)) of the
    triangles unwrapped into a light map of their own (TEXELS_ACROSS texels across their
    bounds), each texel lit by the probes at its sample point and normal."""
    from ..bake.atlas import build_atlas, texel_points
    from ..bake.textures import with_gutter

    points = np.asarray(triangles, float).reshape(-1, 3)
    extent = float((points.max(axis=0) - points.min(axis=0)).max())
    atlas = build_atlas(triangles, groups, max(extent, 1e-6) / TEXELS_ACROSS)
    samples = texel_points(atlas, triangles)
    covered = atlas.covered.ravel()
    image = np.zeros((atlas.height * atlas.width, 3))
    image[covered] = field.irradiance(samples[covered, 0, :3], samples[covered, 1, :3])
    image = with_gutter(np.maximum(image, 0.0).reshape(atlas.height, atlas.width, 3), atlas.covered)
    return atlas.uvs, image
