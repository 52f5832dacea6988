"""The seed's comparison: a displaced mesh pre-tessellated on the CPU versus tessellated
on the GPU during the bake (memory and time), and how far apart the two bakes are.

Scene: a 2 m plane of `--quads`^2 cells displaced by a generated height map (two
periods of a sinusoid in u times one in v, `--amplitude` m peak to peak), a sun 30
degrees off the normal and a uniform dome, albedo 0.5, one bounce. The GPU bake draws
the flat cells through the tessellation stages at the level the tracer picks (a
displaced micro-triangle no larger than a bundle pixel); the CPU bake draws the same
surface (rbvk.bundle.tessellation, the same formula) as flat micro-triangles, with the
uniform grid level whose count per cell (level^2) is the nearest to the GPU
tessellator's (rings: rbvk.bundle.tessellation.gpu_triangle_count), into the same atlas
texels. Reports geometry bytes (vertex, plane and height-map buffers), node-buffer
bytes (nodes + neighbours), peak GPU memory, bake time, GPU ms per pass (timestamps),
CPU pre-processing time, both bakes' estimated errors and their per-texel difference.

    python benchmarks/bench_tessellation.py --quads 8 --texel-size 0.025 --directions 256

JSON goes to benchmarks/out/bench_tessellation.json.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from tests.gpu.displaced_scenes import displaced_plane, pretessellated  # noqa: E402  (shared with the tests)


def height_map(texels: int) -> np.ndarray:
    c = (np.arange(texels) + 0.5) / texels
    return 0.5 + 0.5 * np.sin(4 * np.pi * c[None, :]) * np.cos(2 * np.pi * c[:, None])


def geometry_bytes(geometry) -> int:
    """Vertex streams, triangle planes and the height map of a BundleGeometry."""
    total = sum(b.size for b in geometry.buffers) + (geometry.planes.size if geometry.planes is not None else 0)
    if geometry.height_image is not None:
        total += 4 * geometry.height_image.width * geometry.height_image.height
    return int(total)


def run_bake(device, commands, tris, atlas, disp, args, sun):
    from rbvk.bake import loop
    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.layouts import BUNDLE_NODE
    from rbvk.vk.memory import Allocation

    seen = {}
    original_init, original_destroy = RayBundleTracer.__init__, RayBundleTracer.destroy

    def spy_init(self, *a, **kw):  # the bake's own tracer: its geometry and level
        original_init(self, *a, **kw)
        seen.update(geometry=geometry_bytes(self.geometry), level=float(self.tess_level))

    def spy_destroy(self):  # the node buffer as the bake left it (sized from counts)
        if self.commands is not None:
            seen["nodes"] = int(self.capacity * BUNDLE_NODE.size)
        original_destroy(self)

    RayBundleTracer.__init__, RayBundleTracer.destroy = spy_init, spy_destroy
    try:
        Allocation.reset_peak()
        albedo = np.full((len(tris), 3), 0.5)
        r = loop.bake_of(device, commands, tris, albedo, np.zeros_like(albedo), atlas, args.directions, 1,
                          args.resolution, seed=args.seed, dome_radiance=(0.5, 0.5, 0.5), distant=(sun,),
                          target_error=None, displacement=disp)
        peak = Allocation.peak_bytes
    finally:
        RayBundleTracer.__init__, RayBundleTracer.destroy = original_init, original_destroy
    return r, {
        "geometry_bytes": seen["geometry"],
        "node_buffer_bytes": seen["nodes"],
        "peak_gpu_bytes": int(peak),
        "tess_level": seen["level"],
        "bake_s": r.seconds,
        "gpu_ms": {k: float(v) for k, v in sorted(r.gpu_ms.items())},
        "estimated_error": float(r.error),
    }


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.solver import DistantSource
    from rbvk.bundle.tessellation import gpu_triangle_count
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quads", type=int, default=8, help="cells per side of the 2 m plane")
    ap.add_argument("--texel-size", type=float, default=0.025)
    ap.add_argument("--resolution", type=int, default=None, help="bundle resolution (default: pixel = texel / 2)")
    ap.add_argument("--directions", type=int, default=256)
    ap.add_argument("--amplitude", type=float, default=0.2, help="peak-to-peak displacement, m")
    ap.add_argument("--height-texels", type=int, default=256)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default=None)
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "benchmarks" / "out" / "bench_tessellation.json")
    args = ap.parse_args(argv)

    tris, disp = displaced_plane(height_map(args.height_texels), args.amplitude, quads=args.quads)
    if args.resolution is None:  # a bundle pixel half a texel, as the bake's default
        args.resolution = int(np.ceil(2 * (2 * np.sqrt(2) * 1.1) / args.texel_size))
    theta = np.radians(30)
    sun = DistantSource(np.array([np.sin(theta), 0.0, np.cos(theta)]), np.array([2.0, 2.0, 2.0]), angle_deg=0.0)
    t0 = time.perf_counter()
    atlas = build_atlas(tris, np.zeros(len(tris), int), args.texel_size, displacement=disp)
    atlas_s = time.perf_counter() - t0
    with Device(args.device, validation=False, features=("tessellationShader", "shaderBufferFloat32AtomicAdd")) \
            as device, CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        gpu_r, gpu = run_bake(device, commands, tris, atlas, disp, args, sun)
        level = int(gpu["tess_level"])
        per_cell_gpu = gpu_triangle_count(level)
        cpu_level = max(1, int(round(np.sqrt(per_cell_gpu))))
        t0 = time.perf_counter()
        micro, micro_atlas = pretessellated(tris, disp, atlas, cpu_level)
        pre_s = time.perf_counter() - t0
        cpu_r, cpu = run_bake(device, commands, micro, micro_atlas, None, args, sun)
    gpu.update(micro_triangles=len(tris) * per_cell_gpu, cpu_preprocess_s=atlas_s)
    cpu.update(micro_triangles=len(micro), grid_level=cpu_level, cpu_preprocess_s=pre_s)
    # texels wholly on the surface (chart borders are covered partly, differently by the two rasterizations)
    both = atlas.covered & micro_atlas.covered & (atlas.texel_area > 0.99 * args.texel_size ** 2)
    a, b = gpu_r.irradiance[both].mean(axis=1), cpu_r.irradiance[both].mean(axis=1)
    diff = float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))
    result = {
        "device": name, "date": time.strftime("%Y-%m-%d"), "command": " ".join([Path(sys.argv[0]).name] + sys.argv[1:]),
        "scene": {"cells": len(tris), "texels": int(both.sum()), "texel_size": args.texel_size,
                  "bundle_resolution": args.resolution, "directions": args.directions,
                  "amplitude_m": args.amplitude},
        "gpu_tessellated": gpu, "cpu_pretessellated": cpu,
        "irradiance": {"relative_rms_difference": diff, "mean_ratio_gpu_over_cpu": float(a.mean() / b.mean()),
                       "combined_error_estimate": float(np.hypot(gpu_r.error, cpu_r.error))},
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(result, indent=2))
    mib = 2.0 ** -20
    print(f"{name}: {len(tris)} cells, level {level} ({per_cell_gpu} GPU triangles a cell) vs CPU grid "
          f"{cpu_level} ({cpu_level ** 2} a cell), {both.sum()} texels, bundles {args.resolution}^2, "
          f"{args.directions} directions")
    print("| path | micro-triangles | geometry KiB | nodes KiB | peak GPU MiB | CPU prep s | bake s | "
          "GPU ms per pass | est. error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for label, row in (("GPU tessellation", gpu), ("CPU pre-tessellated", cpu)):
        passes = ", ".join(f"{k} {v:.0f}" for k, v in row["gpu_ms"].items())
        print(f"| {label} | {row['micro_triangles']:,} | {row['geometry_bytes'] / 1024:.0f} | "
              f"{row['node_buffer_bytes'] / 1024:.0f} | {row['peak_gpu_bytes'] * mib:.1f} | "
              f"{row['cpu_preprocess_s']:.2f} | {row['bake_s']:.1f} | {passes} | {row['estimated_error']:.3f} |")
    print(f"irradiance: relative RMS difference {diff:.4f}, mean ratio {a.mean() / b.mean():.4f}, "
          f"combined error estimate {np.hypot(gpu_r.error, cpu_r.error):.4f}; JSON: {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
