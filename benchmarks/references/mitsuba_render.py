"""Mitsuba 3 side of the benchmark: run with the Python of an environment that has ``mitsuba``.

    python mitsuba_render.py render DESC.json OUT.npz --spp-per-pass 16 --passes 64 --checkpoints 1 4 16 64
    python mitsuba_render.py curve DESC.json OUT.npz --spp 1 4 16 64 256
    python mitsuba_render.py inspect DESC.json

``render`` loads the scene once, renders one warm-up pass (kernel compilation; its time is
reported as ``compile_seconds``) and then ``--passes`` passes of independent seeds
(``--seed`` x 1000003 + pass index), accumulating their mean; at each checkpoint (a pass count) it
stores the running mean and the cumulative render seconds, and at the end the means of
the even and odd passes (two independent halves, for the noise estimate). ``curve``
renders once per ``--spp`` value (independent seeds), timing each ``mi.render`` on its
own: Mitsuba's time-vs-error curve. Images are
linear RGB radiance, without the camera exposure. ``inspect`` prints, as JSON, what
Mitsuba itself reports for the loaded scene (sensor fov, emitter radiance), for tests.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from references.usd_to_mitsuba import scene_dict  # noqa: E402


def _load(args, spp: int, hide_lights: bool = True):
    import mitsuba as mi

    mi.set_variant(args.variant)
    desc = json.loads(Path(args.desc).read_text())
    return mi, mi.load_dict(scene_dict(mi, desc, spp, args.max_depth, args.seed, hide_lights))


def render(args) -> None:
    mi, scene = _load(args, args.spp_per_pass, not args.show_lights)
    start = time.perf_counter()
    np.asarray(mi.render(scene, seed=2**31 - 1, spp=args.spp_per_pass))
    compile_seconds = time.perf_counter() - start
    total = halves = None
    snapshots, seconds, elapsed = [], [], 0.0
    checkpoints = set(args.checkpoints or [args.passes])
    for k in range(args.passes):
        start = time.perf_counter()
        img = np.asarray(mi.render(scene, seed=args.seed * 1_000_003 + k, spp=args.spp_per_pass), dtype=np.float64)
        elapsed += time.perf_counter() - start
        if total is None:
            total, halves = np.zeros_like(img), np.zeros((2,) + img.shape)
        total += img
        halves[k % 2] += img
        if k + 1 in checkpoints:
            snapshots.append((total / (k + 1)).astype(np.float32))
            seconds.append(elapsed)
            print(f"mitsuba: {(k + 1) * args.spp_per_pass} spp in {elapsed:.1f} s", file=sys.stderr, flush=True)
    n = np.array([(args.passes + 1) // 2, args.passes // 2]).reshape(2, 1, 1, 1)
    np.savez(args.out, snapshots=np.stack(snapshots), seconds=np.array(seconds),
             spp=np.array(sorted(checkpoints)) * args.spp_per_pass, halves=(halves / np.maximum(n, 1)).astype(np.float32),
             image=(total / args.passes).astype(np.float32), compile_seconds=compile_seconds,
             variant=args.variant, max_depth=args.max_depth)


def curve(args) -> None:
    mi, scene = _load(args, 1)
    images, seconds = [], []
    for i, spp in enumerate(args.spp):
        start = time.perf_counter()
        images.append(np.asarray(mi.render(scene, seed=args.seed * 1_000_003 + i, spp=spp), dtype=np.float32))
        seconds.append(time.perf_counter() - start)
        print(f"mitsuba: {spp} spp in {seconds[-1]:.1f} s", file=sys.stderr, flush=True)
    np.savez(args.out, images=np.stack(images), seconds=np.array(seconds), spp=np.array(args.spp),
             variant=args.variant, max_depth=args.max_depth)


def inspect(args) -> None:
    mi, scene = _load(args, 1, False)
    params = mi.traverse(scene)
    sensor = scene.sensors()[0]
    out = {"x_fov": float(np.asarray(params["sensor.x_fov"]).reshape(-1)[0]),
           "film_size": [int(v) for v in sensor.film().size()],
           "emitters": {}}
    for key in params.keys():
        if key.endswith("emitter.radiance.value") or key.endswith(".irradiance.value") or key.endswith(
                ".intensity.value"):
            out["emitters"][key] = [float(v) for v in np.asarray(params[key]).reshape(-1)]
    if args.render_spp:
        out["image"] = np.asarray(mi.render(scene, spp=args.render_spp), dtype=np.float64)[..., :3].tolist()
    print(json.dumps(out))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("render", "curve", "inspect"):
        p = sub.add_parser(name)
        p.add_argument("desc")
        p.add_argument("--variant", default="llvm_ad_rgb")
        p.add_argument("--max-depth", type=int, default=64)
        p.add_argument("--seed", type=int, default=0)
    r = sub.choices["render"]
    r.add_argument("out")
    r.add_argument("--spp-per-pass", type=int, default=16)
    r.add_argument("--passes", type=int, default=16)
    r.add_argument("--checkpoints", type=int, nargs="*")
    r.add_argument("--show-lights", action="store_true", help="Let the camera see the light shapes.")
    c = sub.choices["curve"]
    c.add_argument("out")
    c.add_argument("--spp", type=int, nargs="+", default=[1, 4, 16, 64, 256])
    sub.choices["inspect"].add_argument("--render-spp", type=int, default=0,
                                        help="Also render the image at this many spp (small scenes).")
    args = ap.parse_args(argv)
    {"render": render, "curve": curve, "inspect": inspect}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
