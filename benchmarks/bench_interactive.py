"""Per-pass GPU milliseconds of the dynamic renderer (`rbvk render --frames/--interactive`).

Renders `--frames` frames of a stage (default: the Cornell box, whose RectLight is
sampled with `--light-samples` points, each with a cube shadow map) after one warm-up
frame, and prints for each pass (timestamps: gbuffer, direct = shadow maps + lookups,
compose, tonemap) the median GPU ms and its spread (half the interquartile range).
The result is checked as well: on an unoccluded floor under a RectLight at the same
resolution, the relative RMS error of the rendered radiance against the exact polygon
irradiance (usd_io.light_field.rect_irradiance_exact) is reported beside the times.
`--temporal` adds the temporal reprojection pass (and re-randomises the light samples
every frame, as `--temporal on` does).

`--flicker N` measures instead the temporal flicker of the static stage with the
estimator re-randomised every frame (jittered light samples), without and with temporal
reprojection: over N frames after a burn-in, the frame-to-frame relative std (RMS of
x_t - x_{t-1} over surface pixels, divided by their mean radiance), the per-pixel
std over time (RMS over pixels, same divisor), and the relative RMS error of a frame against the accumulated
reference (`--estimator reference`, `--reference-frames` frames).

`--vs-reference NAME` measures instead what a user sees from `rbvk render --frames N`
with the renderer's defaults (every option but the size left as `RenderOptions` has it):
the stage and camera of `benchmarks/references/data/NAME.npz` (a converged Mitsuba 3
path tracing, `d64_mean`) at its size, and at each of `--checkpoints` frames the frame
displayed then against the reference: RMSE over the reference's mean and the mean ratio
over every non-emitter pixel (bench_accuracy's `compared_mask` and `scores`), with the
wall time so far.

    python benchmarks/bench_interactive.py --width 1920 --height 1080
    python benchmarks/bench_interactive.py --width 160 --height 120 --flicker 200
    python benchmarks/bench_interactive.py --vs-reference cornell --checkpoints 1,8,64
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from tests.render import scenes  # noqa: E402  (the tests' stage builder)


def rect_stage(path: Path) -> Path:
    rect = scenes.rect_light(10.0, 0.8, 0.5, (0.2, 1.2, -0.1), (-90.0, 0.0, 0.0))
    return scenes.write_stage(path, scenes.material("Grey", (0.5, 0.5, 0.5)), scenes.ground(), rect,
                              scenes.camera_down())


def frames_ms(device, commands, stage, options, frames: int):
    from rbvk.render.dynamic import DynamicRenderer, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    scene = load_dynamic_scene(stage)
    renderer = DynamicRenderer(device, commands, scene, options)
    try:
        view = frame_view(scene, options, None, set())
        lights = frame_lights(scene, options, renderer)
        renderer.render(view, lights)  # warm-up
        runs, wall = [], []
        for _ in range(frames):
            t0 = time.perf_counter()
            runs.append(dict(renderer.render(view, lights)))
            wall.append((time.perf_counter() - t0) * 1e3)
        radiance = renderer.read_radiance()
        position = renderer.gbuffer.position.read(commands)
    finally:
        renderer.destroy()
    return runs, wall, radiance, position, scene, len(lights.samples)


def frame_sequence(device, commands, stage, options, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """(frames, H, W) red radiance of consecutive frames of a static stage, and the surface mask."""
    from rbvk.render.dynamic import DynamicRenderer, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    scene = load_dynamic_scene(stage)
    renderer = DynamicRenderer(device, commands, scene, options)
    try:
        view = frame_view(scene, options, None, set())
        out = []
        for _ in range(frames):
            renderer.render(view, frame_lights(scene, options, renderer))
            out.append(renderer.read_radiance()[..., 0].astype(np.float64))
        surface = renderer.gbuffer.position.read(commands)[..., 3] > 0
    finally:
        renderer.destroy()
    return np.stack(out), surface


def flicker_table(device, commands, stage, options, frames: int, reference_frames: int, burn_in: int = 20) -> None:
    from dataclasses import replace

    reference, surface = frame_sequence(device, commands, stage, replace(options, estimator="reference"),
                                        reference_frames)
    converged = reference[-1][surface]
    scale = converged.mean()
    print(f"| temporal | alpha | frame-to-frame relative std | per-pixel relative std over time | "
          f"relative RMS error vs the {reference_frames}-frame reference | temporal GPU ms |")
    print("|---|---|---|---|---|---|")
    for temporal in (False, True):
        opts = replace(options, resample=True, temporal=temporal)
        x, _ = frame_sequence(device, commands, stage, opts, frames + burn_in)
        x = x[burn_in:][:, surface]
        step = np.sqrt(np.mean(np.diff(x, axis=0) ** 2)) / scale
        spread = np.sqrt(np.mean(x.var(axis=0))) / scale
        error = np.sqrt(np.mean((x - converged) ** 2)) / scale
        ms = "-"
        if temporal:
            ms = f"{np.median([r['temporal'] for r in frames_ms(device, commands, stage, opts, 5)[0]]):.2f}"
        print(f"| {'on' if temporal else 'off'} | {options.temporal_alpha if temporal else '-'} | {step:.2%} | "
              f"{spread:.2%} | {error:.2%} | {ms} |")
    a = options.temporal_alpha
    print(f"i.i.d. prediction: std ratio sqrt(a / (2 - a)) = {math.sqrt(a / (2 - a)):.3f}, frame-to-frame "
          f"ratio a / sqrt(2 - a) = {a / math.sqrt(2 - a):.3f}")


def reference_table(device, commands, name: str, checkpoints: list[int], options) -> None:
    """The default renderer's frames against the converged reference NAME (module docstring)."""
    from dataclasses import replace

    from bench_accuracy import compared_mask, scores
    from rbvk.render.dynamic import DynamicRenderer, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    data = np.load(ROOT / "benchmarks" / "references" / "data" / f"{name}.npz")
    reference = data["d64_mean"].astype(np.float64)
    h, w = reference.shape[:2]
    mask = compared_mask(data["prim_id"], data["emitter"], data["back"])
    options = replace(options, width=w, height=h, camera=str(data["camera"]))
    scene = load_dynamic_scene(ROOT / str(data["stage"]))
    renderer = DynamicRenderer(device, commands, scene, options)
    print(f"{device.record.name}, {time.strftime('%Y-%m-%d')}, {data['stage']} {w}x{h} from {data['camera']}, "
          f"defaults: estimator {options.estimator}, eye bounces {renderer.eye_bounces}, temporal {options.temporal}; "
          f"{int(mask.sum())} compared pixels")
    print("| frames | wall s (cumulative) | rmse / mean | mean ratio | low-frequency rmse / mean (8x8) |")
    print("|---|---|---|---|---|")
    try:
        view = frame_view(scene, options, None, set())
        t0 = time.perf_counter()
        for i in range(1, max(checkpoints) + 1):
            renderer.render(view, frame_lights(scene, options, renderer))
            if i in checkpoints:
                image = renderer.read_radiance()[..., :3].astype(np.float64)
                wall = time.perf_counter() - t0
                s = scores(image, reference, mask)
                print(f"| {i} | {wall:.1f} | {s['rmse_over_mean']:.2%} | {s['mean_ratio']:.4f} | "
                      f"{s['lowfreq_rmse_over_mean']:.2%} |", flush=True)
    finally:
        renderer.destroy()


