"""The scene's vertex streams on the GPU (centre-relative, three vertices a triangle),
re-uploaded when a time sample moves the geometry."""
from __future__ import annotations

import numpy as np

from ..vk import buffer as buf
from ..vk.buffer import Buffer

STREAMS = ("position", "normal", "albedo", "emission")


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

    def update(self, triangles: np.ndarray, centre: np.ndarray, albedo: np.ndarray, emission: np.ndarray) -> None:
        """`triangles` (T, 3, 3) world metres; `albedo`, `emission` (T, 3)."""
        t = len(triangles)
        per_vertex = {
            "position": triangles - centre,
            "normal": np.repeat(face_normals(triangles)[:, None], 3, 1),
            "albedo": np.repeat(albedo[:, None], 3, 1),
            "emission": np.repeat(emission[:, None], 3, 1),
        }
        if t != self.triangle_count or not self.streams:
            self.destroy()
            self.streams = [Buffer(self.device, max(36 * t, 16), buf.VERTEX | buf.STORAGE | buf.TRANSFER_DST,
                                   f"scene/{name}") for name in STREAMS]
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
