"""VPL-only against bidirectional (VPLs + eye subpaths along ray-bundles, MIS) on the
Cornell box: the seed's comparison (issue 4, section 3).

Fixed camera (/Camera) and light (the ceiling RectLight). Each estimator renders
`--frames` frames after a warm-up, every frame with fresh VPLs and fresh bundle
directions. Reported per estimator:

- frame time: median GPU ms of all passes (timestamps) and the host wall time per frame;
- error of one frame against the reference: relative RMS over the surface pixels of the
  exposed radiance (direct + indirect: the direct part is the same in every frame), and
  the 99.9th percentile of the per-pixel relative error (the spikes);
- error at equal frame time: each estimator's frames averaged over the same time budget
  (`--budget-frames` bidirectional frame times; VPL-only fits more frames in it);
- temporal flicker: sqrt of the mean per-pixel variance between consecutive frames
  (mean of (f_i+1 - f_i)^2 / 2) over the reference's mean, on the static scene.

Two references, both reported:
- **bake** (independent): `rbvk bake --bounces 1` minus `--bounces 0` of the same stage
  (radiance exchange along 4096 ray-bundle directions, target error 0.5 %), rendered from
  the same camera (`rbvk render` of the baked stages): one bounce of indirect light, the
  same integral both dynamic estimators estimate. Errors against it are of the indirect
  part (frame minus the direct-only frame), so they hold noise, spikes and bias. The
  bakes are written once under `--out` and reused (about 4 minutes on lavapipe).
- **accumulated**: the mean of `--reference-frames` bidirectional frames (re-randomised
  VPLs and directions, what the accumulated-reference mode will do); against it the
  errors are each estimator's noise and spikes only.
Images (`--out`, default benchmarks/out/): one frame of each estimator, the
accumulated reference and the bake's direct + indirect, side by side, `bidir_compare.png`.

    python benchmarks/bench_bidir.py                          # lavapipe, 160 x 120
    python benchmarks/bench_bidir.py --width 1920 --height 1080 --device nvidia
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)


def run_frames(device, commands, scene, options, frames: int, first_seed: int | None = None, after=None):
    """(frames, H, W, 3) exposed radiance, per-frame GPU ms dicts and wall ms, and the hit mask.
    `first_seed`: the measured frames' seeds start there (with options.resample);
    `after(renderer)` runs once they are rendered."""
    from rbvk.render.dynamic import DynamicRenderer, frame_view
    from rbvk.render.light_samples import light_samples

    renderer = DynamicRenderer(device, commands, scene, options)
    try:
        view = frame_view(scene, options, None, set())
        lights = light_samples(scene.lights, scene.centre, scene.radius, options.light_samples)
        renderer.render(view, lights)  # warm-up (pipelines, bundle plan)
        images, gpu, wall = [], [], []
        if first_seed is not None:
            renderer.frame_index = first_seed
        for _ in range(frames):
            t0 = time.perf_counter()
            gpu.append(dict(renderer.render(view, lights)))
            wall.append((time.perf_counter() - t0) * 1e3)
            images.append(renderer.read_radiance()[..., :3].astype(np.float64))
        hit = renderer.gbuffer.position.read(commands)[..., 3] > 0
        if after is not None:
            after(renderer)
    finally:
        renderer.destroy()
    return np.array(images), gpu, np.array(wall), hit


def rel_rms(a, ref, hit):
    return float(np.sqrt(np.mean((a[hit] - ref[hit]) ** 2)) / np.sqrt(np.mean(ref[hit] ** 2)))


def spike(a, ref, hit):
    """99.9th percentile of |a - ref| / ref over surface pixels (rgb mean)."""
    r = ref[hit].mean(-1)
    ok = r > 1e-3 * r.mean()
    return float(np.percentile(np.abs(a[hit].mean(-1) - r)[ok] / r[ok], 99.9))


def flicker(images, ref, hit):
    diff = np.diff(images, axis=0)[:, hit]
    return float(np.sqrt(np.mean(diff ** 2) / 2.0) / np.mean(ref[hit]))


def baked_indirect(args, scene_direct_shape) -> np.ndarray | None:
    """Exposed one-bounce indirect radiance (H, W, 3) of the bake reference: renders of the
    stage baked with 1 and with 0 bounces, subtracted (bakes reused from --out)."""
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    renders = []
    for bounces in (0, 1):
        baked = args.out / f"bidir_reference_{bounces}.baked.usda"
        if not baked.exists():
            bake_stage(args.stage, BakeOptions(output=baked, bounces=bounces, target_error=0.005, device=args.device))
        with Device(args.device) as device, CommandPool(device, "bench/baked") as commands:
            # one sample a pixel, as the dynamic frames it is compared with
            renders.append(render_baked(device, commands, baked, "/Camera", args.width, args.height,
                                        samples=1)[..., :3])
    return renders[1].astype(np.float64) - renders[0].astype(np.float64), renders[1].astype(np.float64)


def frame_arguments(description: str, reference_frames: int) -> argparse.ArgumentParser:
    """The options every frame benchmark of the bidirectional estimator shares."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--stage", type=Path, default=ROOT / "examples" / "cornell_box.usda")
    ap.add_argument("--width", type=int, default=160)
    ap.add_argument("--height", type=int, default=120)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--reference-frames", type=int, default=reference_frames)
    ap.add_argument("--eye-directions", type=int, default=16)
    ap.add_argument("--eye-bundle-res", type=int, default=256)
    ap.add_argument("--device", default=None)
    return ap


