"""`rbvk render STAGE --interactive`: the dynamic renderer in a GLFW window.

Each loop: poll input (orbit/pan/zoom/fly, light moves, toggles), advance the stage's
time when playing, then the same frame stages as `dynamic.render_frames` (scene at time,
camera, lights, G-buffer, direct light, compose, tone map), blit the display image into
the acquired swapchain image and present it. Per-pass GPU ms go in the window title.
Keys: see `KEYS` (also `rbvk render --help`).
"""
from __future__ import annotations

import logging
import math
import time as clock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..vk.errors import RbvkError

log = logging.getLogger("rbvk.render")

KEYS = """left drag orbit, right/middle drag (or shift) pan, wheel zoom
W A S D fly forward/left/back/right, Q E down/up (shift: faster)
arrows move the main light in the view plane, PageUp/PageDown along the view
space play/pause time samples, , . step back/forward one time code
1 2 3 4 estimator direct / vpl / bidir / reference (unavailable ones say so)
T toggle temporal (reprojection while moving, accumulation while still; the title counts the
  accumulated frames), L toggle direct light, H toggle shadows, - = exposure down/up
B eye-path bounces of bidir: 1, 2, 3, auto (from the albedo), 1, ...
G bidir's ray-bundles from triangles / point splats (imperfect ray-bundle tracing)
R reset the camera, P print per-pass GPU ms, Esc quit"""


@dataclass
class WindowState:
    """What input changes between frames (pure data: `handle_key` is testable)."""

    time: float | None
    time_range: tuple[float, float] | None
    playing: bool = False
    light_offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    message: str = ""
    quit: bool = False
    print_ms: bool = False
    reset_camera: bool = False


def handle_key(name: str, state: WindowState, options, scene_radius: float, view) -> None:
    """Apply one key press (`name`: a glfw key name such as "space", "1", "left")."""
    from .dynamic import ESTIMATORS, available_estimators

    step = 0.05 * scene_radius
    right, up, back = (view.camera_to_world[:3, k] for k in range(3))
    moves = {"left": -right, "right": right, "up": up, "down": -up, "page_up": -back, "page_down": back}
    if name in moves:
        state.light_offset = state.light_offset + moves[name] * step
    elif name in ("1", "2", "3", "4"):
        wanted = ESTIMATORS[int(name) - 1]
        if wanted in available_estimators():
            options.estimator, state.message = wanted, ""
        else:
            state.message = f"{wanted}: GI passes not in this build yet"
    elif name == "t":
        options.temporal = not options.temporal
    elif name == "b":
        options.eye_bounces = {None: 1, 1: 2, 2: 3}.get(options.eye_bounces)  # None: the albedo's default
    elif name == "g":
        options.bundle_geometry = "points" if options.bundle_geometry == "triangles" else "triangles"
    elif name == "l":
        options.direct = not options.direct
    elif name == "h":
        options.shadows = not options.shadows
    elif name in ("minus", "equal"):
        options.exposure_scale *= 0.5 if name == "minus" else 2.0
    elif name == "space" and state.time_range is not None:
        state.playing = not state.playing
    elif name in ("comma", "period") and state.time_range is not None:
        lo, hi = state.time_range
        t = (state.time if state.time is not None else lo) + (1.0 if name == "period" else -1.0)
        state.time = min(max(t, lo), hi)
    elif name == "r":
        state.reset_camera = True
    elif name == "p":
        state.print_ms = True
    elif name == "escape":
        state.quit = True


_KEY_NAMES = {"SPACE": "space", "COMMA": "comma", "PERIOD": "period", "MINUS": "minus", "EQUAL": "equal",
              "LEFT": "left", "RIGHT": "right", "UP": "up", "DOWN": "down", "PAGE_UP": "page_up",
              "PAGE_DOWN": "page_down", "ESCAPE": "escape", "1": "1", "2": "2", "3": "3", "4": "4", "L": "l",
              "H": "h", "B": "b", "R": "r", "P": "p", "T": "t", "G": "g"}