def rect_error(device, commands, options) -> float:
    """With fixed (not re-randomised) light samples, after 3 frames: with --temporal the
    pass has history by then, which must leave a still frame as it is."""
    from dataclasses import replace

    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    with tempfile.TemporaryDirectory() as tmp:
        stage = rect_stage(Path(tmp) / "rect.usda")
        _, _, radiance, position, scene, _ = frames_ms(device, commands, stage, replace(options, resample=False), 3)
        [light] = load_lights(str(stage))
    hit = position[..., 3] > 0
    world = position[hit][:, :3].astype(np.float64) + scene.centre
    step = max(1, len(world) // 4000)  # the exact formula runs per point in Python
    pick = np.arange(0, len(world), step)
    exact = np.array([rect_irradiance_exact(light, p, np.array([0.0, 1.0, 0.0]))[0] for p in world[pick]])
    got = radiance[hit][pick, 0] * math.pi / 0.5
    return float(np.sqrt(np.mean((got - exact) ** 2)) / np.sqrt(np.mean(exact ** 2)))


def main(argv=None) -> int:
    from rbvk.render.dynamic import RenderOptions
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--stage", type=Path, default=ROOT / "examples" / "cornell_box.usda")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--light-samples", type=int, default=4)
    ap.add_argument("--cube-face", type=int, default=256)
    ap.add_argument("--estimator", default="direct", help="direct, or vpl where the GI passes are in the build")
    ap.add_argument("--temporal", action="store_true", help="with the temporal reprojection pass")
    ap.add_argument("--flicker", type=int, default=0, metavar="N", help="measure temporal flicker over N frames")
    ap.add_argument("--reference-frames", type=int, default=256)
    ap.add_argument("--vs-reference", metavar="NAME", help="the defaults' frames against references/data/NAME.npz")
    ap.add_argument("--checkpoints", default="1,8,64", help="with --vs-reference: frame counts to score")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    if args.vs_reference:
        with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
            reference_table(device, commands, args.vs_reference, [int(c) for c in args.checkpoints.split(",")],
                            RenderOptions())
        return 0
    options = RenderOptions(args.width, args.height, light_samples=args.light_samples, cube_face=args.cube_face,
                            estimator=args.estimator, temporal=args.temporal)
    with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
        if args.flicker:
            print(f"{device.record.name}, {time.strftime('%Y-%m-%d')}, {args.stage.name} {args.width}x{args.height}, "
                  f"{args.estimator}, {args.light_samples} jittered light samples a frame, {args.flicker} frames")
            flicker_table(device, commands, args.stage, options, args.flicker, args.reference_frames)
            return 0
        runs, wall, radiance, _, _, n_samples = frames_ms(device, commands, args.stage, options, args.frames)
        assert np.isfinite(radiance).all() and radiance[..., :3].max() > 0, "the frame is black or not finite"
        error = rect_error(device, commands, options)
        name = device.record.name
    print(f"{name}, {time.strftime('%Y-%m-%d')}, {args.stage.name} {args.width}x{args.height}, {args.estimator}, "
          f"{n_samples} light samples (cube face {args.cube_face}), {args.frames} frames after 1 warm-up")
    print("| pass | GPU ms (median) | +- (half IQR) |")
    print("|---|---|---|")
    totals = []
    passes = list(dict.fromkeys(k for r in runs for k in r))  # gbuffer, direct, gi/*, compose, tonemap
    for p in passes + ["total"]:
        v = np.array([sum(r.values()) if p == "total" else r.get(p, 0.0) for r in runs])
        q1, med, q3 = np.percentile(v, [25, 50, 75])
        print(f"| {p} | {med:.2f} | {(q3 - q1) / 2:.2f} |")
        totals.append(med)
    w = np.percentile(wall, [25, 50, 75])
    print(f"| host wall per frame (submit + wait) | {w[1]:.2f} | {(w[2] - w[0]) / 2:.2f} |")
    print(f"rect-light check at {args.width}x{args.height}, {args.light_samples} samples: relative RMS error of "
          f"the floor radiance vs the exact polygon irradiance {error:.2%}")
    assert error < 0.1, "the direct light is wrong"
    return 0


if __name__ == "__main__":
    sys.exit(main())
