"""Radiance exchange: bake time against error on an analytic furnace.

A closed cube (inward normals) with emission 1 and albedo 0: after one gather every
texel's irradiance is exactly pi. For each number of directions the bake's wall time,
GPU time per pass, the true relative RMS error over texels and the bake's own
two-halves estimate of it are reported, so the error estimate is checked as well.

    python benchmarks/bench_exchange.py --directions 32 128 512 --resolution 256
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rbvk.bake.atlas import build_atlas  # noqa: E402
from rbvk.bake.loop import bake_of  # noqa: E402
from rbvk.vk.commands import CommandPool  # noqa: E402
from rbvk.vk.device import Device  # noqa: E402
from tests.gpu.test_bake_transport import inward_cube  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--directions", type=int, nargs="+", default=[32, 128, 512])
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--texel-size", type=float, default=1 / 32)
    ap.add_argument("--device", default=None)
    ap.add_argument("-o", "--output", default=None)
    args = ap.parse_args(argv)
    tris = inward_cube()
    t0 = time.perf_counter()
    atlas = build_atlas(tris, np.arange(len(tris)) // 2, texel_size=args.texel_size)
    atlas_s = time.perf_counter() - t0
    rows = []
    with Device(args.device, validation=False, features=("shaderBufferFloat32AtomicAdd",)) as device:
        commands = CommandPool(device, "bench/commands")
        name = device.record.name
        bake_of(device, commands, tris, np.zeros((12, 3)), np.ones((12, 3)), atlas, 2, 1, args.resolution)  # warm-up
        for n in args.directions:
            r = bake_of(device, commands, tris, np.zeros((12, 3)), np.ones((12, 3)), atlas, n, 1, args.resolution)
            e = r.irradiance[atlas.covered][:, 0]
            true_error = float(np.sqrt(np.mean((e - np.pi) ** 2)) / np.pi)
            rows.append({"directions": n, "seconds": r.seconds, "true_rel_rms": true_error,
                         "estimated_rel_rms": r.error, "mean_bias": float(e.mean() / np.pi - 1),
                         "gpu_ms": r.gpu_ms})
            print(json.dumps(rows[-1]), file=sys.stderr)
        commands.destroy()
    print(f"\n{name}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: furnace cube, "
          f"{atlas.width}x{atlas.height} atlas ({int(atlas.covered.sum())} texels, built in {atlas_s:.2f} s), "
          f"bundles {args.resolution}^2\n")
    print("| directions | bake s | s/direction | true rel. RMS error | estimated (two halves) | mean bias "
          "| GPU ms per pass (all directions) |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        passes = ", ".join(f"{k} {v:.0f}" for k, v in sorted(r["gpu_ms"].items()))
        print(f"| {r['directions']} | {r['seconds']:.2f} | {r['seconds'] / r['directions']:.3f} | "
              f"{r['true_rel_rms']:.4f} | {r['estimated_rel_rms']:.4f} | {r['mean_bias']:+.4f} | {passes} |")
    if args.output:
        Path(args.output).write_text(json.dumps({"device": name, "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