def title(stage: Path, options, gpu_ms: dict, state: WindowState, renderer=None) -> str:
    """The window's title; with the `renderer`, its bounce count and the frames in its running mean."""
    ms = " ".join(f"{k} {v:.1f}" for k, v in gpu_ms.items())
    total = sum(gpu_ms.values())
    t = "" if state.time is None else f" t={state.time:g}{' >' if state.playing else ''}"
    extra = f" | {state.message}" if state.message else ""
    filtered = "+temporal" if options.temporal and options.estimator != "reference" else ""
    count = renderer.eye_bounces if renderer is not None else options.eye_bounces
    bounces = f" x{count}" if options.estimator == "bidir" and count is not None and count > 1 else ""
    if renderer is not None and renderer.accumulated > 0:
        extra = f" | {renderer.accumulated} frames accumulated" + extra
    filtered += "+points" if options.estimator == "bidir" and options.bundle_geometry == "points" else ""
    return f"rbvk {stage.name} [{options.estimator}{bounces}{filtered}]{t} | GPU ms: {ms} = {total:.1f}{extra}"


def run_window(stage: Path, options, frame: float | None, device_name: str | None = None,
               max_frames: int | None = None, on_frame=None) -> None:
    """Open the window and loop until closed (or `max_frames` frames; `on_frame(i,
    screenshot RGBA uint8, renderer)` gets each presented image read back before its
    present: the tests' hook)."""
    try:
        import glfw
    except ImportError:
        raise RbvkError("--interactive needs the glfw package: pip install 'rbvk[interactive]'") from None
    from ..vk.commands import CommandPool
    from ..vk.device import Device
    from ..vk.surface import Surface
    from ..vk.swapchain import Swapchain
    from .camera import OrbitControls
    from .dynamic import (DynamicRenderer, check_estimator, device_features, frame_lights, frame_view,
                          log_new_warnings)
    from .dynamic_scene import load_dynamic_scene

    check_estimator(options.estimator)
    stage = Path(stage)
    scene = load_dynamic_scene(stage, frame, options.tessellation)                             # 1. scene
    if not glfw.init():
        raise RbvkError("cannot open a window: GLFW could not initialise (no X display? set DISPLAY)")
    window = None
    try:
        if not glfw.vulkan_supported():
            raise RbvkError("GLFW finds no Vulkan loader able to present")
        glfw.window_hint(glfw.CLIENT_API, glfw.NO_API)
        window = glfw.create_window(options.width, options.height, f"rbvk {stage.name}", None, None)
        if not window:
            raise RbvkError("glfw.create_window failed")
        extensions = tuple(glfw.get_required_instance_extensions())
        with Device(device_name, instance_extensions=extensions, device_extensions=("VK_KHR_swapchain",),
                    features=device_features(scene)) as device, \
                CommandPool(device, "window/commands") as commands:
            surface = Surface(device, window)
            swapchain = Swapchain(device, surface, options.width, options.height)
            screenshot = swapchain.screenshot_buffer() if on_frame is not None else None
            renderer = DynamicRenderer(device, commands, scene, options)
            try:
                _loop(glfw, window, stage, scene, options, renderer, surface, swapchain, screenshot, frame,
                      max_frames, on_frame, OrbitControls, frame_view, frame_lights, log_new_warnings)
            finally:
                device.wait_idle()
                renderer.destroy()
                if screenshot is not None:
                    screenshot.destroy()
                swapchain.destroy()
                surface.destroy()
    finally:
        if window:
            glfw.destroy_window(window)
        glfw.terminate()


