"""Views of the dynamic renderer: the USD camera (usd_io.camera's conventions:
expandAperture conform, Vulkan clip space, camera exposure) and the window's orbit,
pan, zoom and fly controls around it.

A `View` keeps the camera-to-world transform (column vectors, metres) apart from the
projection, so the controls move the camera and keep its lens.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class View:
    camera_to_world: np.ndarray  # (4, 4) column-vector convention, metres; the camera looks down -Z
    projection: np.ndarray  # (4, 4) camera space to Vulkan clip space
    exposure: float

    @property
    def eye(self) -> np.ndarray:
        return self.camera_to_world[:3, 3].copy()

    def world_to_clip(self, centre: np.ndarray) -> np.ndarray:
        """Clip from centre-relative world positions (what the G-buffer raster gets)."""
        shift = np.eye(4)
        shift[:3, 3] = centre
        return self.projection @ np.linalg.inv(self.camera_to_world) @ shift


def usd_view(stage, path: str, width: int, height: int, time=None) -> View:
    """The UsdGeom.Camera at `path`; its projection is world_to_clip times camera-to-world,
    so lens, conform and clipping are exactly usd_io.camera's."""
    from pxr import UsdGeom

    from ..usd_io.camera import load_camera
    from ..usd_io.common import gf_matrix, resolve_time, stage_units

    cam = load_camera(stage, path, width, height, time)
    mpu, _ = stage_units(stage, "")
    xf = gf_matrix(UsdGeom.Xformable(stage.GetPrimAtPath(path)).ComputeLocalToWorldTransform(resolve_time(time)))
    xf[3, :3] *= mpu
    camera_to_world = xf.T
    return View(camera_to_world, cam.world_to_clip @ camera_to_world, cam.exposure)


def framing_view(centre: np.ndarray, radius: float, up_axis: str, width: int, height: int) -> View:
    """A 45-degree view of the whole bounding sphere, for stages without the camera."""
    up = up_vector(up_axis)
    side = np.array([1.0, 0.0, 0.0])
    back = np.cross(side, up)
    eye = centre + radius * 2.8 * (0.5 * side + 0.4 * up - back) / np.linalg.norm(0.5 * side + 0.4 * up - back)
    tan_half = np.tan(np.radians(22.5))
    near, far = radius * 0.01, radius * 10.0
    aspect = width / height
    from ..usd_io.camera import perspective

    proj = perspective(-tan_half * aspect, tan_half * aspect, -tan_half, tan_half, near, far)
    return View(look_at(eye, centre, up), proj, 1.0)


def up_vector(up_axis: str) -> np.ndarray:
    return np.array([0.0, 0.0, 1.0]) if up_axis == "Z" else np.array([0.0, 1.0, 0.0])


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Camera-to-world (column vectors) at `eye` looking at `target` (-Z forward, +Y up)."""
    forward = np.asarray(target, float) - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-9:  # looking straight along up: any right will do
        right = np.cross(forward, np.roll(up, 1))
    right /= np.linalg.norm(right)
    true_up = np.cross(right, forward)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, true_up, -forward, eye
    return m


@dataclass
class OrbitControls:
    """Orbit about `pivot` (yaw about the stage's up axis, pitch about the camera's
    right), pan (move camera and pivot in the image plane), zoom (towards the pivot) and
    fly (move both along the camera's axes). Distances scale with the pivot distance."""

    view: View
    pivot: np.ndarray
    up: np.ndarray

    @classmethod
    def around(cls, view: View, centre: np.ndarray, up_axis: str) -> "OrbitControls":
        forward = -view.camera_to_world[:3, 2]
        distance = max(float((centre - view.eye) @ forward), 1e-3)
        return cls(view, view.eye + forward * distance, up_vector(up_axis))

    def _set_eye(self, eye: np.ndarray, pivot: np.ndarray | None = None) -> None:
        self.pivot = self.pivot if pivot is None else pivot
        self.view = replace(self.view, camera_to_world=look_at(eye, self.pivot, self.up))

    def orbit(self, yaw: float, pitch: float) -> None:
        """Radians; pitch stops short of the poles."""
        offset = self.view.eye - self.pivot
        offset = _rotate(offset, self.up, -yaw)
        right = self.view.camera_to_world[:3, 0]
        elevation = np.arcsin(np.clip(offset @ self.up / np.linalg.norm(offset), -1, 1))
        pitch = float(np.clip(pitch, -np.pi / 2 + 0.02 - elevation, np.pi / 2 - 0.02 - elevation))
        offset = _rotate(offset, right, pitch)
        self._set_eye(self.pivot + offset)

    def pan(self, dx: float, dy: float) -> None:
        """Fractions of the pivot distance along the camera's right and up."""
        d = np.linalg.norm(self.view.eye - self.pivot)
        move = (self.view.camera_to_world[:3, 0] * dx + self.view.camera_to_world[:3, 1] * dy) * d
        self._set_eye(self.view.eye + move, self.pivot + move)

    def zoom(self, factor: float) -> None:
        """Scale the pivot distance by `factor` (< 1 comes closer)."""
        self._set_eye(self.pivot + (self.view.eye - self.pivot) * max(factor, 1e-3))

    def fly(self, right: float, up: float, forward: float) -> None:
        """Move by fractions of the pivot distance along the camera's axes."""
        d = np.linalg.norm(self.view.eye - self.pivot)
        c = self.view.camera_to_world
        move = (c[:3, 0] * right + c[:3, 1] * up - c[:3, 2] * forward) * d
        self._set_eye(self.view.eye + move, self.pivot + move)


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues rotation of `v` about the unit `axis`."""
    k = axis / np.linalg.norm(axis)
    return v * np.cos(angle) + np.cross(k, v) * np.sin(angle) + k * (k @ v) * (1 - np.cos(angle))
