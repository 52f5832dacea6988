"""The dynamic renderer's scene: the bake's loaders (meshes, UsdPreviewSurface
constants, UsdLux lights), re-read at each time sample when the stage is animated.

Positions stay relative to one centre for the whole run (the bounding-sphere centre at
the first time), so moving objects keep their G-buffer coordinates consistent from
frame to frame; the radius grows to cover every time seen.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger("rbvk.render")


@dataclass
class DynamicScene:
    path: Path
    stage: object
    meters_per_unit: float
    up_axis: str
    triangles: np.ndarray  # (T, 3, 3) world metres at `time`
    albedo: np.ndarray  # (T, 3)
    emission: np.ndarray  # (T, 3)
    lights: object  # usd_io LightList at `time`
    centre: np.ndarray
    radius: float
    time: float | None
    animated: bool  # the stage authors a time-code range: re-read at each time
    warnings: list[str] = field(default_factory=list)
    objects: np.ndarray | None = None  # (T,) object id of each triangle: its mesh prim index + 1
    # Phong-tessellated and displaced meshes (rbvk.bake.displacement.SurfaceTessellation), None: none
    tessellation: object = None
    tessellation_mode: str = "auto"  # rbvk.bake.displacement.TESSELLATION_MODES

    @property
    def time_range(self) -> tuple[float, float] | None:
        if not self.animated:
            return None
        return float(self.stage.GetStartTimeCode()), float(self.stage.GetEndTimeCode())

    def set_time(self, time: float | None) -> bool:
        """Re-read geometry and lights at `time`; True when anything may have moved."""
        if time == self.time or not self.animated:
            self.time = time
            return False
        meshes, lights = _load_geometry(self.stage, time, self.warnings)
        if len(meshes.triangles) != len(self.triangles):  # topology changed: materials follow the triangles
            self.albedo, self.emission, materials = _surfaces(self.stage, meshes, time, self.warnings)
            self.tessellation = _tessellation(self.stage, meshes, materials, time, self.warnings,
                                              self.tessellation_mode)
        elif self.tessellation is not None:
            self.tessellation = self.tessellation.moved(meshes.triangles)
        self.triangles, self.lights, self.time = meshes.triangles, lights, time
        self.objects = np.asarray(meshes.tri_prim) + 1
        self.radius = max(self.radius, _radius_about(self.triangles, self.centre))
        return True

    def new_warnings(self) -> list[str]:
        """Warnings not yet taken (each logged once by the caller)."""
        out, self.warnings = self.warnings, []
        return out


def load_dynamic_scene(path: Path, time: float | None = None, tessellation: str = "auto") -> DynamicScene:
    """`tessellation`: "auto" (the scene's Phong and displaced meshes), "off" (flat) or
    "phong" (every mesh Phong-tessellated too; rbvk.bake.displacement)."""
    from ..bundle.frame import bounding_sphere
    from ..usd_io.common import open_stage, stage_units

    stage, file = open_stage(path)
    warnings: list[str] = []
    meshes, lights = _load_geometry(stage, time, warnings)
    albedo, emission, materials = _surfaces(stage, meshes, time, warnings)
    tess = _tessellation(stage, meshes, materials, time, warnings, tessellation)
    mpu, up = stage_units(stage, file)
    if len(meshes.triangles):
        centre, radius = bounding_sphere(meshes.triangles)
    else:
        centre, radius = np.zeros(3), 1.0
        warnings.append(f"{file}: no meshes: the frame shows only the background")
    if not len(lights):
        warnings.append(f"{file}: no UsdLux lights: only emissive surfaces are visible")
    return DynamicScene(Path(path), stage, mpu, up, meshes.triangles, albedo, emission, lights, centre, float(radius),
                        time, bool(stage.HasAuthoredTimeCodeRange()), warnings, np.asarray(meshes.tri_prim) + 1,
                        tess, tessellation)


def _load_geometry(stage, time, warnings):
    from ..usd_io.lights import load_lights
    from ..usd_io.mesh import load_triangles

    meshes = load_triangles(stage, time)
    lights = load_lights(stage, time)
    for w in list(meshes.warnings) + list(lights.warnings):
        if w not in warnings:
            warnings.append(w)
    return meshes, lights


def _surfaces(stage, meshes, time, warnings):
    from ..bake.pipeline import surface_constants
    from ..usd_io.materials import load_materials

    materials = load_materials(stage, meshes.prim_paths, time)
    warnings += [w for w in materials.warnings if w not in warnings]
    albedo, emission, _ = surface_constants(meshes, materials, warnings)
    return albedo, emission, materials


def _tessellation(stage, meshes, materials, time, warnings, mode):
    from ..bake.displacement import load_tessellation

    new: list[str] = []
    tess = load_tessellation(stage, meshes, materials, time, new, mode)
    warnings += [w for w in new if w not in warnings]
    return tess


def _radius_about(triangles: np.ndarray, centre: np.ndarray) -> float:
    if not len(triangles):
        return 0.0
    return float(np.linalg.norm(triangles.reshape(-1, 3) - centre, axis=1).max()) * 1.001
