"""The window path under Xvfb: a real GLFW window, an X11 Vulkan surface and swapchain,
frames presented, each presented image read back (copied out of the swapchain image
before its present) and compared with the renderer's display image and with the
analytic radiance of a DistantLight-lit plane; key handling. Skipped, with the reason,
only where no X server can be started."""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import time

import numpy as np
import pytest

from tests.render import scenes

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def x_display():
    glfw = pytest.importorskip("glfw", reason="glfw (the interactive extra) is not installed")
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("no X display and no Xvfb to start one")
    display = ":%d" % (90 + os.getpid() % 500)
    proc = subprocess.Popen([xvfb, display, "-screen", "0", "640x480x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(1.0)
    if proc.poll() is not None:
        pytest.skip(f"Xvfb {display} did not start")
    os.environ["DISPLAY"] = display
    try:
        yield display
    finally:
        del os.environ["DISPLAY"]
        glfw.terminate()
        proc.terminate()
        proc.wait(timeout=10)


def test_window_presents_the_rendered_frame(x_display, tmp_path):
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import run_window

    path = scenes.write_stage(tmp_path / "w.usda", scenes.material("Grey", (0.5,) * 3), scenes.ground(),
                              scenes.distant_light(3.0, (-90.0, 0, 0)), scenes.camera_down())
    shots = []

    def on_frame(i, shot, renderer):
        shots.append((shot, renderer.read_display(), renderer.gbuffer.position.read(renderer.commands)))

    run_window(path, RenderOptions(64, 48), None, max_frames=3, on_frame=on_frame)
    assert len(shots) == 3
    for shot, display, position in shots:
        assert shot.shape == (48, 64, 4)
        np.testing.assert_array_equal(shot[..., :3], display[..., :3])
        hit = position[..., 3] > 0
        lin = 0.5 / math.pi * 3.0
        expected = round((1.055 * lin ** (1 / 2.4) - 0.055) * 255)
        assert hit.mean() > 0.6 and np.all(np.abs(shot[hit][:, :3].astype(int) - expected) <= 1)
        assert np.all(shot[~hit][:, :3] == 0)


def test_keys_change_the_state():
    from rbvk.render.camera import look_at, View
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import WindowState, handle_key

    view = View(look_at(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0])), np.eye(4), 1.0)
    state, options = WindowState(1.0, (1.0, 3.0)), RenderOptions(estimator="direct")
    handle_key("right", state, options, 2.0, view)
    np.testing.assert_allclose(state.light_offset, [0.1, 0.0, 0.0])
    handle_key("3", state, options, 2.0, view)
    assert options.estimator == "bidir" and state.message == ""
    handle_key("period", state, options, 2.0, view)
    handle_key("period", state, options, 2.0, view)
    handle_key("period", state, options, 2.0, view)
    assert state.time == 3.0
    handle_key("space", state, options, 2.0, view)
    handle_key("h", state, options, 2.0, view)
    handle_key("minus", state, options, 2.0, view)
    assert state.playing and not options.shadows and options.exposure_scale == 0.5


def test_orbit_keeps_the_distance_and_looks_at_the_pivot():
    from rbvk.render.camera import OrbitControls, View, look_at

    view = View(look_at(np.array([0.0, 1.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0])), np.eye(4), 1.0)
    c = OrbitControls.around(view, np.zeros(3), "Y")
    d0 = np.linalg.norm(c.view.eye - c.pivot)
    c.orbit(0.7, 0.3)
    assert np.isclose(np.linalg.norm(c.view.eye - c.pivot), d0)
    forward = -c.view.camera_to_world[:3, 2]
    np.testing.assert_allclose(forward, (c.pivot - c.view.eye) / d0, atol=1e-12)
    c.zoom(0.5)
    assert np.isclose(np.linalg.norm(c.view.eye - c.pivot), d0 / 2)


def test_surface_and_swapchain_release_everything(x_display):
    """Leak test of the window's Vulkan objects (tests/mem cannot open a window)."""
    import glfw

    from rbvk.vk.device import Device
    from rbvk.vk.memory import Allocation
    from rbvk.vk.resource import LIVE
    from rbvk.vk.surface import Surface
    from rbvk.vk.swapchain import Swapchain

    assert glfw.init()
    glfw.window_hint(glfw.CLIENT_API, glfw.NO_API)
    window = glfw.create_window(32, 32, "leak", None, None)
    try:
        with Device(validation=True, instance_extensions=tuple(glfw.get_required_instance_extensions()),
                    device_extensions=("VK_KHR_swapchain",)) as device:
            baseline = ({k: v for k, v in LIVE.items() if v}, Allocation.live_bytes)
            for _ in range(2):
                surface = Surface(device, window)
                chain = Swapchain(device, surface, 32, 32)
                shot = chain.screenshot_buffer()
                assert len(chain.images) >= 2
                for obj in (shot, chain, surface):
                    obj.destroy()
                    obj.destroy()
                assert ({k: v for k, v in LIVE.items() if v}, Allocation.live_bytes) == baseline
    finally:
        glfw.destroy_window(window)
