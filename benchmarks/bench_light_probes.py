"""Light probes (`rbvk bake --probes`) against Mitsuba 3's irradiance at the same points.

    python benchmarks/bench_light_probes.py --scenes cornell,indirect,sunsky \
        --mitsuba-python /tmp/mi_venv/bin/python --mitsuba-seconds 120 [--bake-args ...]

Per scene: ``rbvk bake STAGE --probes auto`` (the CLI's defaults otherwise, or
``--bake-args``) into ``benchmarks/out/light_probes/SCENE/``; the layer's probes
(``/rbvk_light_probes``) give each probe's irradiance at the six axis normals
(E(n) = sum A_l c_lm Y_lm(n)); ``references/mitsuba_probes.py`` estimates the same
from Mitsuba's path tracer (next-event estimation of the emitters at the probe plus
cosine-distributed rays for the rest). Reported: RMSE over the reference's mean over
every probe, normal and channel (the accuracy issue's normalisation), the same minus
the reference's own noise, the mean ratio, the 1 % worst probes' share of the squared
error and the figure without them (probes beside a small light, whose light SH L2 cannot
hold: up to ~10 % of a point light's irradiance, sh_maps.SH_ORDER_RULE), the bake's
estimate of its probes' error and estimate / measured, the bake's seconds.
Mitsuba's LLVM backend needs ``DRJIT_LIBLLVM_PATH`` (``--llvm-path``, default the
system's libLLVM 19 where present).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent))

import bench_accuracy as ba  # noqa: E402

OUT = ba.ROOT / "benchmarks" / "out" / "light_probes"
AXES = np.concatenate([np.eye(3), -np.eye(3)])
LLVM = Path("/usr/lib/x86_64-linux-gnu/libLLVM-19.so")


def layer_probes(baked: Path) -> dict:
    """The probes of a baked layer: positions (metres), irradiance at AXES, the estimate."""
    from pxr import Usd, UsdGeom

    from rbvk.bake.sh_maps import irradiance

    stage = Usd.Stage.Open(str(baked))
    prim = stage.GetPrimAtPath("/rbvk_light_probes")
    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    positions = np.asarray(UsdGeom.Points(prim).GetPointsAttr().Get(), float) * mpu
    sh = np.asarray(UsdGeom.PrimvarsAPI(prim).GetPrimvar("rbvk:probe:sh").Get(), float).reshape(-1, 9, 3)
    return {"positions": positions, "irradiance": irradiance(sh[:, None], AXES[None]),
            "estimate": float(prim.GetAttribute("rbvk:probe:estimatedRelativeRmsError").Get()),
            "spacing": float(prim.GetAttribute("rbvk:probe:gridSpacing").Get()) * mpu,
            "dropped": int(prim.GetAttribute("rbvk:probe:dropped").Get())}


def compare(got: np.ndarray, reference: np.ndarray, halves: np.ndarray) -> dict:
    """RMSE over the reference's mean (probes x normals x channels), its noise, the mean ratio
    and the share of the squared error in the 1 % worst probes."""
    mean = float(reference.mean())
    d2 = ((got - reference) ** 2).sum(axis=(1, 2))
    noise = float(np.sqrt(np.mean((halves[0] - halves[1]) ** 2)) / 2 / mean)
    rmse = float(np.sqrt(np.mean((got - reference) ** 2)) / mean)
    order = np.argsort(d2)[::-1]
    worst, rest = order[:max(1, len(d2) // 100)], order[max(1, len(d2) // 100):]
    return {"rmse_over_mean": rmse, "reference_noise": noise,
            "without_worst_1pct": float(np.sqrt(np.mean((got[rest] - reference[rest]) ** 2)) / mean),
            "minus_noise": float(np.sqrt(max(rmse ** 2 - noise ** 2, 0.0))),
            "mean_ratio": float(got.mean() / mean), "worst_1pct_share": float(d2[worst].sum() / d2.sum())}


def run_scene(args, name: str) -> dict:
    scene = ba.SCENES[name]
    folder = OUT / name
    folder.mkdir(parents=True, exist_ok=True)
    baked = folder / (scene.stage.stem + ".baked.usda")
    frame = ["--frame", scene.frame] if scene.frame is not None else []
    bake_args = ["--probes", args.probes, *args.bake_args]
    info_path = folder / "bake.json"
    if args.reuse and baked.exists() and info_path.exists() and json.loads(info_path.read_text())["args"] == bake_args:
        info = json.loads(info_path.read_text())
        out, wall = info["stdout"], info["wall"]
        print(f"[{name}] reusing {baked}", file=sys.stderr)
    else:
        out, wall = ba.rbvk_cli(["bake", scene.stage, "-o", baked, *frame, *bake_args], f"bake {name}")
        info_path.write_text(json.dumps({"args": bake_args, "stdout": out, "wall": wall}))
    ours = layer_probes(baked)
    (folder / "mitsuba.json").write_text(json.dumps(ba.describe(name, scene)))
    np.savez(folder / "probes.npz", positions=ours["positions"], normals=AXES)
    env = dict(os.environ)
    if args.llvm_path and "llvm" in args.mitsuba_variant:
        env.setdefault("DRJIT_LIBLLVM_PATH", str(args.llvm_path))
    subprocess.run([args.mitsuba_python, HERE / "references" / "mitsuba_probes.py", folder / "mitsuba.json",
                    folder / "probes.npz", folder / "mitsuba.npz", "--variant", args.mitsuba_variant,
                    "--samples", str(args.mitsuba_samples), "--max-seconds", str(args.mitsuba_seconds)],
                   check=True, env=env)
    from rbvk.bake.sh_maps import irradiance

    with np.load(folder / "mitsuba.npz") as z:
        reference, halves = z["irradiance"], z["halves"]
        # Mitsuba's own SH L2 of the probes, read as the bake's are: what the bake should give
        reference_sh = irradiance(z["sh"][:, None], AXES[None])
        sh_halves = np.stack([irradiance(h[:, None], AXES[None]) for h in z["sh_halves"]])
        meta = {"mitsuba_seconds": float(z["seconds"]), "mitsuba_samples": int(z["samples"]),
                "variant": str(z["variant"])}
    row = {"scene": name, "probes": len(ours["positions"]), "dropped": ours["dropped"], "spacing": ours["spacing"],
           "bake_args": args.bake_args, "bake_wall_seconds": wall, **ba.parse_bake(out),
           **compare(ours["irradiance"], reference, halves), "estimate": ours["estimate"], **meta,
           "vs_sh": compare(ours["irradiance"], reference_sh, sh_halves),
           "sh_itself": compare(reference_sh, reference, halves)}
    row["estimate_over_measured"] = row["estimate"] / row["minus_noise"] if row["minus_noise"] > 0 else float("nan")
    bake = row["vs_sh"]["minus_noise"]
    row["estimate_over_bake_error"] = row["estimate"] / bake if bake > 0 else float("nan")
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default="cornell,indirect,sunsky")
    ap.add_argument("--probes", default="auto", help="rbvk bake --probes.")
    ap.add_argument("--mitsuba-python", default=str(ba.ROOT / ".venv-mitsuba" / "bin" / "python"))
    ap.add_argument("--mitsuba-variant", default="llvm_ad_rgb")
    ap.add_argument("--mitsuba-samples", type=int, default=256, help="Samples a probe and normal in each pass.")
    ap.add_argument("--mitsuba-seconds", type=float, default=120.0)
    ap.add_argument("--llvm-path", type=Path, default=LLVM if LLVM.exists() else None)
    ap.add_argument("--out", type=Path, default=OUT / "results.json")
    ap.add_argument("--reuse", action="store_true", help="Keep a bake made with the same arguments.")
    ap.add_argument("--bake-args", nargs=argparse.REMAINDER, default=[])
    args = ap.parse_args(argv)
    rows = [run_scene(args, name) for name in args.scenes.split(",")]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(rows, indent=1))
    print("| scene | probes (dropped) | spacing m | bake s | rmse/mean | ref. noise | minus noise | mean ratio | "
          "1 % worst share | without them | est. | est/meas | Mitsuba samples, s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['probes']} ({r['dropped']}) | {r['spacing']:.3g} | {r['bake_wall_seconds']:.0f} | "
              f"**{r['rmse_over_mean']:.4f}** | {r['reference_noise']:.4f} | {r['minus_noise']:.4f} | "
              f"{r['mean_ratio']:.4f} | {r['worst_1pct_share']:.2f} | {r['without_worst_1pct']:.4f} | "
              f"{r['estimate']:.4f} | "
              f"{r['estimate_over_measured']:.2f} | {r['mitsuba_samples']}, {r['mitsuba_seconds']:.0f} |")
    print("\nThe same probes against Mitsuba's SH L2 of them (the bake's own error), and Mitsuba's SH L2 "
          "against its exact irradiance (the representation's error):\n")
    print("| scene | rbvk vs Mitsuba SH L2: rmse/mean | ref. noise | minus noise | mean ratio | est/that | "
          "SH L2 vs exact: rmse/mean | mean ratio |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        v, t = r["vs_sh"], r["sh_itself"]
        print(f"| {r['scene']} | **{v['rmse_over_mean']:.4f}** | {v['reference_noise']:.4f} | {v['minus_noise']:.4f} | "
              f"{v['mean_ratio']:.4f} | {r['estimate_over_bake_error']:.2f} | {t['rmse_over_mean']:.4f} | "
              f"{t['mean_ratio']:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
