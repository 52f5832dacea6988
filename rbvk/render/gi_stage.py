"""Stage 6 of a dynamic frame: indirect light from the GI passes of issue 4, when they
are in the build.

The passes (reflective shadow maps, VPL sampling, imperfect shadow maps, interleaved
gather and geometry-aware filter) live in `rbvk/render/gi/` and `rbvk/passes/`, driven by
`rbvk.render.gi.indirect.IndirectLight`. This module only plugs that class into the
frame: it builds it over the scene (a BundleGeometry centred where the G-buffer's
positions are, so both use the same centre-relative coordinates), rebuilds it when a
time sample moves the geometry, runs it on the frame's G-buffer, and hands its indirect
radiance image (RGBA32F, GENERAL) to the compose pass. Where `IndirectLight` is not
importable, `gi_available()` is False and the estimators that need it are refused.
The window's light moves act on direct light only: the GI stage sees the USD lights.

`run(gbuffer, seed)`: a frame that re-randomises its estimator (temporal filtering, the
accumulated reference) passes its frame index as `seed`, so each frame draws a new VPL
set: to `IndirectLight.frame(..., seed=)` where it takes one, else as a fresh generator
for its host-side sampling. Without a seed the passes keep their own sequence.
"""
from __future__ import annotations

import inspect

import numpy as np
import vulkan as vk

GENERAL = vk.VK_IMAGE_LAYOUT_GENERAL


def _indirect_light_class():
    try:
        from .gi.indirect import IndirectLight
    except ImportError:
        return None
    return IndirectLight


def gi_available() -> bool:
    return _indirect_light_class() is not None


class GiStage:
    def __init__(self, device, commands, scene, width: int, height: int):
        self.device, self.commands, self.scene = device, commands, scene
        self.width, self.height = int(width), int(height)
        self.cls = _indirect_light_class()
        self.geometry = self.light = None
        self._build()

    def _build(self) -> None:
        from ..bundle.geometry import BundleGeometry

        s = self.scene
        self.geometry = BundleGeometry(self.device, self.commands, s.triangles, bounds=(s.centre, s.radius))
        self.light = self.cls(self.device, self.commands, self.geometry, s.triangles, s.albedo, self.width,
                              self.height)

    @property
    def image(self):
        """Indirect outgoing radiance of the last frame (compose adds it)."""
        return self.light.gather.indirect

    def update_scene(self) -> None:
        self._release()
        self._build()

    def run(self, gbuffer, seed: int | None = None) -> dict[str, float]:
        """One frame's indirect light from the G-buffer (its colour images in
        SHADER_READ_ONLY layout); returns {"gi/<pass>": GPU ms}."""
        extra = {}
        if seed is not None:
            if "seed" in inspect.signature(self.light.frame).parameters:
                extra["seed"] = int(seed)
            else:
                self.light.rng = np.random.default_rng(seed)
        self.light.frame(self.scene.lights, gbuffer.position, gbuffer.normal, gbuffer.albedo, **extra)
        return {f"gi/{k}": v for k, v in self.light.gpu_ms.items()}

    def _release(self) -> None:
        for r in (self.light, self.geometry):
            if r is not None:
                r.destroy()
        self.light = self.geometry = None

    def destroy(self) -> None:
        self._release()
