"""Imperfect ray-bundle tracing (point splats, `--bundle-geometry points`) against the
triangles' bundles for the bidirectional estimator's eye subpaths, on the Cornell box.

Two parts:

1. **the frame** (`rbvk render`'s DynamicRenderer, bidir, fixed camera and light): per
   bundle geometry (their frames alternating), median host wall ms and GPU ms a frame (and the eye trace's GPU ms:
   count, fill and walk of the K bundles), the error of one frame against the
   accumulated reference (the mean of `--reference-frames` triangle frames, every frame
   with fresh VPLs and bundle directions), and the bias of the points: the mean of as
   many point frames against that reference (mean ratio and relative RMS);
2. **the tracer alone** on the box's triangles split into 4^S smaller ones (same surface,
   S = 0 .. `--max-split`): GPU ms to count, fill and walk `--eye-directions` bundles,
   triangles against points. The splats' cost follows the point count, the raster's the
   triangle count.

    python benchmarks/bench_splats.py                       # lavapipe, 160 x 120
    python benchmarks/bench_splats.py --width 1920 --height 1080 --eye-bundle-res 256 --eye-directions 64 --device nvidia
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from benchmarks.bench_bidir import frame_arguments, rel_rms, run_frames, spike  # noqa: E402


def split4(tris: np.ndarray) -> np.ndarray:
    """Each triangle into four by its edge midpoints (the same surface)."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    return np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


def alternate_frames(device, commands, scene, options: dict, frames: int):
    """bench_bidir.run_frames for several option sets at once, their frames alternating so
    the load of other jobs on the device falls on each alike: {name: (images, GPU ms dicts,
    wall ms, hit mask)}."""
    from rbvk.render.dynamic import DynamicRenderer, frame_view
    from rbvk.render.light_samples import light_samples

    renderers = {}
    try:
        for name, o in options.items():
            renderers[name] = DynamicRenderer(device, commands, scene, o)
        first = next(iter(options.values()))
        view = frame_view(scene, first, None, set())
        lights = light_samples(scene.lights, scene.centre, scene.radius, first.light_samples)
        out = {name: ([], [], []) for name in options}
        for r in renderers.values():
            r.render(view, lights)  # warm-up (pipelines, bundle plan)
        for _ in range(frames):
            for name, r in renderers.items():
                t0 = time.perf_counter()
                out[name][1].append(dict(r.render(view, lights)))
                out[name][2].append((time.perf_counter() - t0) * 1e3)
                out[name][0].append(r.read_radiance()[..., :3].astype(np.float64))
        hit = next(iter(renderers.values())).gbuffer.position.read(commands)[..., 3] > 0
    finally:
        for r in renderers.values():
            r.destroy()
    return {name: (np.array(a), b, np.array(c), hit) for name, (a, b, c) in out.items()}


def tracer_ms(device, commands, tris, directions, resolution, points: int | None, repeats: int = 5):
    """Minimum over `repeats` batches (the least disturbed by other jobs) of the summed GPU
    ms of one batch of `directions` bundles, its per-pass sums (on lavapipe a dispatch's
    timestamp may land in a later pass's interval: only the sum is sound), and the nodes a
    bundle holds after the fill (built, not counted)."""
    from rbvk.bundle.directions import bundle_directions
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.passes.bundle_splat import SplatPoints, splat_raster

    with BundleGeometry(device, commands, tris, margin=2.0 / resolution) as geometry:
        raster, n = None, len(tris)
        if points is not None:
            splats = SplatPoints.sample(tris - geometry.center, points, 2 * geometry.radius / resolution,
                                        np.random.default_rng(0))
            raster, n = splat_raster(splats), len(splats)
        with RayBundleTracer(device, geometry, resolution, raster=raster) as tracer:
            best, passes, built = np.inf, {}, []
            for k in range(repeats + 1):
                stats = tracer.trace_batch(bundle_directions(directions, k), np.zeros((directions, 2)))
                built.append(tracer.slot_counters(directions)["appended"].mean())
                total = sum(sum(s.gpu_ms.values()) for s in stats)
                if k and total < best:  # the first batch plans and records
                    best = total
                    passes = {}
                    for s in stats:
                        for name, ms in s.gpu_ms.items():
                            passes[name] = passes.get(name, 0.0) + ms
    return float(best), passes, float(np.mean(built[1:])), n


