"""The bake's estimated error against its true error, for area-lit scenes, as the light
samples and directions grow (set by decreasing target errors).

Scenes (tests/bake/area_error_scenes.py): `plane`, a floor under a RectLight, no bounce,
checked against Lambert's polygon formula; `box`, a closed box with a DiskLight and a
shadowing block, `--bounces` 0 or 1, checked against a converged bake. For each target error
and seed, the bake runs until its estimate is below the target; the table gives the mean
light samples and directions used, the RMS over seeds of the estimated and of the true
relative RMS error, and their ratio (1: calibrated; below 1: the estimate is optimistic).

    python benchmarks/bench_area_error.py --scene plane --targets 0.08 0.04 0.02 0.01 --seeds 8
    python benchmarks/bench_area_error.py --scene box --bounces 0 --targets 0.04 0.02 0.01 --seeds 8
    python benchmarks/bench_area_error.py --scene box --bounces 1 --targets 0.08 0.02 --seeds 6
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device
    from tests.bake.area_error_scenes import BoxWithDisk, PlaneUnderRect

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", choices=["plane", "box"], default="plane")
    ap.add_argument("--targets", type=float, nargs="+", default=[0.08, 0.04, 0.02, 0.01])
    ap.add_argument("--seeds", type=int, default=8)
    ap.add_argument("--bounces", type=int, default=0, help="box scene: 0 (direct light only) or 1")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    rows = []
    with Device(args.device, validation=False, features=("shaderBufferFloat32AtomicAdd",)) as device, \
            CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        scene = PlaneUnderRect() if args.scene == "plane" else BoxWithDisk(args.bounces)
        if args.scene == "box":
            t0 = time.perf_counter()
            ref = scene.converge((device, commands))
            print(f"reference: {ref.light_errors[0][1]} samples, {ref.directions} directions, estimated error "
                  f"{ref.error:.4f}, {time.perf_counter() - t0:.0f} s", file=sys.stderr)
        for target in args.targets:
            est, true, samples, dirs, secs = [], [], [], [], []
            for seed in range(args.seeds):
                r = scene.bake((device, commands), target, seed)
                est.append(r.error)
                true.append(scene.true_error(r))
                samples.append(r.light_errors[0][1])
                dirs.append(r.directions)
                secs.append(r.seconds)
                print(f"target {target} seed {seed}: {samples[-1]} samples, {dirs[-1]} directions, estimated "
                      f"{est[-1]:.4f}, true {true[-1]:.4f}", file=sys.stderr)
            est, true = np.array(est), np.array(true)
            rows.append((target, np.mean(samples), np.mean(dirs), np.sqrt(np.mean(est ** 2)),
                         np.sqrt(np.mean(true ** 2)), np.mean(secs)))
    what = ("floor under a RectLight, no bounce, vs Lambert's formula" if args.scene == "plane" else
            f"box with a DiskLight and a block, {args.bounces} bounce(s), vs a converged bake")
    print(f"\n{name}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: {what}, {args.seeds} seeds a row\n")
    print("| target error | light samples | directions (last bounce) | estimated rel. RMS error | true rel. RMS error "
          "| estimated / true | bake s |")
    print("|---|---|---|---|---|---|---|")
    for target, samples, dirs, est, true, secs in rows:
        print(f"| {target} | {samples:.0f} | {dirs:.0f} | {est:.4f} | {true:.4f} | {est / true:.2f} | {secs:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
