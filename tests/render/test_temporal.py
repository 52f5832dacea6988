"""Temporal reprojection (rbvk/passes/temporal.py) and the accumulated reference of the
dynamic renderer, headless with the validation layers on, against independent answers:

- flicker: on a static scene with a per-frame re-randomised rect light (one jittered
  point a frame) seen by a camera that moves every frame (by 0.1 um: reprojection, not
  accumulation, yet every pixel lands on its own texel), the filtered sequence is the
  exponential blend of the unfiltered one (numpy), its temporal variance falls by
  a / (2 - a) (checked against the spread of the same blend over shuffled frame orders),
  and its mean is the unfiltered mean;
- a camera pan: the history lands where a numpy reprojection (bilinear, with the same
  agreement tests) puts it, and disoccluded pixels are the current frame alone;
- a moving object: the pixels it uncovers are rejected (history length 1) and equal the
  frame rendered without history (no trail); its own pixels follow it (motion vectors);
- a light jumping between time codes: the history is reset, so the first frame after
  the jump is already the exact irradiance from the new position;
- the reference, and --temporal on (the default) while nothing moves: the running mean of
  independent frames converges to the exact polygon irradiance of a RectLight as
  1 / sqrt(frames);
- a camera move ends the running mean: the frame reprojects, its history counts as
  1 / alpha frames, and the next still frames start a new mean on it.
"""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tests.render import scenes

pytestmark = pytest.mark.gpu
ALBEDO = 0.5


def run(device, commands, path, width, height, steps, read=("radiance",), **options):
    """Render `steps` [(time, camera offset in metres or None)] with one renderer;
    returns per frame a dict of the `read` images ("radiance", "position", "normal",
    "motion", "history": the temporal pass's irradiance output, w = history length) and
    "clip" (centre-relative world-to-clip), "world_clip" (from world metres), "eye"
    (centre-relative), "centre", "ms" and "accumulated" (frames in the running mean)."""
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    options.setdefault("estimator", "direct")  # the temporal rules on direct light (the GI stage: its own tests)
    options.setdefault("temporal", False)  # each test asks for the pass it checks
    opts = RenderOptions(width, height, **options)
    scene = load_dynamic_scene(path, steps[0][0])
    renderer = DynamicRenderer(device, commands, scene, opts)
    out = []
    try:
        for t, offset in steps:
            if scene.set_time(t):
                renderer.update_scene()
            view = frame_view(scene, opts, t, set())
            if offset is not None:
                moved = view.camera_to_world.copy()
                moved[:3, 3] += offset
                view = replace(view, camera_to_world=moved)
            renderer.render(view, frame_lights(scene, opts, renderer))
            frame = {"clip": view.world_to_clip(scene.centre), "world_clip": view.world_to_clip(np.zeros(3)),
                     "eye": view.eye - scene.centre, "centre": scene.centre.copy(), "ms": renderer.gpu_ms,
                     "accumulated": renderer.accumulated}
            for name in read:
                if name == "radiance":
                    frame[name] = renderer.read_radiance().astype(np.float64)
                elif name == "history":
                    frame[name] = renderer.temporal.history(commands).astype(np.float64)
                else:
                    frame[name] = renderer.gbuffer.images[name].read(commands).astype(np.float64)
            out.append(frame)
    finally:
        renderer.destroy()
    return out


def rect_over_plane(tmp_path):
    rect = scenes.rect_light(10.0, 0.8, 0.5, (0.2, 0.8, -0.1), (-90.0, 20.0, 0.0))
    return scenes.write_stage(tmp_path / "rect.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(), rect,
                              scenes.camera_down())


def blend(x: np.ndarray, alpha: float) -> np.ndarray:
    """The temporal pass's rule on a static pixel: y0 = x0, then
    y_t = mix(y_{t-1}, x_t, max(alpha, 1 / (t + 1)))."""
    y = np.empty_like(x)
    y[0] = x[0]
    for t in range(1, len(x)):
        a = max(alpha, 1.0 / (t + 1))
        y[t] = y[t - 1] * (1 - a) + x[t] * a
    return y


