"""What `rbvk render STAGE --frames N` gives by default on the bundled Cornell box (not
baked), against the converged Mitsuba 3 path tracing (every bounce) from the same camera,
headless with validation on: all the light (the bounce count from the albedo, logged) and
convergence while nothing moves (the frames accumulate).

The reference is benchmarks/references/data/cornell.npz (`d64_mean`: max_depth 64 at
512^2), box-filtered to 64^2: Mitsuba integrates pixel areas, so the 8 x 8 mean of its
512^2 pixels is its 64^2 pixel. Compared over the pixels whose footprint is one plane
(tests/render/reference_images.py `compared_pixels`, which also drops the light). With
one bounce (the old default) the mean is 0.77 of Mitsuba's (BENCHMARKS.md section 17).
"""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest

from tests.render.reference_images import box_downsample, channel_ratios, compared_pixels, rmse_over_mean

pytestmark = pytest.mark.gpu
ROOT = Path(__file__).resolve().parents[2]
STAGE = ROOT / "examples" / "cornell_box.usda"
REFERENCE = ROOT / "benchmarks" / "references" / "data" / "cornell.npz"
SIZE, FRAMES = 64, 12


def test_default_frames_carry_all_the_light_and_converge(device, commands, caplog):
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    reference = box_downsample(np.load(REFERENCE)["d64_mean"].astype(np.float64), 512 // SIZE)
    opts = RenderOptions(SIZE, SIZE)  # the defaults but the size
    scene = load_dynamic_scene(STAGE)
    with caplog.at_level(logging.INFO, logger="rbvk.render"):
        renderer = DynamicRenderer(device, commands, scene, opts)
    try:
        view = frame_view(scene, opts, None, set())
        images = []
        for _ in range(FRAMES):
            renderer.render(view, frame_lights(scene, opts, renderer))
            images.append(renderer.read_radiance()[..., :3].astype(np.float64))
        mask = compared_pixels(renderer.gbuffer.position.read(commands), renderer.gbuffer.normal.read(commands),
                               view.eye - scene.centre, scene.lights, view.world_to_clip(np.zeros(3)))
        bounces, accumulated = renderer.eye_bounces, renderer.accumulated
    finally:
        renderer.destroy()
    assert bounces == 7 and accumulated == FRAMES
    assert any("eye bounces: 7 (area-weighted mean albedo a = 0.560" in r.getMessage() for r in caplog.records)
    first, last = (rmse_over_mean(x, reference, mask) for x in (images[0], images[-1]))
    ratios = channel_ratios(images[-1], reference, mask)
    print(f"rmse / mean: 1 frame {first:.2%}, {FRAMES} frames {last:.2%}; mean ratio R, G, B {ratios}")
    assert np.all(np.abs(ratios - 1.0) < 0.03), ratios  # one bounce: 0.74-0.85
    # measured 8.4 % and 6.3 %: at 64^2 much of what is left is pixel-centre shading against
    # Mitsuba's pixel areas, which no number of frames removes
    assert last < 0.9 * first, "the frames do not accumulate"
    assert last < 0.08


def test_one_direction_cannot_bounce_so_the_default_is_one(device, commands):
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions
    from rbvk.render.dynamic_scene import load_dynamic_scene

    renderer = DynamicRenderer(device, commands, load_dynamic_scene(STAGE),
                               RenderOptions(8, 8, eye_directions=1, eye_bundle_res=16))
    try:
        assert renderer.eye_bounces == 1 and renderer.gi.eye.bounces == 1
    finally:
        renderer.destroy()