def main(argv=None) -> int:
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.usd_io import load_triangles
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = frame_arguments(__doc__.split("\n\n")[0], reference_frames=32)
    ap.add_argument("--splat-points", type=int, default=16384)
    ap.add_argument("--max-split", type=int, default=4, help="tracer part: up to 4^S x the triangles")
    args = ap.parse_args(argv)
    scene = load_dynamic_scene(args.stage)

    def options(geometry):
        return RenderOptions(args.width, args.height, estimator="bidir", eye_directions=args.eye_directions,
                             eye_bundle_res=args.eye_bundle_res, bundle_geometry=geometry,
                             splat_points=args.splat_points, eye_bounces=1, temporal=False)  # section 14's frames

    with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        runs = alternate_frames(device, commands, scene, {g: options(g) for g in ("triangles", "points")},
                                args.frames)
        means = alternate_frames(device, commands, scene, {g: options(g) for g in ("triangles", "points")},
                                 args.reference_frames)
        tri_frames, pts_frames = means["triangles"][0], means["points"][0]
        direct = run_frames(device, commands, scene, RenderOptions(args.width, args.height, estimator="direct", temporal=False), 1)[0][0]
        reference, points_mean = tri_frames.mean(0), pts_frames.mean(0)
        tris = load_triangles(args.stage).triangles
        tracer_rows = []
        for s in range(args.max_split + 1):
            row = [len(tris)]
            for points in (None, args.splat_points):
                row += tracer_ms(device, commands, tris, args.eye_directions, args.eye_bundle_res, points)
            tracer_rows.append(row)
            tris = split4(tris)
    hit = runs["triangles"][3]
    print(f"{name}, {time.strftime('%Y-%m-%d')}, {args.stage.name} {args.width}x{args.height}, bidir: 256 VPLs, "
          f"bundles {args.eye_bundle_res}^2 x {args.eye_directions} a frame, {args.splat_points} splat points "
          f"(coverage 3); {args.frames} frames after a warm-up; reference: mean of {args.reference_frames} "
          "triangle frames")
    print("| bundle geometry | wall ms / frame | GPU ms / frame | eye trace GPU ms | 1-frame rel. RMS vs reference "
          "| 1-frame 99.9 % rel. error |")
    print("|---|---|---|---|---|---|")
    for g, (images, gpu, wall, _) in runs.items():
        total = np.median([sum(v.values()) for v in gpu])
        trace = np.median([v.get("gi/eye_trace", 0.0) for v in gpu])
        one = np.median([rel_rms(im, reference, hit) for im in images])
        sp = np.median([spike(im, reference, hit) for im in images])
        print(f"| {g} | {np.median(wall):.0f} | {total:.1f} | {trace:.1f} | {one:.4f} | {sp:.3f} |")
    print(f"bias of the points: mean of {args.reference_frames} point frames / reference (mean radiance) "
          f"{points_mean[hit].mean() / reference[hit].mean():.4f}, relative RMS {rel_rms(points_mean, reference, hit):.4f}")
    ind_t = np.array([(f - direct)[hit].mean() for f in tri_frames])
    ind_p = np.array([(f - direct)[hit].mean() for f in pts_frames])
    ratio = ind_p.mean() / ind_t.mean()
    sigma = ratio * np.hypot(ind_p.std(ddof=1) / ind_p.mean(), ind_t.std(ddof=1) / ind_t.mean()) / np.sqrt(len(ind_p))
    print(f"indirect part (frame - direct-only frame), mean over the image: points / triangles {ratio:.4f} "
          f"+- {sigma:.4f} (1 sigma of the frame means)")
    print(f"Tracer alone, {args.eye_directions} bundles of {args.eye_bundle_res}^2 (one batch: count, fill, walk), "
          "GPU ms (minimum of 5 batches), nodes a bundle after the fill:")
    print("| triangles | triangles: GPU ms | nodes / bundle | points | points: GPU ms | nodes / bundle | "
          "points: count pass GPU ms |")
    print("|---|---|---|---|---|---|---|")
    for t, ms_t, _, f_t, _, ms_p, p_p, f_p, n_p in tracer_rows:
        print(f"| {t} | {ms_t:.1f} | {f_t:.0f} | {n_p} | {ms_p:.1f} | {f_p:.0f} | {p_p.get('count', 0.0):.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
