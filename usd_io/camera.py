"""A UsdGeom.Camera as a world-to-clip matrix for Vulkan (after usd-conventions 1.7).

The camera looks down its local -Z with +Y up; lens and filmback values are in tenths
of a scene unit, so only their ratios matter here; `clippingRange` is in scene units
and converted to metres with the stage's metersPerUnit, like the mesh loader's points.
An image aspect that differs from the aperture's is conformed by expanding the aperture
(UsdRender's default `expandAperture`). Vulkan's clip space: y down, depth in [0, 1].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .common import Problems, SceneError, gf_matrix, open_stage, resolve_time, stage_units


@dataclass
class CameraView:
    world_to_clip: np.ndarray  # (4, 4), column-vector convention, world in metres
    exposure: float  # linear scale (UsdGeom.Camera.ComputeLinearExposureScale)
    position: np.ndarray  # metres


def conformed_window(ha: float, va: float, h_off: float, v_off: float, focal: float, aspect: float):
    """(l, r, b, t) at distance 1 after expanding the aperture to the image aspect."""
    if ha / va < aspect:
        ha = va * aspect
    else:
        va = ha / aspect
    return (-ha / 2 + h_off) / focal, (ha / 2 + h_off) / focal, (-va / 2 + v_off) / focal, (va / 2 + v_off) / focal


def perspective(l: float, r: float, b: float, t: float, near: float, far: float) -> np.ndarray:
    """Camera space (looking down -Z) to Vulkan clip space (y down, z in [0, 1])."""
    return np.array([
        [2 / (r - l), 0, (r + l) / (r - l), 0],
        [0, -2 / (t - b), -(t + b) / (t - b), 0],
        [0, 0, -far / (far - near), -far * near / (far - near)],
        [0, 0, -1, 0],
    ])


def load_camera(stage_or_path, path: str, width: int, height: int, time=None) -> CameraView:
    from pxr import UsdGeom

    stage, file = open_stage(stage_or_path)
    t = resolve_time(time)
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsA(UsdGeom.Camera):
        raise SceneError(f"{file}: {path}: not a UsdGeom.Camera", [])
    mpu, _ = stage_units(stage, file, [])
    cam = UsdGeom.Camera(prim)
    gf = cam.GetCamera(t)
    if gf.projection != gf.Perspective:
        raise SceneError(f"{file}: {path}: projection: only perspective cameras are supported", [])
    _check_lens(prim, file, gf)
    near, far = float(gf.clippingRange.min) * mpu, float(gf.clippingRange.max) * mpu
    xf = gf_matrix(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t))  # row vectors, scene units
    xf[3, :3] *= mpu
    view = np.linalg.inv(xf).T  # column-vector world (metres) -> camera
    window = conformed_window(gf.horizontalAperture, gf.verticalAperture, gf.horizontalApertureOffset,
                              gf.verticalApertureOffset, gf.focalLength, width / height)
    return CameraView(perspective(*window, near, far) @ view, float(cam.ComputeLinearExposureScale(t)), xf[3, :3])


def _check_lens(prim, file: str, gf) -> None:
    """Filmback, lens and clipping must give a finite, non-empty frustum (a zero
    aperture or focal length, or near >= far, would divide by zero in the projection)."""
    problems = Problems(file)
    for name in ("horizontalAperture", "verticalAperture", "focalLength"):
        value = float(getattr(gf, name))
        if not np.isfinite(value) or value <= 0:
            problems.error(prim, name, f"{value:g}: must be a finite number > 0")
    for name in ("horizontalApertureOffset", "verticalApertureOffset"):
        if not np.isfinite(float(getattr(gf, name))):
            problems.error(prim, name, f"{float(getattr(gf, name)):g}: must be finite")
    near, far = float(gf.clippingRange.min), float(gf.clippingRange.max)
    if not (np.isfinite(near) and np.isfinite(far) and 0 < near < far):
        problems.error(prim, "clippingRange", f"({near:g}, {far:g}): must be finite with 0 < near < far")
    problems.raise_if_errors("the camera")
