"""The interactive renderer's accumulated reference (`rbvk render --estimator reference`)
against Mitsuba 3 on the Cornell box, then every dynamic estimator against it (issue 4,
section 3).

1. **Mitsuba** (own venv, `--mitsuba-python`): path tracings of the stage from `/Camera`
   through `references/usd_to_mitsuba.py` (same conformed fov, clipping, pixel grid, box
   filter, linear radiance x the camera exposure), at `max_depth` 2 (direct light only),
   3 (direct + one indirect bounce: the integral the dynamic estimators estimate) and 64
   (converged multi-bounce, only to show what one bounce leaves out). Each is cached in
   `--out` as an .npz with two independent halves (its own noise).
2. **rbvk reference**: two independent runs of the reference estimator (frame indices,
   hence light points and VPL sets, from 0 and from 10^6), `--reference-frames` each; the
   mean of both is the rbvk reference and half their difference its noise. Also a
   direct-only mean (`--estimator direct`, re-randomised light points, the same frame
   count) against Mitsuba's depth 2, so the direct and the indirect part are checked
   apart, and optionally (`--bidir-mean-frames`) the mean of bidir frames.
3. **estimators**: vpl and bidir, without and with temporal reprojection (`--temporal
   on`), as `rbvk render --frames` runs them (without temporal the light points are the
   strata's centres, with it re-randomised): `--burn-in` frames (the temporal history
   settles), then `--frames` frames. Per estimator: host wall ms and GPU ms per frame,
   the relative RMSE of one displayed frame against Mitsuba (depth 3) and against the
   rbvk reference, the error at equal time (without temporal: the mean of the frames
   that fit in `--budget-frames` bidir frame times; with temporal each displayed frame
   already is that average), and the temporal flicker sqrt(mean (f_i+1 - f_i)^2 / 2) over
   the reference's mean (static scene).

Metrics over the **compared pixels** (`tests/render/reference_images.py`): surface
pixels whose 3x3 neighbours lie on the same plane (rbvk shades each pixel's centre,
Mitsuba integrates its area, so pixels across silhouettes and creases differ by
construction), less those where the camera looks through the light's shape (Mitsuba
counts that pass as a bounce). Relative RMSE = RMS(a - b) / RMS(b), RGB; mean ratio
overall and per channel.

Images in `--out` (default benchmarks/out/reference_mode/): `reference_vs_mitsuba.png`
(Mitsuba depth 3 | rbvk reference | signed relative difference of luminance, red = rbvk
brighter, blue = darker, full scale +-`--diff-scale`) and `estimators.png` (one displayed
frame each: vpl | bidir | vpl + temporal | bidir + temporal), tone-mapped (clamp, sRGB);
`results.json` holds every figure.

    python3.11 -m venv .venv-mitsuba && .venv-mitsuba/bin/pip install mitsuba numpy
    python benchmarks/bench_reference_mode.py                       # lavapipe, 128 x 128
    python benchmarks/bench_reference_mode.py --device nvidia --skip-mitsuba   # references copied into --out
    python benchmarks/bench_reference_mode.py --width 64 --height 64 --test-data tests/data/cornell_box_mitsuba_64.npz
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))
os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)

from tests.render.reference_images import channel_ratios, compared_pixels, relative_rmse  # noqa: E402

DEPTHS = {"direct": 2, "one_bounce": 3, "converged": 64}
ESTIMATORS = (("vpl", False), ("bidir", False), ("vpl", True), ("bidir", True))
SECOND_RUN = 10 ** 6  # frame index of the second independent reference run


# --------------------------------------------------------------------------- Mitsuba
def mitsuba_image(args, desc_path: Path, exposure: float, depth: int) -> dict:
    """{"image", "halves"} (exposed) of a Mitsuba path tracing at `depth`, cached."""
    path = args.out / f"{desc_path.stem.split('.mitsuba')[0]}.depth{depth}.run.npz"
    if not path.exists():
        if args.skip_mitsuba or not Path(args.mitsuba_python).exists():
            raise SystemExit(f"{path}: no Mitsuba image; run once with Mitsuba (--mitsuba-python)")
        cmd = [args.mitsuba_python, HERE / "references" / "mitsuba_render.py", "render", desc_path, path,
               "--variant", args.variant, "--max-depth", depth, "--spp-per-pass", 256,
               "--passes", max(2, args.mitsuba_spp // 256), "--seed", 1000, "--checkpoints", max(2, args.mitsuba_spp // 256)]
        print("[mitsuba] " + " ".join(map(str, cmd)), file=sys.stderr, flush=True)
        subprocess.run([str(c) for c in cmd], check=True, stdout=sys.stderr)
    run = np.load(path)
    return {"image": run["image"][..., :3].astype(np.float64) * exposure,
            "halves": run["halves"][..., :3].astype(np.float64) * exposure,
            "spp": int(run["spp"][-1]), "seconds": float(run["seconds"][-1])}


# --------------------------------------------------------------------------- rbvk
def render_run(device, commands, scene, options, frames: int, *, burn_in: int = 0, first_index: int = 0,
               keep: bool = True):
    """Frames of one renderer as `rbvk render --frames` makes them: (images (N, H, W, 3),
    or when not `keep` (1, H, W, 3) their mean: the last frame of the reference, which is
    its running mean, a host mean for the other estimators; GPU ms dicts, wall ms,
    G-buffer position and normal)."""
    from rbvk.render.dynamic import DynamicRenderer, frame_lights, frame_view

    renderer = DynamicRenderer(device, commands, scene, options)
    try:
        renderer.frame_index = first_index
        view = frame_view(scene, options, None, set())
        for _ in range(max(burn_in, 1)):  # the first frame builds pipelines and plans
            renderer.render(view, frame_lights(scene, options, renderer))
        if options.estimator == "reference" or options.resamples and burn_in == 0:
            renderer.frame_index, renderer._history_key = first_index, None  # restart the running mean
        images, gpu, wall, total = [], [], [], 0.0
        for _ in range(frames):
            t0 = time.perf_counter()
            lights = frame_lights(scene, options, renderer)
            gpu.append(dict(renderer.render(view, lights)))
            wall.append((time.perf_counter() - t0) * 1e3)
            if keep or options.estimator != "reference":
                image = renderer.read_radiance()[..., :3].astype(np.float64)
                if keep:
                    images.append(image)
                else:
                    total = total + image
        if not keep:
            images.append(renderer.read_radiance()[..., :3].astype(np.float64) if options.estimator == "reference"
                          else total / frames)
        position = renderer.gbuffer.position.read(commands)
        normal = renderer.gbuffer.normal.read(commands)
    finally:
        renderer.destroy()
    return np.array(images), gpu, np.array(wall), position, normal


def mean_ratio(a, b, mask) -> float:
    return float(a[mask].mean() / b[mask].mean())


def flicker(images, ref, mask) -> float:
    d = np.diff(images, axis=0)[:, mask]
    return float(np.sqrt(np.mean(d ** 2) / 2.0) / np.mean(ref[mask]))


# --------------------------------------------------------------------------- images
def relative_difference(a, b, mask, scale: float) -> np.ndarray:
    """Signed relative luminance difference a / b - 1 as red (a brighter) / blue, full at
    +-scale; grey outside the mask."""
    lum = np.array([0.2126, 0.7152, 0.0722])
    la, lb = a @ lum, b @ lum
    d = np.clip((la / np.maximum(lb, 1e-9) - 1.0) / scale, -1, 1)
    out = np.ones(a.shape) * (1 - np.abs(d))[..., None]
    out[..., 0] = np.where(d > 0, 1.0, 1 - np.abs(d))
    out[..., 2] = np.where(d < 0, 1.0, 1 - np.abs(d))
    out[~mask] = 0.25
    return out ** 2.2  # linear, so the sRGB encoding shows the intended values


def write_panels(path: Path, panels) -> None:
    from rbvk.render.offline import write_image

    side = np.concatenate(panels, axis=1)
    write_image(path, np.concatenate([side, np.ones(side.shape[:2] + (1,))], -1).astype(np.float32))


# --------------------------------------------------------------------------- main
def main(argv=None) -> int:
    from references.usd_to_mitsuba import describe_stage
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", type=Path, default=ROOT / "examples" / "cornell_box.usda")
    ap.add_argument("--camera", default="/Camera")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=128)
    ap.add_argument("--reference-frames", type=int, default=256, help="frames of each of the two reference runs")
    ap.add_argument("--bidir-mean-frames", type=int, default=0, help="also the mean of this many bidir frames")
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--burn-in", type=int, default=24, help="frames before the measured ones (temporal history)")
    ap.add_argument("--budget-frames", type=int, default=4, help="equal-time budget, in bidir frame times")
    ap.add_argument("--light-samples", type=int, default=4)
    ap.add_argument("--device", default=None)
    ap.add_argument("--out", type=Path, default=HERE / "out" / "reference_mode")
    ap.add_argument("--mitsuba-python", default=str(ROOT / ".venv-mitsuba" / "bin" / "python"))
    ap.add_argument("--mitsuba-spp", type=int, default=16384)
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--skip-mitsuba", action="store_true", help="the Mitsuba images must be in --out already")
    ap.add_argument("--diff-scale", type=float, default=0.2)
    ap.add_argument("--test-data", type=Path, default=None,
                    help="only write the Mitsuba depth 2 and 3 images (float16) to this .npz for the CI test")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    stem = f"{args.stage.stem}.{args.width}x{args.height}"

    desc = describe_stage(args.stage, args.camera, args.width, args.height)
    desc_path = args.out / f"{stem}.mitsuba.json"
    desc_path.write_text(json.dumps(desc))
    exposure = desc["sensor"]["exposure"]
    if args.test_data is not None:  # tests/render/test_reference_vs_mitsuba.py's stored reference
        images = {k: mitsuba_image(args, desc_path, exposure, DEPTHS[k]) for k in ("direct", "one_bounce")}
        np.savez_compressed(args.test_data, **{f"depth{DEPTHS[k]}": m["image"].astype(np.float16)
                                               for k, m in images.items()},
                            **{f"depth{DEPTHS[k]}_noise": relative_rmse(m["halves"][0], m["halves"][1],
                                                                        np.ones(m["image"].shape[:2], bool)) / 2
                               for k, m in images.items()},
                            spp=images["direct"]["spp"], stage=args.stage.name, camera=args.camera,
                            mitsuba=f"{args.variant}, path, box filter, hide_emitters, null-BSDF light shape")
        print(f"wrote {args.test_data}")
        return 0
    mitsuba = {k: mitsuba_image(args, desc_path, exposure, d) for k, d in DEPTHS.items()}

    scene = load_dynamic_scene(args.stage)

    def options(estimator, temporal=False, resample=None):
        return RenderOptions(args.width, args.height, camera=args.camera, estimator=estimator, temporal=temporal,
                             light_samples=args.light_samples, resample=resample, eye_bounces=1)  # vs depth 3

    n = args.reference_frames
    results: dict = {"stage": str(args.stage.name), "size": [args.width, args.height], "reference_frames": 2 * n}
    with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
        results["device"] = device.record.name
        t0 = time.perf_counter()
        ref_runs = [render_run(device, commands, scene, options("reference"), n, first_index=i, keep=False)
                    for i in (0, SECOND_RUN)]
        ref_seconds = time.perf_counter() - t0
        direct_runs = [render_run(device, commands, scene, options("direct", resample=True), n, first_index=i,
                                  keep=False) for i in (0, SECOND_RUN)]
        position, normal = ref_runs[0][3], ref_runs[0][4]
        bidir_halves = None
        if args.bidir_mean_frames:  # two independent halves, for the mean's own noise
            bidir_halves = [render_run(device, commands, scene, options("bidir", resample=True),
                                       args.bidir_mean_frames // 2, keep=False, first_index=i * SECOND_RUN)[0][0]
                            for i in (2, 3)]
        runs = {}
        for estimator, temporal in ESTIMATORS:
            runs[(estimator, temporal)] = render_run(device, commands, scene, options(estimator, temporal),
                                                     args.frames, burn_in=args.burn_in if temporal else 1)
    from rbvk.render.dynamic import frame_view

    view = frame_view(scene, options("reference"), None, set())
    mask = compared_pixels(position, normal, view.eye - scene.centre, scene.lights, view.world_to_clip(np.zeros(3)))
    results["compared_pixels"] = int(mask.sum())
    results["surface_pixels"] = int((position[..., 3] > 0).sum())

    ref_a, ref_b = ref_runs[0][0][0], ref_runs[1][0][0]
    rbvk_ref = (ref_a + ref_b) / 2
    direct_a, direct_b = direct_runs[0][0][0], direct_runs[1][0][0]
    direct_mean = (direct_a + direct_b) / 2
    direct_noise = relative_rmse(direct_a, direct_b, mask) / 2
    bidir_mean = None
    if bidir_halves is not None:
        bidir_mean = (bidir_halves[0] + bidir_halves[1]) / 2
        results["bidir_mean"] = {"frames": 2 * (args.bidir_mean_frames // 2),
                                 "noise": relative_rmse(*bidir_halves, mask) / 2,
                                 "indirect_noise": relative_rmse(bidir_halves[0] - direct_a, bidir_halves[1] - direct_b,
                                                                 mask) / 2}
    results["rbvk_reference"] = {"seconds": ref_seconds, "noise": relative_rmse(ref_a, ref_b, mask) / 2,
                                 "indirect_noise": relative_rmse(ref_a - direct_a, ref_b - direct_b, mask) / 2}
    for k, m in mitsuba.items():
        results[f"mitsuba_{k}"] = {"spp": m["spp"], "seconds": m["seconds"], "depth": DEPTHS[k],
                                   "noise": relative_rmse(m["halves"][0], m["halves"][1], mask) / 2}
    m1, m0, minf = mitsuba["one_bounce"]["image"], mitsuba["direct"]["image"], mitsuba["converged"]["image"]
    checks = {
        "reference vs Mitsuba depth 3": (rbvk_ref, m1),
        "direct-only mean vs Mitsuba depth 2": (direct_mean, m0),
        "reference - direct vs Mitsuba depth 3 - depth 2 (indirect)": (rbvk_ref - direct_mean, m1 - m0),
        "reference vs Mitsuba depth 64 (converged)": (rbvk_ref, minf),
        "Mitsuba depth 3 vs depth 64 (what one bounce leaves out)": (m1, minf),
    }
    if bidir_mean is not None:
        checks[f"mean of {args.bidir_mean_frames} bidir frames vs Mitsuba depth 3"] = (bidir_mean, m1)
        checks[f"mean of {args.bidir_mean_frames} bidir frames - direct vs indirect"] = (bidir_mean - direct_mean,
                                                                                       m1 - m0)
    results["direct_mean_noise"] = direct_noise
    results["checks"] = {k: {"relative_rmse": relative_rmse(a, b, mask), "mean_ratio": mean_ratio(a, b, mask),
                             "mean_ratio_rgb": channel_ratios(a, b, mask).tolist()} for k, (a, b) in checks.items()}

    t_bidir = np.median(runs[("bidir", False)][2])
    rows = []
    for (estimator, temporal), (images, gpu, wall, _, _) in runs.items():
        t = float(np.median(wall))
        if temporal:
            equal, used = relative_rmse(images[-1], m1, mask), 1
        else:
            used = max(1, min(len(images), int(round(args.budget_frames * t_bidir / t))))
            equal = relative_rmse(images[:used].mean(0), m1, mask)
        rows.append({"estimator": estimator, "temporal": temporal, "wall_ms": t,
                     "gpu_ms": float(np.median([sum(g.values()) for g in gpu])),
                     "frame_vs_mitsuba": float(np.median([relative_rmse(im, m1, mask) for im in images])),
                     "frame_vs_reference": float(np.median([relative_rmse(im, rbvk_ref, mask) for im in images])),
                     "equal_time_vs_mitsuba": equal, "equal_time_frames": used,
                     "mean_ratio_vs_mitsuba": mean_ratio(images.mean(0), m1, mask),
                     "flicker": flicker(images, rbvk_ref, mask)})
    results["estimators"] = rows
    (args.out / "results.json").write_text(json.dumps(results, indent=1))
    np.savez_compressed(args.out / "images.npz", mask=mask, rbvk_reference=rbvk_ref.astype(np.float32),
                        reference_halves=np.stack([ref_a, ref_b]).astype(np.float32),
                        direct_mean=direct_mean.astype(np.float32),
                        **{f"mitsuba_{k}": m["image"].astype(np.float32) for k, m in mitsuba.items()},
                        **({"bidir_mean": bidir_mean.astype(np.float32)} if bidir_mean is not None else {}),
                        **{f"{e}{'_temporal' if t else ''}": runs[(e, t)][0].astype(np.float32)
                           for e, t in ESTIMATORS})

    write_panels(args.out / "reference_vs_mitsuba.png",
                 [m1, rbvk_ref, relative_difference(rbvk_ref, m1, mask, args.diff_scale)])
    write_panels(args.out / "estimators.png", [runs[e][0][-1] for e in ESTIMATORS])
    report(args, results)
    return 0


def report(args, r: dict) -> None:
    print(f"{r['device']}, {time.strftime('%Y-%m-%d')}, {r['stage']} {r['size'][0]}x{r['size'][1]} from "
          f"{args.camera}, {args.light_samples} light samples; compared pixels {r['compared_pixels']} of "
          f"{r['surface_pixels']} surface pixels")
    ref = r["rbvk_reference"]
    print(f"rbvk reference: 2 x {args.reference_frames} frames in {ref['seconds']:.0f} s, own noise {ref['noise']:.4f} "
          f"(of its indirect part {ref['indirect_noise']:.4f}); direct-only mean noise {r['direct_mean_noise']:.4f}")
    if "bidir_mean" in r:
        b = r["bidir_mean"]
        print(f"bidir mean: 2 x {b['frames'] // 2} frames, own noise {b['noise']:.4f} (of its indirect part "
              f"{b['indirect_noise']:.4f})")
    for k in DEPTHS:
        m = r[f"mitsuba_{k}"]
        print(f"Mitsuba depth {m['depth']}: {m['spp']} spp in {m['seconds']:.0f} s, own noise {m['noise']:.4f}")
    print("| comparison | rel. RMSE | mean ratio | mean ratio R, G, B |")
    print("|---|---|---|---|")
    for k, c in r["checks"].items():
        print(f"| {k} | {c['relative_rmse']:.4f} | {c['mean_ratio']:.4f} | "
              + ", ".join(f"{v:.4f}" for v in c["mean_ratio_rgb"]) + " |")
    print(f"| estimator | temporal | wall ms | GPU ms | 1-frame rel. RMSE vs Mitsuba | vs rbvk reference | "
          f"at equal time ({args.budget_frames} bidir frames) vs Mitsuba | mean / Mitsuba | flicker |")
    print("|---|---|---|---|---|---|---|---|---|")
    for e in r["estimators"]:
        print(f"| {e['estimator']} | {'on' if e['temporal'] else 'off'} | {e['wall_ms']:.0f} | {e['gpu_ms']:.0f} | "
              f"{e['frame_vs_mitsuba']:.4f} | {e['frame_vs_reference']:.4f} | {e['equal_time_vs_mitsuba']:.4f} "
              f"({e['equal_time_frames']} frames) | {e['mean_ratio_vs_mitsuba']:.4f} | {e['flicker']:.4f} |")
    print(f"images: {args.out / 'reference_vs_mitsuba.png'} (Mitsuba depth 3 | rbvk reference | relative "
          f"difference +-{args.diff_scale:.0%}), {args.out / 'estimators.png'} (vpl | bidir | vpl + temporal | "
          "bidir + temporal)")


if __name__ == "__main__":
    sys.exit(main())