def _loop(glfw, window, stage, scene, options, renderer, surface, swapchain, screenshot, frame, max_frames, on_frame,
          OrbitControls, frame_view, frame_lights, log_new_warnings):
    from ..vk.swapchain import Swapchain

    seen: set = set()
    state = WindowState(frame if frame is not None else (scene.time_range[0] if scene.time_range else None),
                        scene.time_range)
    base = frame_view(scene, options, state.time, seen)
    controls = OrbitControls.around(base, scene.centre, scene.up_axis)
    user_moved = False
    mouse = {"pos": None, "orbit": False, "pan": False}

    def on_key(_w, key, _scancode, action, mods):
        if action != glfw.PRESS:
            return
        name = glfw.get_key_name(key, 0)
        label = next((v for k, v in _KEY_NAMES.items() if getattr(glfw, f"KEY_{k}", None) == key), None)
        handle_key(label or (name or "").lower(), state, options, scene.radius, controls.view)

    def on_button(_w, button, action, mods):
        down = action == glfw.PRESS
        shift = bool(mods & glfw.MOD_SHIFT)
        if button == glfw.MOUSE_BUTTON_LEFT:
            mouse["orbit"], mouse["pan"] = down and not shift, down and shift
        elif button in (glfw.MOUSE_BUTTON_RIGHT, glfw.MOUSE_BUTTON_MIDDLE):
            mouse["pan"] = down
        mouse["pos"] = None

    def on_cursor(_w, x, y):
        nonlocal user_moved
        if mouse["pos"] is not None and (mouse["orbit"] or mouse["pan"]):
            dx, dy = x - mouse["pos"][0], y - mouse["pos"][1]
            if mouse["orbit"]:
                controls.orbit(dx * 0.01, -dy * 0.01)
            else:
                controls.pan(-dx / options.width, dy / options.height)
            user_moved = True
        mouse["pos"] = (x, y)

    def on_scroll(_w, _dx, dy):
        nonlocal user_moved
        controls.zoom(0.9 ** dy)
        user_moved = True

    glfw.set_key_callback(window, on_key)
    glfw.set_mouse_button_callback(window, on_button)
    glfw.set_cursor_pos_callback(window, on_cursor)
    glfw.set_scroll_callback(window, on_scroll)
    fly_keys = {glfw.KEY_W: (0, 0, 1), glfw.KEY_S: (0, 0, -1), glfw.KEY_A: (-1, 0, 0), glfw.KEY_D: (1, 0, 0),
                glfw.KEY_Q: (0, -1, 0), glfw.KEY_E: (0, 1, 0)}
    tcps = float(scene.stage.GetTimeCodesPerSecond() or 24.0)
    last, last_title, i = clock.perf_counter(), 0.0, 0
    active = options.estimator, options.eye_bounces, options.bundle_geometry
    while not glfw.window_should_close(window) and not state.quit and (max_frames is None or i < max_frames):
        glfw.poll_events()
        now = clock.perf_counter()
        dt, last = now - last, now
        fast = 4.0 if glfw.get_key(window, glfw.KEY_LEFT_SHIFT) == glfw.PRESS else 1.0
        for key, (rx, uy, fz) in fly_keys.items():
            if glfw.get_key(window, key) == glfw.PRESS:
                controls.fly(rx * dt * fast, uy * dt * fast, fz * dt * fast)
                user_moved = True
        if state.reset_camera:
            controls, user_moved, state.reset_camera = OrbitControls.around(base, scene.centre, scene.up_axis), False, \
                False
        if state.playing and state.time_range is not None:
            lo, hi = state.time_range
            state.time = lo + ((state.time - lo + dt * tcps) % max(hi - lo, 1e-9))
        if (options.estimator, options.eye_bounces, options.bundle_geometry) != active:  # a key changed the estimator
            renderer.set_estimator(options.estimator)
            active = options.estimator, options.eye_bounces, options.bundle_geometry
        if scene.set_time(state.time):                                                         # 1. scene at t
            renderer.update_scene()
        if not user_moved:                                                                     # 2. camera
            base = frame_view(scene, options, state.time, seen)
            controls.view = base
        lights = frame_lights(scene, options, renderer, state.light_offset)                    # 3. lights
        log_new_warnings(scene, lights.warnings, seen)
        index = swapchain.acquire()
        if index is None:
            swapchain = _rebuild(swapchain, surface, window, glfw)
            continue
        gpu_ms = renderer.render(controls.view, lights,                                        # 4-8, blit
                                 after=lambda cmd: swapchain.record_blit(cmd, index, renderer.display, screenshot))
        if on_frame is not None:
            on_frame(i, swapchain.read_screenshot(screenshot), renderer)
        if not swapchain.present(index):
            swapchain = _rebuild(swapchain, surface, window, glfw)
        i += 1
        if state.print_ms:
            print(title(stage, options, gpu_ms, state, renderer), flush=True)
            state.print_ms = False
        if now - last_title > 0.5:
            glfw.set_window_title(window, title(stage, options, gpu_ms, state, renderer))
            last_title = now


def _rebuild(swapchain, surface, window, glfw):
    """A new swapchain at the window's size (after a resize); the render size stays and
    the blit scales it."""
    from ..vk.swapchain import Swapchain

    width, height = glfw.get_framebuffer_size(window)
    while width == 0 or height == 0:  # minimised
        glfw.wait_events()
        width, height = glfw.get_framebuffer_size(window)
    swapchain.device.wait_idle()
    new = Swapchain(swapchain.device, surface, width, height, old=swapchain)
    swapchain.destroy()
    return new
