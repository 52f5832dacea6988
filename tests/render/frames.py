"""Render one frame of a stage with the dynamic renderer and hand back what tests check."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Frame:
    radiance: np.ndarray  # (H, W, 4) exposed linear radiance
    display: np.ndarray  # (H, W, 4) uint8 sRGB
    position: np.ndarray  # (H, W, 4) G-buffer position (centre-relative), w = hit
    normal: np.ndarray
    centre: np.ndarray
    world_to_clip: np.ndarray  # world (metres) to clip of the frame's view
    gpu_ms: dict
    warnings: list
    tess_level: float | None = None  # the G-buffer's tessellation level, None: no tessellation pipeline


def render(device, commands, path, width=64, height=64, times=(None,), **options) -> list[Frame]:
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    options.setdefault("estimator", "direct")  # these tests check direct light; GI has tests/gi and its own
    options.setdefault("temporal", False)  # one frame's fixed light points, not a running mean
    opts = RenderOptions(width, height, **options)
    scene = load_dynamic_scene(path, times[0], options.pop("tessellation", "auto"))
    warnings = list(scene.new_warnings())
    renderer = DynamicRenderer(device, commands, scene, opts)
    out = []
    try:
        for t in times:
            if scene.set_time(t):
                renderer.update_scene()
            view = frame_view(scene, opts, t, set())
            lights = frame_lights(scene, opts, renderer)
            warnings += lights.warnings + scene.new_warnings()
            ms = renderer.render(view, lights)
            out.append(Frame(renderer.read_radiance(), renderer.read_display(), renderer.gbuffer.position.read(commands),
                             renderer.gbuffer.normal.read(commands), scene.centre.copy(),
                             view.world_to_clip(np.zeros(3)), dict(ms), list(warnings),
                             renderer.gbuffer_pass.tess_level if renderer.gbuffer_pass.tess_pipeline else None))
    finally:
        renderer.destroy()
    return out
