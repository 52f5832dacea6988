"""Vast scenes: a long corridor baked in one piece and in sectors (rbvk.bake.sectors).

The corridor of tests/bake/test_sectors.py, N segments long, lit at one end. For each
`--max-texels` budget: sectors, bake time, peak GPU memory, the largest atlas baked in
one pass, and the relative RMS difference of the rendered view against the one-piece
bake (both converged: default bounces), beside both bakes' own error estimates.

    python benchmarks/bench_sectors.py --segments 8 --max-texels 0 6000 3000
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.bake.test_sectors import corridor_stage  # noqa: E402  (one scene for the test and the benchmark)


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--segments", type=int, default=4)
    ap.add_argument("--texel-size", type=float, default=0.1)
    ap.add_argument("--max-texels", type=int, nargs="+", default=[0, 6000, 3000], help="0: one piece")
    ap.add_argument("--target-error", type=float, default=0.03)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "corridor.usda"
        corridor_stage(src, segments=args.segments)
        for budget in args.max_texels:
            out = Path(tmp) / f"b{budget}" / "corridor.baked.usda"
            s = bake_stage(src, BakeOptions(output=out, texel_size=args.texel_size, target_error=args.target_error,
                                            device=args.device, max_texels=budget or 10 ** 9))
            rows.append((budget, s))
            print(f"max texels {budget or 'inf'}: {s.sectors} sectors, {s.seconds:.1f} s", file=sys.stderr)
        with Device(args.device, validation=False, features=("shaderBufferFloat32AtomicAdd",)) as device, \
                CommandPool(device, "bench/commands") as commands:
            name = device.record.name
            images = [render_baked(device, commands, s.output, "/Camera", 128, 128)[..., :3] for _, s in rows]
    ref = images[0]
    covered = ref.sum(axis=2) > 0
    print(f"\n{name}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: corridor of {args.segments} segments "
          f"(2 m each), texel {args.texel_size} m, target error {args.target_error}\n")
    print("| --max-texels | sectors | bake s | peak GPU memory | texels (all sectors) | largest atlas | "
          "estimated error | rel. RMS vs one piece |")
    print("|---|---|---|---|---|---|---|---|")
    for (budget, s), im in zip(rows, images):
        diff = np.sqrt(np.mean((im[covered] - ref[covered]) ** 2)) / np.sqrt(np.mean(ref[covered] ** 2))
        print(f"| {budget or 'one piece'} | {s.sectors} | {s.seconds:.1f} | {s.peak_gpu_bytes / 2**20:.1f} MiB | "
              f"{s.texels:,} | {s.atlas[0]}x{s.atlas[1]} | {s.error:.3f} | {diff:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
