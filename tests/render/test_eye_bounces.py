"""--eye-bounces in the renderer (the estimator itself: tests/gi/test_multibounce.py):
the option reaches the GI stage, changing it rebuilds the stage, K = 3 only adds light
to K = 1's frame (same seeds: the same first bounces, VPLs and filter, plus bounces 2
and 3), the window's B key cycles it, an impossible request is a clear error, and the
default (from the albedo) falls back to one bounce where one direction cannot bounce."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

CORNELL = Path(__file__).resolve().parents[2] / "examples" / "cornell_box.usda"


@pytest.mark.gpu
def test_more_bounces_only_add_light(device, commands):
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.render.light_samples import light_samples

    opts = RenderOptions(48, 36, estimator="bidir", eye_bundle_res=128, eye_directions=8, temporal=False)
    scene = load_dynamic_scene(CORNELL)
    renderer = DynamicRenderer(device, commands, scene, opts)
    indirect, ms = {}, {}
    try:
        view = frame_view(scene, opts, None, set())
        lights = light_samples(scene.lights, scene.centre, scene.radius, opts.light_samples)
        for k in (1, 3):
            opts.eye_bounces = k
            renderer.set_estimator("bidir")
            assert renderer.gi.eye.bounces == k
            ms[k] = renderer.render(view, lights)
            indirect[k] = renderer.gi.image.read(commands)[..., :3]
        hit = renderer.gbuffer.position.read(commands)[..., 3] > 0
    finally:
        renderer.destroy()
    assert "gi/eye_bounce" in ms[3] and "gi/eye_bounce" not in ms[1]
    added = indirect[3][hit] - indirect[1][hit]
    assert added.min() >= -1e-5 * indirect[1][hit].max()
    ratio = added.mean() / indirect[1][hit].mean()
    print(f"bounces 2-3 add {ratio:.3f} x the one-bounce indirect light")
    assert 0.1 < ratio < 2.0  # albedos 0.5-0.8: a + a^2 of the first bounce, roughly


def test_window_key_cycles_the_bounces():
    from rbvk.render.camera import View, look_at
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import KEYS, WindowState, handle_key

    view = View(look_at(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0])), np.eye(4), 1.0)
    state, options = WindowState(None, None), RenderOptions()
    seen = []
    for _ in range(4):
        handle_key("b", state, options, 2.0, view)
        seen.append(options.eye_bounces)
    assert seen == [1, 2, 3, None] and "B eye-path bounces" in KEYS  # None: the albedo's default


def test_multi_bounce_with_one_direction_is_a_clear_error(tmp_path):
    from click.testing import CliRunner

    from rbvk.cli.main import main

    result = CliRunner().invoke(main, ["render", str(CORNELL), "--width", "16", "--height", "16", "--eye-directions",
                                       "1", "--eye-bounces", "2", "-o", str(tmp_path / "x.exr")])
    assert result.exit_code != 0 and "at least 2 directions" in result.output
    assert "Traceback" not in result.output and not (tmp_path / "x.exr").exists()
