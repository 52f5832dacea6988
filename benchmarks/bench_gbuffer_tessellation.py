"""The dynamic renderer's frame without and with tessellation (issue 4, section 4: the
seed's 29 ms without vs 31 ms with Phong tessellation on a Radeon HD 6990).

Two scenes, each rendered with `--tessellation off` (the flat cage) and `auto` (the
scene's own tessellation), `--frames` frames after one warm-up, the two renderers taking
turns frame by frame (a shared machine's load drifts):
- **phong**: the 4 m ground and a 2 m octahedron marked `rbvk:tessellation = "phong"`
  (tests/render/tessellated_scenes.py), under a DistantLight;
- **displaced**: the 2 m floor of tests/bake/displaced_stage.py (8 x 8 quads, a 256^2
  sinusoid height map, 0.1 m) under a DistantLight.
Per pass (timestamps: gbuffer, direct = shadow maps + lookups, gi/* with --estimator
vpl/bidir, compose, tonemap) the median GPU ms and half the interquartile range; the
level the G-buffer chose and the triangles the G-buffer (and each shadow map) draws; and, measured beside the time, the geometric error of the
G-buffer: the distance along each pixel ray (every `--error-stride`-th pixel, rays more
than 60 degrees from the surface left out) between the G-buffer point and the exact
surface (where the flat cage misses the curved ball, the ray's G-buffer point is on the
ground behind it) (numpy: the Phong octahedron ray cast at level 32, or the analytic height field),
median and 99th percentile over the pixels of the tessellated mesh. The GI passes (RSMs, ISM points, eye bundles) see the flat
cage in both rows (README).

    python benchmarks/bench_gbuffer_tessellation.py --width 320 --height 240
    python benchmarks/bench_gbuffer_tessellation.py --width 1920 --height 1080 --estimator bidir --device nvidia
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation

import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from tests.bake.displaced_stage import displaced_stage  # noqa: E402
from tests.gpu.displaced_scenes import sinusoid_map  # noqa: E402
from tests.render import scenes  # noqa: E402
from tests.render.rays import pixel_rays  # noqa: E402
from tests.render.tessellated_scenes import (facing, floor_distances, gbuffer_distances, octahedron,  # noqa: E402
                                             phong_mesh, ray_distances)

SCALE = 0.1  # the displaced floor's height (m)


def stages(folder: Path) -> dict[str, tuple[Path, str]]:
    sun = scenes.distant_light(2.0, (-90.0 + 50.0, 30.0, 0))
    phong = scenes.write_stage(folder / "phong.usda", scenes.material("Grey"), scenes.ground(), octahedron("phong"),
                               sun, scenes.camera_down(3.5))
    return {"phong": (phong, "/Camera"), "displaced": (displaced_stage(folder, sinusoid_map(256, 2), SCALE),
                                                       "/World/Camera")}


def run(device, commands, stage: Path, variants: list, frames: int) -> list:
    """Frames of one stage under each of `variants` (RenderOptions), one renderer each,
    taking turns frame by frame so a shared machine's changing load falls on all alike.
    Per variant: (per-frame GPU ms, G-buffer position, centre, world-to-clip, level)."""
    from rbvk.bundle.tessellation import gpu_triangle_count
    from rbvk.render.dynamic import DynamicRenderer, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    made = []
    try:
        for options in variants:
            scene = load_dynamic_scene(stage, None, options.tessellation)
            renderer = DynamicRenderer(device, commands, scene, options)
            made.append(renderer)
            view = frame_view(scene, options, None, set())
            renderer.bench = (view, frame_lights(scene, options, renderer), [])
            renderer.render(*renderer.bench[:2])  # warm-up
        for _ in range(frames):
            for renderer in made:
                view, lights, runs = renderer.bench
                runs.append(dict(renderer.render(view, lights)))
        out = []
        for renderer in made:
            view, _, runs = renderer.bench
            level = renderer.gbuffer_pass.tess_level if renderer.gbuffer_pass.tess_pipeline else None
            tess = renderer.scene.tessellation
            patches = int(tess.mask.sum()) if level is not None else 0
            drawn = len(renderer.scene.triangles) - patches + patches * gpu_triangle_count(int(level or 1))
            out.append((runs, renderer.gbuffer.position.read(commands), renderer.scene.centre,
                        view.world_to_clip(np.zeros(3)), (level, drawn)))
        return out
    finally:
        for renderer in made:
            renderer.destroy()


def geometric_error(name: str, position, centre, world_to_clip, width: int, height: int, stride: int):
    """(median, 99th percentile, pixels) of |G-buffer distance - exact distance| along the
    rays of every stride-th pixel that meet the tessellated mesh, in metres."""
    origins, dirs = pixel_rays(world_to_clip, width, height)
    grid = (np.arange(height)[::stride, None] * width + np.arange(width)[None, ::stride])
    h, w = grid.shape
    origins, dirs = origins[grid.ravel()], dirs[grid.ravel()]
    got, hit = gbuffer_distances(position[::stride, ::stride], centre, origins, dirs)
    if name == "phong":  # the Phong octahedron and scenes.ground()'s 4 m quad
        ground = np.array([[(-2, 0, 2), (2, 0, 2), (2, 0, -2)], [(-2, 0, 2), (2, 0, -2), (-2, 0, -2)]], float)
        expected = ray_distances(origins, dirs, np.concatenate([phong_mesh(0.75, 32)[0], ground]))
    else:
        expected = floor_distances(origins, dirs, SCALE)
        point = origins + expected[:, None] * dirs
        expected[(np.abs(point[:, 0]) > 0.97) | (np.abs(point[:, 2]) > 0.97)] = np.inf
    ref = np.isfinite(expected)
    on_mesh = ref.copy()
    if name == "phong":  # the ball's pixels only (the ground is flat either way)
        on_mesh &= (origins + np.where(ref, expected, 0.0)[:, None] * dirs)[:, 1] > 1e-3
    keep = on_mesh & hit & ~scenes.near_edge(ref.reshape(h, w), 1).reshape(-1)
    keep &= facing(origins, dirs, expected, ref, w, h) > 0.5
    error = np.abs(got - expected)[keep]
    return float(np.median(error)), float(np.percentile(error, 99)), int(keep.sum())


def main(argv=None) -> int:
    from rbvk.render.dynamic import RenderOptions
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--estimator", default="direct", help="direct, vpl or bidir (the seed's figure is bidir)")
    ap.add_argument("--error-stride", type=int, default=None,
                    help="every n-th pixel (both axes) in the error (default: width / 80, 80 columns)")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)
    stride = args.error_stride or max(1, args.width // 80)
    base = RenderOptions(args.width, args.height, estimator=args.estimator, temporal=False)  # one frame's cost
    rows = []
    with tempfile.TemporaryDirectory() as tmp, \
            Device(args.device, features=("tessellationShader",)) as device, \
            CommandPool(device, "bench/commands") as commands:
        name = device.record.name
        for scene, (stage, camera) in stages(Path(tmp)).items():
            modes = ("off", "auto")
            results = run(device, commands, stage, [replace(base, camera=camera, tessellation=m) for m in modes],
                          args.frames)
            for mode, (runs, position, centre, w2c, level) in zip(modes, results):
                error = geometric_error(scene, position, centre, w2c, args.width, args.height, stride)
                rows.append((scene, mode, runs, level, error))
    print(f"{name}, {time.strftime('%Y-%m-%d')}, {args.width}x{args.height}, --estimator {args.estimator}, "
          f"{args.frames} frames after 1 warm-up; GPU ms median +- half IQR")
    # the passes tessellation changes, the GI passes summed (on lavapipe a dispatch's
    # timestamp may land in a later interval), compose + tone map, and the frame
    groups = {"gbuffer": lambda r: r["gbuffer"], "direct": lambda r: r["direct"],
              "gi/* (sum)": lambda r: sum(v for k, v in r.items() if k.startswith("gi/")),
              "compose + tonemap": lambda r: r["compose"] + r["tonemap"], "frame": lambda r: sum(r.values())}
    print("| scene | --tessellation | level | triangles drawn | " + " | ".join(groups) + " | G-buffer error on the mesh: "
          "median / 99 % (mm; pixels) |")
    print("|---" * (len(groups) + 5) + "|")
    for scene, mode, runs, (level, drawn), (med, p99, n) in rows:
        cells = []
        for pick in groups.values():
            q1, m, q3 = np.percentile([pick(r) for r in runs], [25, 50, 75])
            cells.append(f"{m:.2f} +- {(q3 - q1) / 2:.2f}")
        label = {"off": "off (flat cage)", "auto": "auto (Phong)" if scene == "phong" else "auto (displaced)"}[mode]
        print(f"| {scene} | {label} | {level if level is not None else '-'} | {drawn} | " + " | ".join(cells)
              + f" | {med * 1e3:.2f} / {p99 * 1e3:.2f} ({n}) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
