"""Temporal reprojection of the dynamic renderer (Nehab et al. 2007) and the reference
estimator's progressive accumulation: one compute pass over the frame's direct
irradiance and (with a GI stage) indirect radiance, after they are computed and before
compose.

Shader `passes/temporal.comp` (the rule per pixel is written there); push constants
`TEMPORAL_PUSH`; descriptor sets `FRAME_BINDINGS` (set 0: the G-buffer with its motion
target, s_frame_irradiance filtered in place) and `TEMPORAL_BINDINGS` (set 1: history).
History lives in ping-pong pairs of RGBA32F images (filtered irradiance + history
length, surface position + object id, normal, filtered indirect radiance): set k reads
pair member k and writes 1 - k, so `latest` flips every frame. `mode` per frame is the
host's (rbvk/render/history.py): reset, reproject or accumulate.
"""
from __future__ import annotations

import math

import numpy as np
import vulkan as vk

from ..layouts import CONSTANTS, TEMPORAL_BINDINGS, TEMPORAL_PUSH
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.image import SAMPLED, STORAGE, TRANSFER_SRC, Image
from ..vk.pipeline import ComputePipeline, PipelineLayout

GROUP = CONSTANTS["FRAME_GROUP_SIZE"]
RESET, REPROJECT, ACCUMULATE = (CONSTANTS[f"TEMPORAL_MODE_{m}"] for m in ("RESET", "REPROJECT", "ACCUMULATE"))
GENERAL = vk.VK_IMAGE_LAYOUT_GENERAL
HISTORY = vk.VK_FORMAT_R32G32B32A32_SFLOAT
#: Rejection thresholds: normals within 25 degrees; the stored point within 1 % of its
#: distance to the previous eye from this point's tangent plane; agreeing taps of at
#: least 1 % of the bilinear weight.
NORMAL_COS = math.cos(math.radians(25.0))
DEPTH_TOLERANCE = 0.01
MIN_WEIGHT = 0.01


class TemporalPass:
    shaders = ("passes/temporal.comp",)
    push = TEMPORAL_PUSH

    def __init__(self, device, commands, frame_set_layout, width: int, height: int, indirect: bool):
        """`indirect`: keep a history of the GI stage's radiance too (bind it with
        `bind_current_indirect`)."""
        self.width, self.height, self.indirect = int(width), int(height), bool(indirect)
        self._owned: list = []
        try:
            self.set_layout = self._own(DescriptorSetLayout(device, TEMPORAL_BINDINGS))
            self.layout = self._own(PipelineLayout(device, [frame_set_layout, self.set_layout], TEMPORAL_PUSH.size,
                                                   "temporal/layout"))
            self.pipeline = self._own(ComputePipeline(device, self.layout, self.shaders[0]))
            signals = ("irradiance", "geometry", "normal") + (("indirect",) if indirect else ())
            self.images = {(name, k): self._own(Image(device, width, height, HISTORY, STORAGE | SAMPLED | TRANSFER_SRC,
                                                      f"temporal/{name}{k}"))
                           for name in signals for k in (0, 1)}
            self.sets = [self._own(DescriptorSet(self.set_layout, f"temporal/set{k}")) for k in (0, 1)]
        except BaseException:
            self.destroy()
            raise
        with commands.one_shot("temporal/layouts") as cmd:
            for img in self.images.values():
                img.transition(cmd, GENERAL)
        for k, s in enumerate(self.sets):
            for name in ("irradiance", "geometry", "normal", "indirect"):
                # without an indirect history its bindings name the irradiance pair (never accessed)
                pair = name if indirect or name != "indirect" else "irradiance"
                s.write(f"s_history_{name}", self.images[(pair, k)])
                s.write(f"s_next_{name}", self.images[(pair, 1 - k)])
        self.latest = 0  # which member of each pair holds the last frame's output
        self.previous: tuple[np.ndarray, np.ndarray] | None = None  # last frame's (world_to_clip, eye)

    def _own(self, resource):
        self._owned.append(resource)
        return resource

    def bind_current_indirect(self, image, sampler) -> None:
        """The GI stage's indirect radiance (GENERAL layout), or any sampled image as a
        placeholder when there is no indirect history."""
        for s in self.sets:
            s.write("u_current_indirect", image, sampler, image_layout=GENERAL)

    @property
    def next_indirect(self) -> Image:
        """Where this frame's filtered indirect radiance goes (compose reads it)."""
        return self.images[("indirect", 1 - self.latest)]

    def record(self, cmd, frame_set, mode: int, world_to_clip: np.ndarray, eye: np.ndarray, alpha: float) -> None:
        """`world_to_clip` (4, 4) and `eye` (3,) of this frame, centre-relative; `alpha`
        the current frame's blend weight once the history is long enough."""
        if mode == REPROJECT and self.previous is None:
            mode = RESET
        push = TEMPORAL_PUSH.zeros()
        if self.previous is not None:
            rows, previous_eye = self.previous
            push["row0"], push["row1"], push["row2"], push["row3"] = rows
            push["previous_eye"][:3] = previous_eye
        push["previous_eye"][3] = DEPTH_TOLERANCE
        push["params"][:3] = (alpha, NORMAL_COS, MIN_WEIGHT)
        push["flags"][:2] = (mode, int(self.indirect))
        self.pipeline.bind(cmd)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, frame_set)
        self.layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, self.sets[self.latest])
        self.layout.push(cmd, push)
        vk.vkCmdDispatch(cmd, -(-self.width // GROUP), -(-self.height // GROUP), 1)
        self.latest = 1 - self.latest
        self.previous = (np.asarray(world_to_clip, float), np.asarray(eye, float))

    def history(self, commands, name: str = "irradiance") -> np.ndarray:
        """(H, W, 4) the last frame's output of `name` (irradiance: w = history length in
        frames, 1 where the history was rejected or reset, 0 off surfaces)."""
        return self.images[(name, self.latest)].read(commands)

    def destroy(self) -> None:
        for r in reversed(self._owned):
            r.destroy()
        self._owned = []
