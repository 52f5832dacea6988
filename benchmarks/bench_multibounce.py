"""Multi-bounce eye paths through the frame's kept ray-bundles (`--eye-bounces K`, the
seed's "multi-bounce rendering"): frame time, memory and error for K = 1, 2, 3.

The bidirectional estimator on the Cornell box from /Camera (its ceiling RectLight),
fixed camera and light, every frame with fresh VPLs and fresh bundle directions (as the
accumulated reference re-randomises). Reported per K:

- frame time: median host wall ms per frame, and the median GPU ms of the eye half's
  passes (`gi/eye_trace`: the bundles' count, raster and walk; `gi/eye_bounce`: keeping
  the bundles plus the further bounces' steps; `gi/eye_bounce_direct`: their shadow maps
  and direct light);
- memory the multi-bounce paths add: the kept lists (K_dirs x (R^2 heads of 4 B +
  C nodes of 12 B), C the counted fragments of the fullest bundle) and the path atlas
  (six RGBA32F images of K_dirs frame-sized tiles);
- error of one frame (relative RMS over the surface pixels of the exposed radiance)
  against (a) the accumulated mean of `--reference-frames` frames of the same K (its
  noise) and (b) the accumulated mean of K = `--reference-bounces` (default 6: the GI
  those bounces converge to; what K = 1, 2 leave out shows as bias), and the mean
  radiance over that reference's.

    python benchmarks/bench_multibounce.py                       # lavapipe, 160 x 120
    python benchmarks/bench_multibounce.py --width 1920 --height 1080 --device nvidia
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
from benchmarks.bench_bidir import frame_arguments, rel_rms, run_frames as bidir_frames  # noqa: E402


def run_frames(device, commands, scene, options, frames: int, first_seed: int = 1):
    """bench_bidir.run_frames seeded from `first_seed`, plus the memory the multi-bounce
    paths add: {"lists", "path atlas"} bytes and the counted fragments C."""
    memory = {}

    def measure(renderer):
        eye = renderer.gi.eye
        memory.update({"lists": eye.archive.bytes if eye.archive else 0,
                       "path atlas": eye.bounce.bytes if eye.bounce else 0, "fragments": eye.tracer.capacity})
    return (*bidir_frames(device, commands, scene, options, frames, first_seed, measure), memory)


def main(argv=None) -> int:
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = frame_arguments(__doc__.split("\n\n")[0], reference_frames=32)
    ap.add_argument("--reference-bounces", type=int, default=6)
    ap.add_argument("--bounces", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--bundle-geometry", choices=["triangles", "points"], default="triangles",
                    help="points: the seed's imperfect ray-bundle tracing (its 89 ms figure: points, 3 bounces)")
    args = ap.parse_args(argv)
    scene = load_dynamic_scene(args.stage)

    def options(k):
        return RenderOptions(args.width, args.height, estimator="bidir", eye_directions=args.eye_directions,
                             eye_bundle_res=args.eye_bundle_res, eye_bounces=k, resample=True, temporal=False,
                             bundle_geometry=args.bundle_geometry)

    with Device(args.device) as device, CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        runs = {k: run_frames(device, commands, scene, options(k), args.frames) for k in args.bounces}
        # references seeded apart from the measured frames, so their noise is independent
        own_ref = {k: run_frames(device, commands, scene, options(k), args.reference_frames, 1000)[0].mean(0)
                   for k in args.bounces}
        full = run_frames(device, commands, scene, options(args.reference_bounces), args.reference_frames,
                          2000)[0].mean(0)
    hit = runs[args.bounces[0]][3]
    print(f"{name}, {time.strftime('%Y-%m-%d')}, {args.stage.name} {args.width}x{args.height}, bidir: 256 VPLs, "
          f"bundles {args.eye_bundle_res}^2 x {args.eye_directions} from {args.bundle_geometry}; {args.frames} frames after a warm-up; "
          f"references: means of {args.reference_frames} frames (own K, and K={args.reference_bounces})")
    print(f"| K | wall ms (median) | GPU ms eye_trace | GPU ms eye_bounce (keep + steps) | GPU ms eye_bounce_direct "
          f"| GPU ms all passes | kept lists MiB "
          f"(C fragments) | path atlas MiB | 1-frame rel. RMS vs own mean | 1-frame rel. RMS vs "
          f"K={args.reference_bounces} mean | own mean / K={args.reference_bounces} mean |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for k in args.bounces:
        images, gpu, wall, _, mem = runs[k]
        med = {p: np.median([g.get(p, 0.0) for g in gpu])
               for p in ("gi/eye_trace", "gi/eye_bounce", "gi/eye_bounce_direct")}
        total = np.median([sum(g.values()) for g in gpu])
        noise = np.median([rel_rms(im, own_ref[k], hit) for im in images])
        err = np.median([rel_rms(im, full, hit) for im in images])
        print(f"| {k} | {np.median(wall):.1f} | {med['gi/eye_trace']:.2f} | {med['gi/eye_bounce']:.2f} | "
              f"{med['gi/eye_bounce_direct']:.2f} | {total:.1f} | "
              f"{mem['lists'] / 2 ** 20:.1f} ({mem['fragments']}) | {mem['path atlas'] / 2 ** 20:.1f} | {noise:.4f} | "
              f"{err:.4f} | {own_ref[k][hit].mean() / full[hit].mean():.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
