"""`rbvk bake` of the bundled Cornell box: time against the bake's estimated error.

For each target error the whole pipeline runs (scene, atlas, direct light, bounces,
EXR and USD output) with 3 bounces; reported are wall time, directions in the last
bounce and the estimated relative RMS error (two independent halves). There is no
converged reference in this table (the Mitsuba comparison is still to do), so the
error is the bake's own estimate, whose calibration benchmarks/bench_exchange.py checks
on an analytic scene.

    python benchmarks/bench_bake.py --targets 0.08 0.04 0.02
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def main(argv=None) -> int:
    import os

    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from rbvk.bake.pipeline import BakeOptions, bake_stage

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", default=str(Path(__file__).resolve().parent.parent / "examples" / "cornell_box.usda"))
    ap.add_argument("--targets", type=float, nargs="+", default=[0.08, 0.04, 0.02])
    ap.add_argument("--bounces", type=int, default=3)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for target in args.targets:
            options = BakeOptions(output=Path(tmp) / "cornell.baked.usda", bounces=args.bounces, target_error=target,
                                  device=args.device)
            s = bake_stage(Path(args.stage), options)
            rows.append((target, s))
            print(f"target {target}: {s.seconds:.1f} s, error {s.error:.4f}", file=sys.stderr)
    print(f"\n{rows[0][1].device}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: {Path(args.stage).name}, "
          f"atlas {rows[0][1].atlas[0]}x{rows[0][1].atlas[1]} ({rows[0][1].texels} texels), "
          f"bundles {rows[0][1].bundle_res}^2, {args.bounces} bounces\n")
    print("| target error | bake s | directions (last bounce) | estimated rel. RMS error | peak GPU memory |")
    print("|---|---|---|---|---|")
    for target, s in rows:
        print(f"| {target} | {s.seconds:.1f} | {s.directions} | {s.error:.4f} | {s.peak_gpu_bytes / 2**20:.1f} MiB |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
