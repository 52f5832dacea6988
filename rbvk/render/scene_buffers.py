"""The scene's vertex streams on the GPU (centre-relative, three vertices a triangle),
re-uploaded when a time sample moves the geometry. The `previous` stream holds each
vertex where it was at the previous frame (xyz) and its object id (w), for the
G-buffer's motion target."""
from __future__ import annotations

import numpy as np

from ..vk import buffer as buf
from ..vk.buffer import Buffer

STREAMS = ("position", "normal", "albedo", "emission", "previous")
FLOATS = {"position": 3, "normal": 3, "albedo": 3, "emission": 3, "previous": 4}


def face_normals(triangles: np.ndarray) -> np.ndarray:
    """(T, 3) unit geometric normals of counter-clockwise triangles (zero for degenerate ones)."""
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


class SceneBuffers:
    def __init__(self, device, commands):
        self.device, self.commands = device, commands
        self.streams: list[Buffer] = []
        self.triangle_count = 0

    def update(self, triangles: np.ndarray, centre: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
               objects: np.ndarray | None = None, previous: np.ndarray | None = None) -> None:
        """`triangles` (T, 3, 3) world metres; `albedo`, `emission` (T, 3); `objects` (T,)
        object ids (>= 1; default 1); `previous` (T, 3, 3) the same triangles at the
        previous frame (default: where they are now)."""
        t = len(triangles)
        before = triangles if previous is None else previous
        ids = np.ones(t) if objects is None else np.asarray(objects, float)
        per_vertex = {
            "position": triangles - centre,
            "normal": np.repeat(face_normals(triangles)[:, None], 3, 1),
            "albedo": np.repeat(albedo[:, None], 3, 1),
            "emission": np.repeat(emission[:, None], 3, 1),
            "previous": np.concatenate([before - centre, np.repeat(ids[:, None, None], 3, 1)], axis=2),
        }
        if t != self.triangle_count or not self.streams:
            self.destroy()
            self.streams = [Buffer(self.device, max(12 * FLOATS[name] * t, 16),
                                   buf.VERTEX | buf.STORAGE | buf.TRANSFER_DST, f"scene/{name}") for name in STREAMS]
            self.triangle_count = t
        if t:
            for name, b in zip(STREAMS, self.streams):
                b.upload(self.commands, np.ascontiguousarray(per_vertex[name], np.float32))

    @property
    def positions(self) -> Buffer:
        return self.streams[0]

    def destroy(self) -> None:
        for b in reversed(self.streams):
            b.destroy()
        self.streams = []