def test_flicker_falls_by_the_blend_factor_and_the_mean_is_kept(device, commands, tmp_path):
    path = rect_over_plane(tmp_path)
    alpha, frames, burn_in = 0.25, 200, 24
    common = dict(light_samples=1, cube_face=64, resample=True, temporal_alpha=alpha)
    steps = [(None, np.array([1e-7 * (i % 2), 0.0, 0.0])) for i in range(frames)]  # never still: no accumulation
    raw = np.stack([f["radiance"][..., 0] for f in run(device, commands, path, 16, 16, steps, **common)])
    filtered = np.stack([f["radiance"][..., 0] for f in run(device, commands, path, 16, 16, steps, temporal=True,
                                                            **common)])
    lit = raw.mean(axis=0) > 0.05 * raw.mean(axis=0).max()
    assert lit.sum() > 100 and raw[:, lit].std(axis=0).min() > 0, "the estimator must be random from frame to frame"
    # the pass computes exactly the blend of the unfiltered frames (same seeds)
    np.testing.assert_allclose(filtered[:, lit], blend(raw[:, lit], alpha), rtol=2e-4, atol=1e-7)
    # its temporal variance (after the blend settles) falls by a / (2 - a) for i.i.d. frames
    def ratio(x, y):
        return float(np.mean(y[burn_in:].var(axis=0)) / np.mean(x[burn_in:].var(axis=0)))

    measured = ratio(raw[:, lit], filtered[:, lit])
    rng = np.random.default_rng(1)
    shuffled = [ratio(x, blend(x, alpha)) for x in (raw[rng.permutation(frames)][:, lit] for _ in range(100))]
    predicted = alpha / (2 - alpha)
    spread = float(np.std(shuffled))
    assert abs(np.mean(shuffled) - predicted) < 0.15 * predicted, (np.mean(shuffled), predicted)
    assert abs(measured - predicted) < 4 * spread + 0.02 * predicted, (measured, predicted, spread)
    # unbiased: the filtered mean is the unfiltered mean, up to the blend's end terms
    # (sum of (x_t - y_{t-1}) telescopes to (y_T - y_0) / a)
    end_terms = (np.abs(filtered[-1] - filtered[burn_in - 1]) + raw[:, lit].std()) / (alpha * (frames - burn_in))
    gap = np.abs(filtered[burn_in:].mean(axis=0) - raw[burn_in:].mean(axis=0))[lit]
    assert np.all(gap <= 2 * end_terms[lit] + 1e-6), gap.max()
    assert "temporal" in run(device, commands, path, 8, 8, [(None, None)], temporal=True, cube_face=64)[0]["ms"]


def _reprojection(prev, cur, alpha_now):
    """Numpy version of the temporal pass for a static scene (previous position = current
    position): per pixel of `cur`, the bilinear taps of `prev` at its reprojection through
    the previous camera, each agreeing with the pixel's surface or not (decided with a
    margin around the pass's thresholds). Returns (expected radiance, pixels clearly
    accepted, pixels clearly rejected)."""
    from rbvk.passes.temporal import DEPTH_TOLERANCE, MIN_WEIGHT, NORMAL_COS

    h, w = cur["position"].shape[:2]
    p = cur["position"][..., :3].reshape(-1, 3)
    n = cur["normal"][..., :3].reshape(-1, 3)
    ids = cur["motion"][..., 3].reshape(-1)
    surface = cur["position"][..., 3].reshape(-1) > 0
    clip = np.c_[p, np.ones(len(p))] @ prev["clip"].T
    f = (clip[:, :2] / clip[:, 3:] * 0.5 + 0.5) * [w, h] - 0.5
    base = np.floor(f).astype(int)
    frac = f - base
    tolerance = DEPTH_TOLERANCE * np.linalg.norm(p - prev["eye"], axis=1)
    prev_p = prev["position"][..., :3].reshape(-1, 3)
    prev_n = prev["normal"][..., :3].reshape(-1, 3)
    prev_id = prev["motion"][..., 3].reshape(-1)
    prev_rad = prev["radiance"][..., :3].reshape(-1, 3)
    weight = np.zeros(len(p))
    history = np.zeros((len(p), 3))
    unclear = np.zeros(len(p), bool)
    for ox, oy in ((0, 0), (1, 0), (0, 1), (1, 1)):
        tx, ty = base[:, 0] + ox, base[:, 1] + oy
        wk = (frac[:, 0] if ox else 1 - frac[:, 0]) * (frac[:, 1] if oy else 1 - frac[:, 1])
        inside = (wk > 0) & (tx >= 0) & (ty >= 0) & (tx < w) & (ty < h)
        k = np.where(inside, ty * w + tx, 0)
        plane = np.abs(np.einsum("ni,ni->n", prev_p[k] - p, n))
        cos = np.einsum("ni,ni->n", prev_n[k], n)
        same_id = prev_id[k] == ids
        agree = inside & same_id & (cos > NORMAL_COS + 0.02) & (plane < 0.5 * tolerance)
        disagree = ~inside | ~same_id | (cos < NORMAL_COS - 0.02) | (plane > 2 * tolerance)
        unclear |= ~agree & ~disagree & (wk > 1e-3)
        weight += np.where(agree, wk, 0.0)
        history += np.where(agree, wk, 0.0)[:, None] * prev_rad[k]
    accept = surface & (clip[:, 3] > 0) & ~unclear & (weight >= 2 * MIN_WEIGHT)
    reject = surface & ~unclear & ((weight <= 0.5 * MIN_WEIGHT) | (clip[:, 3] <= 0))
    cur_rad = cur["radiance"][..., :3].reshape(-1, 3)
    expected = cur_rad.copy()
    history = history / np.maximum(weight, 1e-30)[:, None]
    expected[accept] = (1 - alpha_now) * history[accept] + alpha_now * cur_rad[accept]
    return expected.reshape(h, w, 3), accept.reshape(h, w), reject.reshape(h, w)


