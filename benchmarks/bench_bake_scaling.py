"""Bake time, peak GPU memory and the share of each pass against triangles, texels and
directions.

Scenes: a closed room (inward box, 10 x 4 x 10 m) holding a grid of boxes, lit by a
RectLight sampled explicitly, 1 bounce, a fixed number of directions (no target
error), so rows differ only in scene size. Reports wall time split into atlas layout
(CPU) and transport, the GPU milliseconds per pass (timestamps, all directions), peak
GPU memory, and the bake's estimated error.

    python benchmarks/bench_bake_scaling.py --boxes 8 64 512 --texel-sizes 0.2 0.1
    python benchmarks/bench_bake_scaling.py --boxes 64 --texel-sizes 0.1 --directions 64 256 1024
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from tests.bake.test_bake_hard_cases import box  # noqa: E402  (one box builder for tests and benchmarks)


def scene(n_boxes: int):
    k = int(np.ceil(np.sqrt(n_boxes)))
    parts = [box([-5, 0, -5], [5, 4, 5], inward=True)]
    for i in range(n_boxes):
        gx, gz = divmod(i, k)
        cx, cz = -4.5 + 9 * (gx + 0.5) / k, -4.5 + 9 * (gz + 0.5) / k
        s = 0.35 * 9 / k
        parts.append(box([cx - s / 2, 0, cz - s / 2], [cx + s / 2, s, cz + s / 2], inward=False))
    tris = np.concatenate(parts)
    return tris, np.repeat(np.arange(len(tris) // 2), 2)


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import AreaSource
    from rbvk.bake.loop import bake_of
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device
    from rbvk.vk.memory import Allocation

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--boxes", type=int, nargs="+", default=[8, 64, 512])
    ap.add_argument("--texel-sizes", type=float, nargs="+", default=[0.2, 0.1])
    ap.add_argument("--directions", type=int, nargs="+", default=[256])
    ap.add_argument("--resolution", type=int, default=512)
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    def light_draw(uv):
        pts = np.array([-0.5, 3.95, -0.5]) + uv[:, :1] * [1, 0, 0] + uv[:, 1:] * [0, 0, 1]
        return pts, np.broadcast_to([0.0, -1.0, 0.0], pts.shape).copy()

    light = AreaSource(light_draw, np.array([50.0, 50.0, 50.0]))
    rows = []
    with Device(args.device, validation=False, features=("shaderBufferFloat32AtomicAdd",)) as device, \
            CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        for n in args.boxes:
            tris, groups = scene(n)
            for texel in args.texel_sizes:
                t0 = time.perf_counter()
                atlas = build_atlas(tris, groups, texel)
                atlas_s = time.perf_counter() - t0
                for n_dirs in args.directions:
                    Allocation.reset_peak()
                    r = bake_of(device, commands, tris, np.full((len(tris), 3), 0.6), np.zeros((len(tris), 3)), atlas,
                             n_dirs, 1, args.resolution, area_lights=(light,))
                    rows.append((len(tris), int(atlas.covered.sum()), texel, atlas_s, r, Allocation.peak_bytes))
                    print(f"{len(tris)} tris, {atlas.covered.sum()} texels, {n_dirs} directions: atlas {atlas_s:.1f} s,"
                          f" bake {r.seconds:.1f} s", file=sys.stderr)
    print(f"\n{name}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: "
          f"bundles {args.resolution}^2, 1 bounce, one RectLight (explicit samples until 2 % estimated error)\n")
    print("| triangles | texels (m) | directions | atlas s (CPU) | transport s | GPU ms per pass, all directions "
          "(share) | peak GPU memory | estimated error |")
    print("|---|---|---|---|---|---|---|---|")
    for n_tris, texels, texel, atlas_s, r, peak in rows:
        total = sum(r.gpu_ms.values()) or 1.0
        passes = ", ".join(f"{k} {v:.0f} ({100 * v / total:.0f} %)" for k, v in sorted(r.gpu_ms.items()))
        print(f"| {n_tris:,} | {texels:,} ({texel}) | {r.directions} | {atlas_s:.2f} | {r.seconds:.2f} | {passes} | "
              f"{peak / 2**20:.1f} MiB | {r.error:.3f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
