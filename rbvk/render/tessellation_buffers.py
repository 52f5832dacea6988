"""The G-buffer's tessellated meshes on the GPU: the streams the tessellation stages
read beside the scene's (rbvk/render/scene_buffers.py), the height map, and the level.

Only triangles of `SurfaceTessellation.mask` (rbvk.bake.displacement) get streams, in
input order (compact rows; `ranges` are the draw runs of rbvk.bundle.geometry, so the
scene's streams are bound at a run's first triangle and these at its compact row):
smooth corner normals, the same at the previous frame (for the motion target), and
(height-map uv, Phong alpha, height scale) per corner. The level is chosen each frame
from the camera (`level`): the larger of the Phong rule (flat micro-triangles within a
pixel of the curved patch, rbvk.bundle.tessellation.phong_level) and the displacement
rule of the bake (a displaced micro-triangle no larger than a pixel). The G-buffer
takes it as a push constant; the shadow maps read it from `level_buffer` (a host-visible
uniform written before each frame's submission), so shadows are cast by the surface that
is shaded.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ..bundle.geometry import draw_ranges
from ..layouts import TESSELLATION_LEVEL
from ..vk import buffer as buf
from ..vk.buffer import Buffer
from ..vk.image import SAMPLED, TRANSFER_DST, Image

#: floats per corner of each stream, in the tessellation pipeline's binding order after the scene's
STREAMS = (("normal", 3), ("previous_normal", 3), ("surface", 4))


class TessellationBuffers:
    def __init__(self, device, commands, tessellation, triangles: np.ndarray):
        self.device, self.commands = device, commands
        self.tessellation = tessellation
        self.ranges = draw_ranges(tessellation.mask)
        self.count = int(tessellation.mask.sum())
        self.streams: list[Buffer] = []
        self.height_map = self.level_buffer = None
        try:
            self.level_buffer = Buffer(device, TESSELLATION_LEVEL.size, buf.UNIFORM, "gbuffer/tess_level", host=True)
            for name, floats in STREAMS:
                self.streams.append(Buffer(device, 12 * floats * self.count, buf.VERTEX | buf.TRANSFER_DST,
                                           f"gbuffer/tess_{name}"))
            heights = np.asarray(tessellation.height_map, np.float32)
            self.height_map = Image(device, heights.shape[1], heights.shape[0], vk.VK_FORMAT_R32_SFLOAT,
                                    SAMPLED | TRANSFER_DST, "gbuffer/surface_heights")
            self.height_map.upload(commands, heights)
        except BaseException:
            self.destroy()
            raise
        self.update(tessellation, triangles)

    def update(self, tessellation, triangles: np.ndarray, previous=None) -> None:
        """Upload `tessellation` of `triangles` (T, 3, 3), the current frame's; `previous`
        the tessellation the geometry had at the previous frame (default: the same)."""
        before = tessellation if previous is None else previous
        t, m = tessellation, tessellation.mask
        surface = np.concatenate([t.uvs[m], np.repeat(np.stack([t.alpha[m], t.scale[m]], axis=1)[:, None], 3, 1)],
                                 axis=2)
        for b, data in zip(self.streams, (t.normals[m], before.normals[m], surface)):
            b.upload(self.commands, np.ascontiguousarray(data, np.float32))
        self.tessellation = tessellation
        self._shape(triangles)

    def set_level(self, level: float) -> None:
        """The level the shadow maps of the next submission use."""
        values = TESSELLATION_LEVEL.zeros()
        values["level"][0] = level
        self.level_buffer.write(values)

    def level(self, triangles: np.ndarray, eye: np.ndarray, world_to_clip: np.ndarray, height: int) -> float:
        """The frame's uniform level for the camera at `eye` (world_to_clip and eye in the
        same coordinates as `triangles`, the geometry of the last `update`)."""
        from ..bundle.tessellation import camera_pixel_size, phong_level

        limit = float(self.device.limits["maxTessellationGenerationLevel"])
        pixel = camera_pixel_size(triangles[self.tessellation.mask], eye, world_to_clip, height)
        return max(phong_level(self._deviation, pixel, limit),
                   float(np.clip(np.ceil(self._displaced_edge / pixel), 1.0, limit)))

    def _shape(self, triangles: np.ndarray) -> None:
        """What the level needs of the geometry (it changes only when the geometry does):
        the Phong patches' deviation from flat and the longest displaced edge."""
        from ..bundle.tessellation import displaced_edge, phong_deviation

        t, m = self.tessellation, self.tessellation.mask
        curved = m & (t.alpha > 0)
        self._deviation = phong_deviation(triangles[curved], t.normals[curved], t.alpha[curved])
        heighted = m & (t.scale != 0)
        self._displaced_edge = (displaced_edge(triangles[heighted], t.uvs[heighted], t.displacement(heighted, 1.0))
                                if heighted.any() else 0.0)

    def destroy(self) -> None:
        for name in ("level_buffer", "height_map"):
            r = getattr(self, name)
            if r is not None:
                r.destroy()
                setattr(self, name, None)
        for b in reversed(self.streams):
            b.destroy()
        self.streams = []
