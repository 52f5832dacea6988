"""Error against time for every method on the same machine, in one run, with bench_accuracy's metric.

Per scene (``--scenes``, default ``cornell``; the names of ``bench_accuracy.py --list``), the
rows, all timed on this machine in this one call:

* **rbvk iteration**: ``rbvk bake STAGE --target-error T`` (the default solver, stochastic
  iteration) for each ``--targets`` value (default 0.04 0.02 0.01; 0.01 is the CLI's default);
  seconds = the bake's own "baked in X s" (the whole bake: scene, atlas, transport, output);
* **rbvk jacobi**: the same with ``--solver jacobi`` at each ``--jacobi-targets`` (0.04 0.02);
* **Mitsuba 3 path**, on the CPU (``--mitsuba-variant``, default ``llvm_ad_rgb``): one
  ``references/mitsuba_render.py render DESC.json OUT.npz --spp-per-pass K --passes P
  --checkpoints ... --max-seconds S`` of the scene as bench_accuracy's ``describe`` gives
  it (the reference's camera and 512^2 film, max_depth 64, light shapes hidden as in
  the reference); each checkpoint, a running mean of independent passes, is a row at its
  spp (``--mitsuba-spp``, default 16 64 256 1024 4096), seconds = the cumulative render
  seconds after the warm-up pass (the kernel compile, reported apart as ``compile_seconds``
  in the JSON; scene loading is in neither); ``--mitsuba-max-seconds`` (default 900) ends
  the passes early with one more row there;
* **Cycles bake** (Blender as a Python module, CPU): ``references/cycles_bake.py`` into the
  ``st1`` atlas of the rbvk bake at the smallest ``--targets`` value, at each
  ``--cycles-samples`` (16 64 256; 64 bounces), written as irradiance into a copy of that
  baked layer's texture (``bench_references.cycles_rows``); seconds = the
  ``bpy.ops.object.bake`` call (USD import excluded; the UV atlas is rbvk's). Its lights are
  not the importer's but rbvk's loader's at the scene's frame in Cycles' measured units
  (``bench_references.blender_lights``), each conversion checked first on one light over a
  floor against closed forms (``cycles_analytic_check``, printed at the end); a scene with a
  light Cycles cannot represent, or of a kind whose check failed, has its Cycles rows marked
  invalid and left out of the times, and the summary gives Cycles' mean ratio (a mean more
  than 5 % off says its lights are not the scene's).

Every rbvk and Cycles light map is rendered with ``rbvk render --camera CAM --width 512
--height 512 --samples N`` (bench_accuracy's ``render_layer``, the CLI's default samples;
the render is not in the seconds), and every image is scored by bench_accuracy's
``scores`` against the committed converged reference (``references/data/SCENE.npz``, or
bench_accuracy's cache where it has one): rmse/mean = RMS(image - reference) / mean(reference)
over every pixel whose pixel-centre ray hits a non-emitter's front side (``compared_mask``),
the same after 8x8 box downsampling (low-freq), and mean(image) / mean(reference). Mitsuba's
rows are therefore its noise plus the reference's own (``ref. noise``, in the header).

Then, per scene and method, the **time to 2 %** (``--goal``): log-log interpolation of
seconds against rmse/mean between the two rows (in order of seconds) that first bracket the
goal ("not reached" where no row gets there; "<= t" where the first row already does), and
the ratio of Mitsuba's time to rbvk iteration's.

    python3.11 -m venv .venv-mitsuba && .venv-mitsuba/bin/pip install mitsuba numpy
    python3.11 -m venv .venv-bpy && .venv-bpy/bin/pip install bpy
    python benchmarks/bench_time_to_error.py --mitsuba-python .venv-mitsuba/bin/python \\
        --bpy-python .venv-bpy/bin/python                         # cornell, every method
    python benchmarks/bench_time_to_error.py --scenes cornell,box2 --skip-cycles --skip-jacobi
    python benchmarks/bench_time_to_error.py --targets 0.2 --jacobi-targets 0.3 --mitsuba-spp 4 16 \\
        --cycles-samples 4 --bake-args --texel-size 0.1           # smoke test (a minute)

Mitsuba's LLVM backend needs an LLVM drjit accepts (``DRJIT_LIBLLVM_PATH``; ``--llvm-path``,
default the system's libLLVM 19 where present, sets it for Mitsuba's process when the
environment does not). The luxtest scenes need ``RBVK_LUXTEST``. Bakes and images go to
``benchmarks/out/time_to_error/SCENE/``, results to ``--out`` (default ``results.json``
there); the markdown table and the times to the goal are printed. rbvk runs from this
checkout, as in bench_accuracy.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_accuracy as ba  # noqa: E402  (rbvk CLI, scenes, references and the metric)
from bench_references import _cached_run, cycles_analytic_check, cycles_rows  # noqa: E402  (the Cycles light-map bake)

OUT = ba.ROOT / "benchmarks" / "out" / "time_to_error"
LLVM = Path("/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
ITERATION, JACOBI = "rbvk iteration", "rbvk jacobi"
CYCLES_MEAN_TOLERANCE = 0.05  # a Cycles row whose mean is further from the reference's says its lights are wrong


# --------------------------------------------------------------------------- rows
def rbvk_rows(args, name: str, samples: int | None) -> tuple[list[dict], Path | None, list | None]:
    """The rbvk bakes (iteration, then Jacobi) as rows with their image, and the layer and atlas
    of the iteration bake at the smallest target (the one the Cycles rows bake into)."""
    scene = ba.SCENES[name]
    budgets = [(ITERATION, t, []) for t in args.targets]
    budgets += [] if args.skip_jacobi else [(JACOBI, t, ["--solver", "jacobi"]) for t in args.jacobi_targets]
    rows, layer = [], None
    for method, target, solver in budgets:
        folder = OUT / name / f"{method.split()[-1]}_{target:g}"
        extra = [*solver, "--target-error", f"{target:g}", *args.bake_args]
        image, info = ba.bake_and_render(scene, folder, extra, samples, args.reuse)
        seconds = info.get("bake_seconds", info["bake_wall_seconds"])
        rows.append({"method": method, "budget": f"--target-error {target:g}", "seconds": seconds,
                     "image": image, **{k: v for k, v in info.items() if k != "bake_seconds"}})
        if method == ITERATION and target == min(args.targets):
            layer = (folder / (scene.stage.stem + ".baked.usda"), info.get("atlas"))
    return rows, *(layer or (None, None))


def mitsuba_rows(args, name: str) -> tuple[list[dict], dict]:
    """One ``mitsuba_render.py render`` with a snapshot at each ``--mitsuba-spp``: rows (cumulative
    render seconds, without the compile) and what the run reports about itself."""
    folder = OUT / name
    folder.mkdir(parents=True, exist_ok=True)
    desc = ba.describe(name, ba.SCENES[name])
    desc_path = folder / "mitsuba.json"
    desc_path.write_text(json.dumps(desc))
    per = args.mitsuba_spp_per_pass or min(16, math.gcd(*args.mitsuba_spp))
    if any(s % per for s in args.mitsuba_spp):
        raise SystemExit(f"--mitsuba-spp {args.mitsuba_spp}: not all multiples of --mitsuba-spp-per-pass {per}")
    checkpoints = sorted({s // per for s in args.mitsuba_spp})
    raw = folder / f"mitsuba_{args.mitsuba_variant}_{per}x{checkpoints[-1]}_{args.mitsuba_max_seconds:g}s.npz"
    if args.llvm_path and "llvm" in args.mitsuba_variant:
        os.environ.setdefault("DRJIT_LIBLLVM_PATH", str(args.llvm_path))  # inherited by Mitsuba's process
    _cached_run(raw, [args.mitsuba_python, HERE / "references" / "mitsuba_render.py", "render", desc_path, raw,
                      "--variant", args.mitsuba_variant, "--spp-per-pass", per, "--passes", checkpoints[-1],
                      "--checkpoints", *checkpoints, "--max-seconds", args.mitsuba_max_seconds],
                f"mitsuba {name}", args.reuse)
    with np.load(raw) as run:
        method = f"Mitsuba 3 path ({run['variant']})"
        meta = {"variant": str(run["variant"]), "compile_seconds": float(run["compile_seconds"]),
                "spp_per_pass": per, "passes": int(run["passes"]), "max_depth": int(run["max_depth"]),
                "max_seconds": args.mitsuba_max_seconds, "DRJIT_LIBLLVM_PATH": os.environ.get("DRJIT_LIBLLVM_PATH")}
        rows = [{"method": method, "budget": f"{int(spp)} spp", "seconds": float(seconds), "spp": int(spp),
                 "compile_seconds": meta["compile_seconds"],
                 "image": snap[..., :3].astype(np.float64) * desc["sensor"]["exposure"]}
                for snap, seconds, spp in zip(run["snapshots"], run["seconds"], run["spp"])]
    return rows, meta


def cycles(args, name: str, layer: Path, atlas: list, samples: int | None, check: dict | None) -> list[dict]:
    """bench_references' Cycles rows on the rbvk layer's atlas (lights at the scene's frame, as
    rbvk bakes them), rendered as the rbvk rows are; invalid where ``check`` failed a light
    kind the scene uses, or the scene has a light Cycles cannot represent."""
    scene = ba.SCENES[name]
    options = SimpleNamespace(out_dir=str(layer.parent.parent), bpy_python=args.bpy_python,
                              cycles_bounces=args.cycles_bounces, cycles_samples=args.cycles_samples,
                              reuse=args.reuse, frame=scene.frame)
    rows = cycles_rows(options, layer, tuple(atlas),
                       lambda baked: ba.render_layer(scene, baked, baked.parent / "render.exr", samples), check)
    return [{**r, "render_wall_seconds": r.pop("render_seconds")} for r in rows]


# --------------------------------------------------------------------------- time to the goal
def time_to(rows: list[dict], goal: float) -> dict:
    """Seconds to ``goal`` rmse/mean by log-log interpolation between the first two rows (in order
    of seconds) that bracket it: {"seconds", "bound": "=" | "<=" | None (not reached), "between"}."""
    pts = sorted((r["seconds"], r["rmse_over_mean"], r["budget"]) for r in rows if r["seconds"] > 0)
    if not pts:
        return {"seconds": None, "bound": None}
    if pts[0][1] <= goal:
        return {"seconds": pts[0][0], "bound": "<=", "between": [pts[0][2]]}
    for (t0, e0, b0), (t1, e1, b1) in zip(pts, pts[1:]):
        if e0 > goal >= e1:
            f = math.log(goal / e0) / math.log(e1 / e0)
            return {"seconds": math.exp(math.log(t0) + f * math.log(t1 / t0)), "bound": "=", "between": [b0, b1]}
    return {"seconds": None, "bound": None}


def _when(t: dict) -> str:
    if t["bound"] is None:
        return "not reached"
    return f"{'<= ' if t['bound'] == '<=' else ''}{t['seconds']:.1f} s ({' .. '.join(t['between'])})"


# --------------------------------------------------------------------------- benchmark
def run_scene(args, name: str, samples: int | None, check: dict | None = None) -> dict:
    ref = ba.load_reference(name)
    mask = ba.compared_mask(ref["prim_id"].astype(np.int64), ref["emitter"], ref["back"])
    rows, layer, atlas = rbvk_rows(args, name, samples)
    result = {"scene": name, "stage": str(ba.SCENES[name].stage), "camera": ba.SCENES[name].camera,
              "pixels": int(mask.sum()),
              "reference": {"file": str(ref["path"]), "device": str(ref["device"]), "spp": int(ref["d64_spp"]),
                            "noise": float(ref["d64_noise"])}}
    if not args.skip_mitsuba:
        mrows, result["mitsuba"] = mitsuba_rows(args, name)
        rows += mrows
    if not args.skip_cycles:
        if layer is None or atlas is None:
            raise SystemExit(f"{name}: no rbvk iteration bake (or its atlas size) for the Cycles rows")
        rows += cycles(args, name, layer, atlas, samples, check)
    for row in rows:
        row.update(ba.scores(row.pop("image"), ref["d64_image"], mask))
    result["rows"] = rows
    result["time_to_goal"] = {m: time_to([r for r in rows if r["method"] == m], args.goal)
                              for m in dict.fromkeys(r["method"] for r in rows if not r.get("invalid"))}
    cyc = [r for r in rows if r["method"].startswith("Cycles")]
    if cyc:
        last = max(cyc, key=lambda r: r["seconds"])
        off = abs(last["mean_ratio"] - 1) > CYCLES_MEAN_TOLERANCE
        result["cycles_validity"] = {"mean_ratio": last["mean_ratio"], "budget": last["budget"],
                                     "invalid": last.get("invalid"), "mean_off": off}
    mitsuba = next((t for m, t in result["time_to_goal"].items() if m.startswith("Mitsuba")), None)
    rbvk = result["time_to_goal"].get(ITERATION)
    if mitsuba and rbvk and mitsuba["seconds"] and rbvk["seconds"]:
        result["mitsuba_over_rbvk"] = {"ratio": mitsuba["seconds"] / rbvk["seconds"],
                                       "bounds": [mitsuba["bound"], rbvk["bound"]]}
    return result


def table(results: list[dict]) -> str:
    f = ba._f
    lines = ["| scene | method | budget | seconds | rmse/mean | low-freq (8x) | mean ratio |",
             "|---|---|---|---|---|---|---|"]
    for res in results:
        for r in res["rows"]:
            budget = r["budget"] + (" (**invalid**)" if r.get("invalid") else "")
            lines.append(f"| {res['scene']} | {r['method']} | {budget} | {f(r['seconds'], '{:.1f}')} "
                         f"| **{f(r['rmse_over_mean'])}** | {f(r['lowfreq_rmse_over_mean'])} | {f(r['mean_ratio'])} |")
    return "\n".join(lines)


def summary(results: list[dict], goal: float) -> str:
    lines = []
    for res in results:
        ref = res["reference"]
        lines.append(f"\n{res['scene']}: time to {goal:.0%} rmse/mean ({res['pixels']} pixels; reference "
                     f"{ref['spp']} spp, its own noise {ref['noise']:.4f})")
        for method, t in res["time_to_goal"].items():
            lines.append(f"- {method}: {_when(t)}")
        if "mitsuba" in res:
            lines.append(f"- (Mitsuba's kernel compile, not in its seconds: {res['mitsuba']['compile_seconds']:.1f} s)")
        v = res.get("cycles_validity")
        if v:
            lines.append(f"- Cycles' mean / reference at {v['budget']}: {v['mean_ratio']:.4f}"
                         + (f" (more than {CYCLES_MEAN_TOLERANCE:.0%} off: its lights are not the scene's)"
                            if v["mean_off"] else "")
                         + (f"; invalid, left out of the times: {v['invalid']}" if v["invalid"] else ""))
        r = res.get("mitsuba_over_rbvk")
        if r:
            exact = r["bounds"] == ["=", "="]
            lines.append(f"- Mitsuba / rbvk iteration: {r['ratio']:.2f}x" + ("" if exact else " (a bound on one side)"))
        else:
            lines.append("- Mitsuba / rbvk iteration: - (one of them did not reach it)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="cornell", help="Comma-separated scene names (bench_accuracy.py --list).")
    ap.add_argument("--targets", type=float, nargs="+", default=[0.04, 0.02, 0.01],
                    help="rbvk --target-error values, default solver (stochastic iteration).")
    ap.add_argument("--jacobi-targets", type=float, nargs="+", default=[0.04, 0.02],
                    help="--target-error values with --solver jacobi.")
    ap.add_argument("--skip-jacobi", action="store_true")
    ap.add_argument("--samples", type=int, default=ba.DEFAULT_SAMPLES, help="rbvk render --samples.")
    ap.add_argument("--mitsuba-python", default=str(ba.ROOT / ".venv-mitsuba" / "bin" / "python"))
    ap.add_argument("--mitsuba-variant", default="llvm_ad_rgb")
    ap.add_argument("--mitsuba-spp", type=int, nargs="+", default=[16, 64, 256, 1024, 4096],
                    help="Checkpoints of the one Mitsuba render (samples a pixel).")
    ap.add_argument("--mitsuba-spp-per-pass", type=int, default=None,
                    help="Default: the checkpoints' greatest common divisor, at most 16.")
    ap.add_argument("--mitsuba-max-seconds", type=float, default=900.0,
                    help="End Mitsuba's passes once its render seconds reach this (one more row there).")
    ap.add_argument("--llvm-path", type=Path, default=LLVM if LLVM.exists() else None,
                    help="DRJIT_LIBLLVM_PATH for Mitsuba's LLVM variants, where the environment has none.")
    ap.add_argument("--skip-mitsuba", action="store_true")
    ap.add_argument("--bpy-python", default=str(ba.ROOT / ".venv-bpy" / "bin" / "python"))
    ap.add_argument("--cycles-samples", type=int, nargs="+", default=[16, 64, 256])
    ap.add_argument("--cycles-bounces", type=int, default=64)
    ap.add_argument("--skip-cycles", action="store_true")
    ap.add_argument("--goal", type=float, default=0.02, help="rmse/mean whose time is interpolated.")
    ap.add_argument("--reuse", action="store_true",
                    help="Keep earlier bakes (same arguments) and raw Mitsuba / Cycles results (re-scoring, "
                         "smoke tests; not for a measurement).")
    ap.add_argument("--out", type=Path, default=OUT / "results.json")
    ap.add_argument("--bake-args", nargs=argparse.REMAINDER, default=[],
                    help="Extra arguments for every rbvk bake (last on the line), e.g. --texel-size 0.1.")
    args = ap.parse_args(argv)
    names = [n for n in args.scenes.split(",") if n]
    unknown = [n for n in names if n not in ba.SCENES]
    if unknown:
        raise SystemExit(f"unknown scenes {unknown}; bench_accuracy.py --list")
    missing = [n for n in names if not ba.have_reference(n)]
    if missing:
        raise SystemExit(f"no reference for {missing} under {ba.reference_dir()} or {ba.DATA}")
    for skip, python, flag in ((args.skip_mitsuba, args.mitsuba_python, "mitsuba"),
                               (args.skip_cycles, args.bpy_python, "bpy")):
        if not skip and not Path(python).exists():
            raise SystemExit(f"--{flag}-python {python}: not found (or --skip-{'cycles' if flag == 'bpy' else flag})")
    samples = args.samples if ba.render_has_samples() else None
    commit = subprocess.run(["git", "-C", str(ba.ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    head = {"commit": commit, "argv": sys.argv,
            "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs",
            "load_average_start": os.getloadavg(), "RBVK_DEVICE": os.environ.get("RBVK_DEVICE"),
            "render_samples": samples, "goal": args.goal}
    check = None
    if not args.skip_cycles:  # every light conversion the Cycles rows use, against closed forms
        check = cycles_analytic_check(SimpleNamespace(out_dir=str(OUT), bpy_python=args.bpy_python))
        head["cycles_analytic_check"] = check
    results = []
    for n in names:
        results.append(run_scene(args, n, samples, check))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({**head, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                        "load_average_end": os.getloadavg(), "results": results}, indent=1))
    print(f"\n{head['machine']}, commit {commit}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
          f"{head['load_average_start'][0]:.1f} at the start, `{' '.join(sys.argv)}`\n")
    print(table(results))
    print(summary(results, args.goal))
    if check:
        print(f"\nCycles' light conversions against closed forms ({check['samples']} samples, tolerance "
              f"{check['tolerance']:.0%}):")
        for c in check["checks"]:
            print(f"- {c['case']}: mean {', '.join(f'{m:.4f}' for m in c['mean_ratio_rgb'])}, worst 8x8 block "
                  f"{c['worst_block_deviation']:.4f}{'' if c['passed'] else ' FAILED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
