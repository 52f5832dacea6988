"""Mitsuba 3 side of the benchmark: run with the Python of an environment that has ``mitsuba``.

    python mitsuba_render.py render DESC.json OUT.npz --spp-per-pass 16 --passes 64 --checkpoints 1 4 16 64
    python mitsuba_render.py curve DESC.json OUT.npz --spp 1 4 16 64 256
    python mitsuba_render.py inspect DESC.json
    python mitsuba_render.py batch JOBS.json OUT_DIR --variant cuda_ad_rgb --seconds 480 --target-noise 0.002

``render`` loads the scene once, renders one warm-up pass (kernel compilation; its time is
reported as ``compile_seconds``) and then ``--passes`` passes of independent seeds
(``--seed`` x 1000003 + pass index), accumulating their mean; at each checkpoint (a pass count) it
stores the running mean and the cumulative render seconds (``spp``: each snapshot's samples
a pixel), and at the end the means of the even and odd passes (two independent halves, for
the noise estimate); ``--max-seconds`` ends the passes early (one more snapshot there). ``curve``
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
    snapshots, seconds, spp, elapsed = [], [], [], 0.0
    checkpoints = set(args.checkpoints or [args.passes])
    passes = 0
    for k in range(args.passes):
        start = time.perf_counter()
        img = np.asarray(mi.render(scene, seed=args.seed * 1_000_003 + k, spp=args.spp_per_pass), dtype=np.float64)
        elapsed += time.perf_counter() - start
        if total is None:
            total, halves = np.zeros_like(img), np.zeros((2,) + img.shape)
        total += img
        halves[k % 2] += img
        passes = k + 1
        stop = args.max_seconds is not None and elapsed >= args.max_seconds
        if passes in checkpoints or stop:
            snapshots.append((total / passes).astype(np.float32))
            seconds.append(elapsed)
            spp.append(passes * args.spp_per_pass)
            print(f"mitsuba: {spp[-1]} spp in {elapsed:.1f} s", file=sys.stderr, flush=True)
        if stop:
            print(f"mitsuba: stopped after {passes} passes (--max-seconds {args.max_seconds})", file=sys.stderr)
            break
    n = np.array([(passes + 1) // 2, passes // 2]).reshape(2, 1, 1, 1)
    np.savez(args.out, snapshots=np.stack(snapshots), seconds=np.array(seconds), spp=np.array(spp),
             halves=(halves / np.maximum(n, 1)).astype(np.float32), image=(total / passes).astype(np.float32),
             compile_seconds=compile_seconds, passes=passes, variant=args.variant, max_depth=args.max_depth)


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


def _noise(halves: np.ndarray, mask=None) -> float:
    """Relative noise of the mean of two halves: RMS(h0 - h1) / 2 over the mean, over ``mask``
    (the benchmark's compared pixels) or else the pixels that received light."""
    mean = 0.5 * (halves[0] + halves[1])
    lit = mean[..., :3].sum(-1) > 0 if mask is None else mask
    if not lit.any():
        return float("inf")
    d = (halves[0] - halves[1])[..., :3][lit]
    return float(np.sqrt(np.mean(d * d)) / 2 / mean[..., :3][lit].mean())


def batch(args) -> None:
    """Every (scene, max_depth) job of JOBS.json (``{"jobs": [{"name", "desc", "max_depth", "mask"}],
    "files": {name: group}}``; paths relative to JOBS.json) in one process: passes of
    ``--spp-per-pass`` (independent seeds, alternating halves) until the halves' relative noise
    (over the job's mask of compared pixels) is below ``--target-noise`` (or the job's own
    ``target_noise``: what a render to be pooled with a reference needs) or the job's share of
    ``--seconds`` is spent (shares by ``weight``); a second round gives the time the converged
    jobs left over to the others. The halves are stored as float16 (``NAME.dDEPTH.halves``,
    (2, H, W, 3), camera exposure applied) with ``.spp``, ``.seconds``, ``.noise`` and ``.variant``
    in OUT_DIR/GROUP.npz, rewritten after every job, so a run cut short keeps what it finished."""
    import mitsuba as mi

    mi.set_variant(args.variant)
    jobs_path = Path(args.desc)
    spec = json.loads(jobs_path.read_text())
    jobs = spec["jobs"]
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    start_all = time.perf_counter()
    deadline = start_all + args.seconds
    total_weight = sum(jb.get("weight", 1.0) for jb in jobs)
    stored: dict[str, dict] = {}
    states = []
    log = []

    def advance(st: dict, budget: float) -> None:
        job = st["job"]
        start = time.perf_counter()
        if st["scene"] is None:
            st["scene"] = mi.load_dict(scene_dict(mi, st["desc"], args.spp_per_pass, job["max_depth"], 0, True,
                                                   job.get("sampler", args.sampler)))
        while True:
            k = st["passes"]
            img = np.asarray(mi.render(st["scene"], seed=job.get("seed", 7) * 1_000_003 + k, spp=args.spp_per_pass),
                             dtype=np.float64)
            if st["halves"] is None:
                st["halves"] = np.zeros((2,) + img.shape)
            st["halves"][k % 2] += img
            st["passes"] = k = k + 1
            if k % 2:
                continue
            st["noise"] = _noise(st["halves"] / (k // 2), st["mask"])
            used = time.perf_counter() - start
            per_pair = (used + st["seconds"]) / (k // 2)
            if st["noise"] < st["target"] or used + per_pair > budget or k >= args.max_passes \
                    or time.perf_counter() + per_pair > deadline:
                break
        st["seconds"] += time.perf_counter() - start
        desc = st["desc"]
        key = f"{job['name']}.d{job['max_depth']}"
        group = spec["files"][job["name"]]
        stored.setdefault(group, {})
        spp = st["passes"] * args.spp_per_pass
        stored[group].update({f"{key}.halves": (st["halves"][..., :3] / (st["passes"] // 2)
                                                * desc["sensor"]["exposure"]).astype(np.float16),
                              f"{key}.spp": np.array(spp), f"{key}.seconds": np.array(st["seconds"]),
                              f"{key}.noise": np.array(st["noise"]), f"{key}.variant": np.array(args.variant),
                              f"{key}.sampler": np.array(job.get("sampler", args.sampler)),
                              f"{key}.seed": np.array(job.get("seed", 7))})
        np.savez_compressed(out_dir / f"{group}.npz", **stored[group])
        log.append({"job": key, "spp": spp, "seconds": st["seconds"], "noise": st["noise"],
                    "elapsed": time.perf_counter() - start_all})
        print(f"mitsuba batch: {key}: {spp} spp, {st['seconds']:.1f} s, noise {st['noise']:.4f}", file=sys.stderr,
              flush=True)
        (out_dir / "batch_log.json").write_text(json.dumps(log, indent=1))

    for job in jobs:
        if job.get("seed", 7) * 1_000_003 + args.max_passes >= 2 ** 32:
            raise SystemExit(f"{jobs_path}: job {job['name']} d{job['max_depth']}: seed {job['seed']} too large "
                             f"(its passes' seeds, seed x 1000003 + pass, must stay below 2^32)")
        mask = np.load(jobs_path.parent / job["mask"]) if job.get("mask") else None
        desc = json.loads((jobs_path.parent / job["desc"]).read_text())
        states.append({"job": job, "desc": desc, "mask": mask, "scene": None, "halves": None, "passes": 0,
                       "seconds": 0.0, "noise": float("inf"), "target": job.get("target_noise", args.target_noise)})
    for st in states:  # round 1: each job its share
        advance(st, args.seconds * st["job"].get("weight", 1.0) / total_weight)
        st["scene"] = None if st["noise"] < st["target"] else st["scene"]
    for i, st in enumerate(states):  # round 2: what is left, to the jobs not converged yet
        rest = [s for s in states[i:] if s["noise"] >= s["target"]]
        if st["noise"] < st["target"] or time.perf_counter() >= deadline:
            continue
        share = st["job"].get("weight", 1.0) / sum(s["job"].get("weight", 1.0) for s in rest)
        advance(st, (deadline - time.perf_counter()) * share)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    for name in ("render", "curve", "inspect", "batch"):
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
    r.add_argument("--max-seconds", type=float, default=None,
                   help="Stop after the pass that brings the render seconds to this (a last snapshot there).")
    c = sub.choices["curve"]
    c.add_argument("out")
    c.add_argument("--spp", type=int, nargs="+", default=[1, 4, 16, 64, 256])
    sub.choices["inspect"].add_argument("--render-spp", type=int, default=0,
                                        help="Also render the image at this many spp (small scenes).")
    b = sub.choices["batch"]
    b.add_argument("out")
    b.add_argument("--seconds", type=float, default=480.0, help="Render time for all jobs together.")
    b.add_argument("--target-noise", type=float, default=0.002)
    b.add_argument("--spp-per-pass", type=int, default=64)
    b.add_argument("--max-passes", type=int, default=100000)
    b.add_argument("--sampler", default="multijitter",
                   help="Mitsuba sampler of every job without its own \"sampler\" (stratified within a pass).")
    args = ap.parse_args(argv)
    {"render": render, "curve": curve, "inspect": inspect, "batch": batch}[args.command](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