def main(argv=None) -> int:
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.render.offline import write_image
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = frame_arguments(__doc__.split("\n\n")[0], reference_frames=64)
    ap.add_argument("--budget-frames", type=int, default=4, help="equal-time budget, in bidir frame times")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out")
    ap.add_argument("--no-bake", action="store_true", help="skip the bake reference")
    args = ap.parse_args(argv)
    scene = load_dynamic_scene(args.stage)

    def options(estimator):
        return RenderOptions(args.width, args.height, estimator=estimator, eye_directions=args.eye_directions,
                             eye_bundle_res=args.eye_bundle_res, eye_bounces=1, temporal=False)  # the seed's frames

    with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        runs = {e: run_frames(device, commands, scene, options(e), args.frames) for e in ("vpl", "bidir")}
        direct = run_frames(device, commands, scene, options("direct"), 1)[0][0]
        t_bidir = np.median(runs["bidir"][2])
        t_vpl = np.median(runs["vpl"][2])
        n_vpl = max(1, int(round(args.budget_frames * t_bidir / t_vpl)))
        extra = max(0, n_vpl - args.frames)
        if extra:  # VPL-only fits more frames in the budget
            more = run_frames(device, commands, scene, options("vpl"), extra)[0]
            vpl_pool = np.concatenate([runs["vpl"][0], more])
        else:
            vpl_pool = runs["vpl"][0]
        ref_frames = run_frames(device, commands, scene, options("bidir"), args.reference_frames)[0]
        vpl_ref_frames = run_frames(device, commands, scene, options("vpl"), args.reference_frames)[0]
    reference, vpl_reference = ref_frames.mean(0), vpl_ref_frames.mean(0)
    hit = runs["bidir"][3]
    args.out.mkdir(parents=True, exist_ok=True)
    bake = None if args.no_bake else baked_indirect(args, direct.shape)
    print(f"{name}, {time.strftime('%Y-%m-%d')}, {args.stage.name} {args.width}x{args.height}, 256 VPLs (8x8 "
          f"interleave), ISMs 64x64 of 16384 points, bundles {args.eye_bundle_res}^2 x {args.eye_directions}; "
          f"{args.frames} frames after a warm-up; reference: mean of {args.reference_frames} bidir frames")
    print("Against the accumulated reference (noise and spikes):")
    print("| estimator | GPU ms (median) | wall ms (median) | 1-frame rel. RMS | 1-frame 99.9 % rel. error | "
          f"rel. RMS at equal time ({args.budget_frames} bidir frames) | flicker |")
    print("|---|---|---|---|---|---|---|")
    budget = {"vpl": vpl_pool[:n_vpl], "bidir": runs["bidir"][0][: args.budget_frames]}
    for e in ("vpl", "bidir"):
        images, gpu, wall, _ = runs[e]
        gpu_total = np.median([sum(g.values()) for g in gpu])
        one = np.median([rel_rms(im, reference, hit) for im in images])
        sp = np.median([spike(im, reference, hit) for im in images])
        eq = rel_rms(budget[e].mean(0), reference, hit)
        print(f"| {e} | {gpu_total:.1f} | {np.median(wall):.1f} | {one:.4f} | {sp:.3f} | {eq:.4f} "
              f"({len(budget[e])} frames) | {flicker(images, reference, hit):.4f} |")
    print(f"bidir / vpl frame time: GPU {np.median([sum(g.values()) for g in runs['bidir'][1]]) / np.median([sum(g.values()) for g in runs['vpl'][1]]):.2f}x, "
          f"wall {t_bidir / t_vpl:.2f}x (the seed: 44 / 32 ms = 1.38x on a Radeon HD 6990)")
    print(f"converged VPL-only mean vs converged bidir mean ({args.reference_frames} frames each): relative RMS "
          f"{rel_rms(vpl_reference, reference, hit):.4f}, mean ratio "
          f"{vpl_reference[hit].mean() / reference[hit].mean():.4f}")
    if bake is not None:
        ind_ref = bake[0]
        print("Against the bake (one bounce, independent), indirect part only (frame - direct-only frame):")
        print("| estimator | 1-frame rel. RMS | 1-frame 99.9 % rel. error | rel. RMS at equal time | "
              f"mean of {args.reference_frames} frames / bake (mean) | rel. RMS of that mean |")
        print("|---|---|---|---|---|---|")
        for e, converged in (("vpl", vpl_ref_frames), ("bidir", ref_frames)):
            ind = runs[e][0] - direct
            one = np.median([rel_rms(im, ind_ref, hit) for im in ind])
            sp = np.median([spike(im, ind_ref, hit) for im in ind])
            eq = rel_rms(budget[e].mean(0) - direct, ind_ref, hit)
            mean = converged.mean(0) - direct
            print(f"| {e} | {one:.4f} | {sp:.3f} | {eq:.4f} ({len(budget[e])} frames) | "
                  f"{mean[hit].mean() / ind_ref[hit].mean():.4f} | {rel_rms(mean, ind_ref, hit):.4f} |")
        print(f"direct-only frame / bake with 0 bounces (mean): "
              f"{direct[hit].mean() / (bake[1] - bake[0])[hit].mean():.4f}")
    passes = list(dict.fromkeys(k for g in runs["bidir"][1] for k in g))
    print("bidir per-pass GPU ms (median): " + ", ".join(
        f"{p} {np.median([g.get(p, 0.0) for g in runs['bidir'][1]]):.2f}" for p in passes))
    panels = [runs["vpl"][0][0], runs["bidir"][0][0], reference] + ([direct + bake[0]] if bake is not None else [])
    side = np.concatenate(panels, axis=1)
    rgba = np.concatenate([side, np.ones(side.shape[:2] + (1,))], -1).astype(np.float32)
    path = args.out / "bidir_compare.png"
    write_image(path, rgba)
    print(f"wrote {path}: one VPL-only frame | one bidir frame | accumulated reference"
          + (" | direct + the bake's indirect" if bake is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
