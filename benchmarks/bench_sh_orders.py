"""Cost of each SH order: the same bake of the Cornell box at L0, L1 and L2.

Every row is the whole pipeline (`bake_stage`, as `rbvk bake --sh N`) with the same
directions, bounces and seed, so the rows differ only in the SH accumulation and output.
Reported: wall time, GPU milliseconds of the radiance exchange and of the explicit
area-light pass (timestamp sums), peak GPU memory, the bake's estimated relative RMS
error of the irradiance (two independent halves) and, for L1 / L2, the relative RMS
difference between the irradiance the SH maps give at each texel's own normal and the
irradiance map (the SH truncation error plus the SH estimators' extra noise; the SH
light maps are meant for other normals, this is their error at the one normal with an
exact answer).

    python benchmarks/bench_sh_orders.py --orders 0 1 2 --directions 512 --bounces 2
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
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def sh_irradiance_error(stage_out: Path, normals: np.ndarray, order: int) -> float:
    """Relative RMS over covered texels of E_SH(n_texel) - E_map; `normals` (H, W, 3)."""
    from rbvk.bake.sh_maps import SH_NAMES, coefficients, irradiance
    from rbvk.bake.textures import read_exr

    tex = stage_out.parent / "textures"
    stem = stage_out.name.split(".")[0]
    irr = read_exr(tex / f"{stem}.irradiance.exr")
    covered = irr[..., 3] > 0.5
    c = np.stack([read_exr(tex / f"{stem}.sh.{name}.exr")[..., :3] for name in SH_NAMES[:coefficients(order)]],
                 axis=2)
    e_sh = irradiance(c, normals)
    diff = (e_sh - irr[..., :3])[covered]
    return float(np.sqrt(np.mean(diff ** 2)) / np.sqrt(np.mean(irr[..., :3][covered] ** 2)))


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from rbvk.bake import pipeline
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", default=str(Path(__file__).resolve().parent.parent / "examples" / "cornell_box.usda"))
    ap.add_argument("--orders", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--directions", type=int, default=512)
    ap.add_argument("--bounces", type=int, default=2)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    from rbvk.vk.memory import Allocation

    # keep the bake's texel normals and GPU times (the summary has neither)
    captured = {}
    real_write = pipeline.write_outputs

    def write_outputs(scene, parts, *rest, **kw):
        from rbvk.bake.atlas import texel_points

        assert len(parts) == 1, "one-piece bakes only"
        atlas = parts[0].atlas
        pts = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)
        captured["normals"] = pts[..., 1, :3]
        captured["gpu_ms"] = dict(parts[0].result.gpu_ms)
        return real_write(scene, parts, *rest, **kw)

    pipeline.write_outputs = write_outputs
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for order in args.orders:
            out = Path(tmp) / f"cornell{order}.baked.usda"
            options = BakeOptions(output=out, directions=args.directions, bounces=args.bounces, target_error=None,
                                  device=args.device, sh=str(order))
            Allocation.reset_peak()
            s = bake_stage(Path(args.stage), options)
            err = sh_irradiance_error(out, captured["normals"], order) if order else None
            rows.append((order, s, dict(captured["gpu_ms"]), err))
            print(f"L{order}: {s.seconds:.1f} s, error {s.error:.4f}", file=sys.stderr)
    first = rows[0][1]
    print(f"\n{first.device}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: {Path(args.stage).name}, "
          f"atlas {first.atlas[0]}x{first.atlas[1]} ({first.texels} texels), bundles {first.bundle_res}^2, "
          f"{args.directions} directions x {args.bounces} bounces, load average {os.getloadavg()[0]:.1f}\n")
    print("| SH order | coefficients | bake s | exchange GPU ms | area-light GPU ms | peak GPU memory | "
          "estimated rel. RMS error (irradiance) | SH vs irradiance map, rel. RMS |")
    print("|---|---|---|---|---|---|---|---|")
    for order, s, gpu, err in rows:
        print(f"| L{order} | {(order + 1) ** 2} | {s.seconds:.1f} | {gpu.get('exchange', 0):.0f} | "
              f"{gpu.get('area_light', 0):.0f} | {s.peak_gpu_bytes / 2**20:.1f} MiB | {s.error:.4f} | "
              f"{'-' if err is None else f'{err:.4f}'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