def test_camera_pan_lands_history_where_numpy_reprojects_it(device, commands, tmp_path):
    """A box on a plane under a rect light sampled at one random point a frame (so the
    two frames differ everywhere); the camera moves 0.85 m sideways and 0.2 m up between
    them. Frame 2 = 0.5 history + 0.5 current (history one frame long) where the
    reprojected taps agree, the current frame alone where the box disoccludes."""
    rect = scenes.rect_light(20.0, 0.8, 0.5, (0.4, 1.5, -0.3), (-90.0, 20.0, 0.0))
    path = scenes.write_stage(tmp_path / "pan.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.box((-0.4, 0.0, -0.4), (0.2, 1.2, 0.2)), rect, scenes.camera_down())
    steps = [(None, None), (None, np.array([0.8, 0.2, 0.3]))]
    read = ("radiance", "position", "normal", "motion")
    common = dict(light_samples=1, cube_face=64, resample=True)
    size = (48, 40)
    plain = run(device, commands, path, *size, steps, read, **common)
    filtered = run(device, commands, path, *size, steps, read + ("history",), temporal=True, **common)
    np.testing.assert_array_equal(filtered[0]["radiance"], plain[0]["radiance"])  # a reset frame is the frame
    expected, accept, reject = _reprojection(plain[0], plain[1], alpha_now=0.5)
    got = filtered[1]["radiance"][..., :3]
    assert accept.sum() > 400 and reject.sum() > 20, (accept.sum(), reject.sum())
    np.testing.assert_allclose(got[accept], expected[accept], rtol=2e-3, atol=1e-5)
    np.testing.assert_array_equal(got[reject], plain[1]["radiance"][..., :3][reject])
    length = filtered[1]["history"][..., 3]
    assert np.all(length[accept] > 1.99) and np.all(length[reject] == 1.0)
    # and the history did matter: the two frames' lighting differs on the accepted pixels
    assert np.abs(plain[1]["radiance"][..., 0] - expected[..., 0])[accept].max() > 0.05 * got[accept].max()


def test_a_moving_box_leaves_no_trail(device, commands, tmp_path):
    """A box translated between time codes under a sun straight down (its shadow hides
    under it), a fixed camera: ground pixels the box uncovered (numpy: its first-time
    silhouette, ground now) are rejected and equal the frame rendered without history;
    the box's own pixels reproject onto where it was (motion vectors: accepted)."""
    from tests.render.rays import first_hit, pixel_rays

    lo, hi = (-0.25, 0.0, -0.25), (0.25, 0.4, 0.25)
    moves = {1: (-0.6, 0.0, 0.2), 2: (0.1, 0.0, -0.1)}
    path = scenes.write_stage(tmp_path / "anim.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.box(lo, hi, "Grey", moves), scenes.distant_light(3.0, (-90.0, 0, 0)),
                              scenes.camera_down(), time_range=(1, 2))
    steps = [(1.0, None), (2.0, None)]
    size = 64
    filtered = run(device, commands, path, size, size, steps, ("radiance", "history", "position"), temporal=True)
    [fresh] = run(device, commands, path, size, size, [(2.0, None)], ("radiance", "motion"))
    origins, dirs = pixel_rays(filtered[0]["world_clip"], size, size)
    covered = {t: np.isfinite(first_hit(origins, dirs, scenes.box_triangles(lo, hi, moves[t]))).reshape(size, size)
               for t in (1, 2)}
    keep = ~(scenes.near_edge(covered[1], 1) | scenes.near_edge(covered[2], 1))
    uncovered = covered[1] & ~covered[2] & keep
    length = filtered[1]["history"][..., 3]
    assert uncovered.sum() > 30
    assert np.all(length[uncovered] == 1.0), "uncovered pixels kept history"
    np.testing.assert_array_equal(filtered[1]["radiance"][uncovered], fresh["radiance"][uncovered])
    top = np.abs(filtered[1]["position"][..., 1] + filtered[1]["centre"][1] - hi[1]) < 1e-4
    box_now = covered[2] & ~covered[1] & keep & top  # the box's top where it was not before
    assert box_now.sum() > 30 and np.all(length[box_now] > 1.99), "the box lost its history though it only moved"
    static_ground = ~covered[1] & ~covered[2] & keep & (filtered[1]["position"][..., 3] > 0)
    assert np.all(length[static_ground] > 1.99)
    # no trail anywhere: the lighting is deterministic, so the filtered frame is the fresh one
    np.testing.assert_allclose(filtered[1]["radiance"][keep], fresh["radiance"][keep], rtol=1e-4, atol=1e-6)


def test_a_fast_moving_light_resets_the_history(device, commands, tmp_path):
    """A SphereLight jumping 1.5 m between time codes: the light's parameters changed, so
    the history is reset and the first frame after the jump is already the exact sphere
    irradiance from its new position; the next frame builds on it (length 2)."""
    r, intensity = 0.1, 8.0
    positions = {1: (-0.9, 0.8, 0.2), 2: (0.6, 0.8, -0.5)}
    path = scenes.jumping_sphere_light(tmp_path / "moving.usda", positions, intensity, r)
    frames = run(device, commands, path, 32, 32, [(1.0, None)] * 3 + [(2.0, None)] * 2,
                 ("radiance", "history", "position"), temporal=True, cube_face=64)
    jump = frames[3]
    hit = jump["position"][..., 3] > 0
    from rbvk.render.dynamic_scene import load_dynamic_scene

    world = jump["position"][..., :3][hit] + load_dynamic_scene(path, 2.0).centre
    exact = scenes.sphere_radiance(world, positions[2], intensity, r, ALBEDO)
    np.testing.assert_allclose(jump["radiance"][hit][:, 0], exact, rtol=2e-3)
    assert np.all(jump["history"][..., 3][hit] == 1.0) and np.all(frames[4]["history"][..., 3][hit] == 2.0)
    assert np.all(frames[2]["history"][..., 3][hit] == 3.0)
    np.testing.assert_allclose(frames[4]["radiance"][hit][:, 0], exact, rtol=2e-3)


@pytest.mark.parametrize("accumulating", [dict(estimator="reference"), dict(temporal=True)],
                         ids=["reference", "temporal"])
def test_still_frames_converge_to_the_exact_rect_irradiance(device, commands, tmp_path, accumulating):
    """--estimator reference, or --temporal on while nothing moves, over a RectLight on a
    plane (one jittered point a frame): the accumulated frame is the running mean of the
    independent frames (rendered without accumulation with the same seeds), its squared
    error against the exact polygon irradiance falls as 1 / frames (within chi-square
    bounds of the single-frame variance), and it is unbiased."""
    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    path = rect_over_plane(tmp_path)
    frames, size = 64, 16
    common = dict(light_samples=1, cube_face=64)
    steps = [(None, None)] * frames
    acc = run(device, commands, path, size, size, steps, ("radiance", "position"), **accumulating, **common)
    single = np.stack([f["radiance"][..., 0] for f in run(device, commands, path, size, size, steps, resample=True,
                                                          **common)])
    running = np.stack([f["radiance"][..., 0] for f in acc])
    assert [f["accumulated"] for f in acc] == list(range(1, frames + 1))
    hit = acc[0]["position"][..., 3] > 0
    [light] = load_lights(str(path))
    from rbvk.render.dynamic_scene import load_dynamic_scene

    world = acc[0]["position"][..., :3][hit] + load_dynamic_scene(path).centre
    exact = np.array([rect_irradiance_exact(light, p, np.array([0.0, 1.0, 0.0]))[0] for p in world]) * ALBEDO / math.pi
    np.testing.assert_allclose(running[:, hit], np.cumsum(single[:, hit], axis=0) / np.arange(1, frames + 1)[:, None],
                               rtol=1e-4, atol=1e-7)
    variance = single[:, hit].var(axis=0, ddof=1).mean()  # single-frame variance, mean over pixels
    mse = ((running[:, hit] - exact) ** 2).mean(axis=1)
    for n in (1, 4, 16, 64):
        # mean over correlated pixels of a squared mean of n i.i.d. errors: at least one
        # degree of freedom, so below 10.8 x its expectation (chi-square_1, 99.9 %)
        assert mse[n - 1] < 10.8 * variance / n, (n, mse[n - 1], variance / n)
    assert mse[63] < mse[0] / 8, "no 1 / frames convergence"
    z = (single[:, hit].mean(axis=0) - exact) / np.sqrt(single[:, hit].var(axis=0, ddof=1) / frames)
    assert np.sqrt(np.mean(z ** 2)) < 3.0, "biased"
    print(f"single frame: RMS error {np.sqrt(mse[0]) / exact.mean():.1%}, {frames} frames: "
          f"{np.sqrt(mse[63]) / exact.mean():.2%} of the mean radiance")


def test_reference_resets_when_the_camera_moves(device, commands, tmp_path):
    path = rect_over_plane(tmp_path)
    steps = [(None, None)] * 3 + [(None, np.array([0.1, 0.0, 0.0]))] * 2
    frames = run(device, commands, path, 8, 8, steps, ("history", "position"), estimator="reference", cube_face=64)
    hit = frames[0]["position"][..., 3] > 0
    assert [float(f["history"][..., 3][hit].max()) for f in frames] == [1.0, 2.0, 3.0, 1.0, 2.0]


def test_a_camera_move_ends_the_running_mean(device, commands, tmp_path):
    """--temporal on: 12 still frames accumulate (history length 12); a move (0.1 um, so
    every pixel reprojects onto its own texel) reprojects, and its history is capped at
    1 / alpha frames (what an exponential blend of weight alpha is worth), not the 12 it
    saw: the still frames after it start a new mean on it."""
    path = rect_over_plane(tmp_path)
    alpha = 0.15
    steps = [(None, None)] * 12 + [(None, np.array([1e-7, 0.0, 0.0]))] * 3
    frames = run(device, commands, path, 8, 8, steps, ("history", "position"), temporal=True, cube_face=64,
                 light_samples=1, temporal_alpha=alpha)
    hit = frames[0]["position"][..., 3] > 0
    assert hit.sum() > 40
    assert [f["accumulated"] for f in frames] == list(range(1, 13)) + [1, 2, 3]
    length = np.array([np.median(f["history"][..., 3][hit]) for f in frames])
    np.testing.assert_allclose(length, list(range(1, 13)) + [1 / alpha, 1 / alpha + 1, 1 / alpha + 2], rtol=1e-5)


def test_history_rules():
    from rbvk.passes.temporal import ACCUMULATE, REPROJECT, RESET
    from rbvk.render.history import HistoryKey, history_mode

    key = HistoryKey(b"light", ("direct", True, True, 4, False), 12, b"camera", 1)
    assert history_mode(None, key, False) == RESET and history_mode(None, key, True) == RESET
    assert history_mode(key, key, False) == ACCUMULATE and history_mode(key, key, True) == ACCUMULATE
    moved_camera, later = replace(key, camera=b"other"), replace(key, geometry=2)
    assert history_mode(key, moved_camera, False) == REPROJECT and history_mode(key, later, False) == REPROJECT
    assert history_mode(key, moved_camera, True) == RESET and history_mode(key, later, True) == RESET
    for changed in (replace(key, lights=b"moved"), replace(key, switches=("direct", False, True, 4, False)),
                    replace(key, triangles=13)):
        assert history_mode(key, changed, False) == RESET and history_mode(key, changed, True) == RESET


def test_cli_temporal_and_reference_frames(tmp_path):
    from click.testing import CliRunner

    from rbvk.cli.main import main

    path = rect_over_plane(tmp_path)
    for extra in (["--temporal", "on"], ["--estimator", "reference"]):
        out = tmp_path / extra[-1]
        result = CliRunner().invoke(main, ["render", str(path), "--frames", "2", "-o", str(out), "--width", "16",
                                           "--height", "12", *extra])
        assert result.exit_code == 0, result.output
        assert len(list(out.iterdir())) == 2 and "temporal" in result.output


def test_reference_accumulates_the_gi_stage_too(device, commands):
    """Where the GI passes are in the build: the reference's frame is the running mean of
    the vpl estimator's frames drawn with the same seeds (each frame a new VPL set), on
    the Cornell box's ceiling, which only indirect light reaches."""
    from pathlib import Path

    from rbvk.render.gi_stage import gi_available

    if not gi_available():
        pytest.skip("the GI passes (rbvk.render.gi.indirect) are not in this build")
    cornell = Path(__file__).resolve().parents[2] / "examples" / "cornell_box.usda"
    steps = [(None, None)] * 5
    common = dict(light_samples=1, cube_face=64)
    acc = run(device, commands, cornell, 32, 24, steps, ("radiance", "position"), estimator="reference", **common)
    single = np.stack([f["radiance"][..., :3] for f in run(device, commands, cornell, 32, 24, steps,
                                                           estimator="vpl", resample=True, **common)])
    position = acc[0]["position"]
    ceiling = (position[..., 3] > 0) & (position[..., 1] + acc[0]["centre"][1] > 1.99)
    assert ceiling.sum() > 20
    values = single[:, ceiling]
    assert values.min() >= 0 and np.ptp(values.mean(axis=(1, 2))) > 0, "the VPL sets must differ between frames"
    running = np.cumsum(values, axis=0) / np.arange(1, 6)[:, None, None]
    for f, expected in zip(acc, running):
        np.testing.assert_allclose(f["radiance"][..., :3][ceiling], expected, rtol=1e-4, atol=1e-7)


def test_window_keys_toggle_temporal_and_pick_the_reference():
    from pathlib import Path

    from rbvk.render.camera import View, look_at
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import WindowState, handle_key, title

    view = View(look_at(np.array([0.0, 0.0, 5.0]), np.zeros(3), np.array([0.0, 1.0, 0.0])), np.eye(4), 1.0)
    state, options = WindowState(None, None), RenderOptions(estimator="direct", temporal=False)
    assert not options.resamples
    handle_key("t", state, options, 2.0, view)
    assert options.temporal and options.resamples
    assert "[direct+temporal]" in title(Path("s.usda"), options, {"temporal": 1.25}, state)
    assert "temporal 1.2" in title(Path("s.usda"), options, {"temporal": 1.25}, state)
    handle_key("t", state, options, 2.0, view)
    handle_key("4", state, options, 2.0, view)
    assert not options.temporal and options.estimator == "reference" and options.resamples and not state.message


def test_window_title_counts_the_accumulated_frames():
    from pathlib import Path
    from types import SimpleNamespace

    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import WindowState, title

    state, options = WindowState(None, None), RenderOptions()  # the defaults: bidir, temporal, bounces from albedo
    still = title(Path("s.usda"), options, {}, state, SimpleNamespace(eye_bounces=7, accumulated=5))
    assert "[bidir x7+temporal]" in still and "5 frames accumulated" in still
    assert "accumulated" not in title(Path("s.usda"), options, {}, state, SimpleNamespace(eye_bounces=7, accumulated=0))


def test_time_steps_that_move_nothing_still_accumulate(device, commands, tmp_path):
    """`rbvk render --frames` steps the time code of a stage that authors a time range
    (examples/cornell_box.usda: 1..1, nothing animated): the re-read triangles are the
    same, so the frames accumulate; a sphere light that jumps between time codes resets."""
    path = scenes.write_stage(tmp_path / "still.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.distant_light(3.0), scenes.camera_down(), time_range=(1, 1))
    frames = run(device, commands, path, 8, 8, [(1.0 + i, None) for i in range(4)], temporal=True, cube_face=64)
    assert [f["accumulated"] for f in frames] == [1, 2, 3, 4]
    jumping = scenes.jumping_sphere_light(tmp_path / "moving.usda", {1: (-0.9, 0.8, 0.2), 2: (0.6, 0.8, -0.5)}, 8.0,
                                          0.1)
    frames = run(device, commands, jumping, 8, 8, [(1.0, None), (1.0, None), (2.0, None), (2.0, None)], temporal=True,
                 cube_face=64)
    assert [f["accumulated"] for f in frames] == [1, 2, 1, 2]
