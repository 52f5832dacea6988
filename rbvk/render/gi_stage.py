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
With `estimator="bidir"` it also runs the eye subpaths (`rbvk.render.gi.eye_paths`): K
ray-bundles a frame traced before the VPL frame, whose MIS-weighted irradiance the shade
adds into the gather before its filter, and the gather weights its VPL connections
against them (the seed's bidirectional estimator); `eye_bounces` > 1 continues the eye
subpaths through the frame's kept bundles (the seed's multi-bounce rendering).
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
    def __init__(self, device, commands, scene, width: int, height: int, estimator: str = "vpl",
                 eye_directions: int = 16, eye_bundle_res: int = 256, light_samples: int = 4, eye_bounces: int = 1,
                 bundle_geometry: str = "triangles", splat_points: int = 16384):
        self.device, self.commands, self.scene = device, commands, scene
        self.width, self.height = int(width), int(height)
        self.estimator, self.eye_directions, self.eye_bundle_res = estimator, int(eye_directions), int(eye_bundle_res)
        self.light_samples, self.eye_bounces = int(light_samples), int(eye_bounces)
        self.bundle_geometry, self.splat_points = bundle_geometry, int(splat_points)  # bidir: imperfect bundles
        self.cls = _indirect_light_class()
        self.geometry = self.light = self.eye = None
        self._build()

    def _build(self) -> None:
        from ..bundle.geometry import BundleGeometry

        s = self.scene
        self.geometry = BundleGeometry(self.device, self.commands, s.triangles, bounds=(s.centre, s.radius))
        density = 0.0
        if self.estimator == "bidir":
            from .gi.eye_paths import EyePaths

            self.eye = EyePaths(self.device, self.commands, s.triangles, s.albedo, s.centre, s.radius, self.width,
                                self.height, directions=self.eye_directions, resolution=self.eye_bundle_res,
                                light_samples=self.light_samples, bounces=self.eye_bounces,
                                bundle_geometry=self.bundle_geometry, splat_points=self.splat_points)
            density = self.eye.eye_density
        self.light = self.cls(self.device, self.commands, self.geometry, s.triangles, s.albedo, self.width,
                              self.height, mis_eye_density=density)
        if self.eye is not None:
            self.eye.add_into(self.light.gather.gathered)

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
        hook, eye_ms = None, {}
        if self.eye is not None:
            if seed is not None:  # new bundle directions and jitter too
                self.eye.rng = np.random.default_rng([int(seed), 1])
            self.eye.trace(self.scene.lights, gbuffer.position, gbuffer.normal)
            eye_ms = dict(self.eye.gpu_ms)
            interleave = self.light.gather.interleave

            def hook(cmd, ism, timer):
                self.eye.record_shade(cmd, ism, interleave, timer=timer)
        self.light.frame(self.scene.lights, gbuffer.position, gbuffer.normal, gbuffer.albedo, before_filter=hook,
                         **extra)
        return {f"gi/{k}": v for k, v in (eye_ms | self.light.gpu_ms).items()}

    def _release(self) -> None:
        for r in (self.light, self.eye, self.geometry):
            if r is not None:
                r.destroy()
        self.light = self.eye = self.geometry = None

    def destroy(self) -> None:
        self._release()
