"""Cost of textured opacity: the same leaf-card scene baked with opaque cards, with a
constant opacity (stochastic transparency, the mean a texture used to be baked as), with
a cutout opacity texture (alpha checkerboard, opacityThreshold 0.5) and with a partial
one (stripes of 0.2 .. 0.8, no threshold).

The scene: a 6 x 6 m floor under 16 cards (0.8 m, 1 m up, each its own mesh and
material), a sun 30 degrees off the vertical and a uniform dome, one bounce. Every row
is the whole pipeline (`bake_stage`, as `rbvk bake`) with the same directions and seed.
Reported (the fastest of `--repeat` runs, the machine being shared): wall time, the
host time of the per-texel presence (footprint sampling of the opacity texture), the
bundles traced (the sun's run until their own two-halves estimate is below half the
target, so a noisier shadow costs more of them), GPU milliseconds of the bundle
raster's append per bundle (where the opacity is decided) and of all passes, the
bake's estimated relative RMS error (two independent halves) and the texel count.

    python benchmarks/bench_textured_opacity.py --directions 256 --repeat 3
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

SUN_AND_DOME = '''def DistantLight "Sun"
{
    float inputs:intensity = 3
    float inputs:angle = 0.53
    float3 xformOp:rotateXYZ = (-90, 0, 30)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
def DomeLight "Sky"
{
    float inputs:intensity = 0.5
}
'''
VARIANTS = ("opaque", "constant 7/16", "cutout texture", "partial texture")


def write_scene(folder: Path, variant: str) -> Path:
    from tests.materials.opacity_scenes import card_mesh, checker_alpha, rgba_alpha
    from tests.materials.scenes import plain_mesh, stage, write_image

    write_image(folder / "leaf.exr", rgba_alpha(checker_alpha()))
    write_image(folder / "stripes.exr", np.repeat([0.2, 0.4, 0.6, 0.8], 4)[None, :, None].repeat(4, axis=0))
    floor = plain_mesh("Floor", [(-3, 0, -3), (-3, 0, 3), (3, 0, 3), (3, 0, -3)])
    cards = []
    for i in range(16):
        cx, cz = -2.25 + 1.5 * (i % 4), -2.25 + 1.5 * (i // 4)
        pts = [(cx - 0.4, 1, cz - 0.4), (cx - 0.4, 1, cz + 0.4), (cx + 0.4, 1, cz + 0.4), (cx + 0.4, 1, cz - 0.4)]
        if variant == "opaque":
            cards.append(plain_mesh(f"Card{i}", pts, "            float inputs:roughness = 0.5\n"))
        elif variant.startswith("constant"):
            cards.append(plain_mesh(f"Card{i}", pts, "            float inputs:opacity = 0.4375\n"))
        elif variant.startswith("cutout"):
            cards.append(card_mesh(f"Card{i}", "leaf.exr", "a", "            float inputs:opacityThreshold = 0.5\n",
                                   points=pts))
        else:
            cards.append(card_mesh(f"Card{i}", "stripes.exr", "r", points=pts))
    name = variant.split()[0]
    return stage(folder / f"{name}.usda", floor, *cards, SUN_AND_DOME)


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from rbvk.bake import opacity, pipeline
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--directions", type=int, default=256)
    ap.add_argument("--bounces", type=int, default=1)
    ap.add_argument("--texel-size", type=float, default=0.05)
    ap.add_argument("--device", default=None)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    captured = {}
    real_write, real_presence = pipeline.write_outputs, opacity.texel_presence

    def write_outputs(scene, parts, *rest, **kw):
        captured["gpu_ms"] = dict(parts[0].result.gpu_ms)
        return real_write(scene, parts, *rest, **kw)

    def texel_presence(*a, **kw):
        start = time.perf_counter()
        out = real_presence(*a, **kw)
        captured["presence_s"] = captured.get("presence_s", 0.0) + time.perf_counter() - start
        return out

    from rbvk.bundle.tracer import RayBundleTracer

    real_batch = RayBundleTracer.trace_batch

    def trace_batch(self, directions, *a, **kw):
        captured["bundles"] = captured.get("bundles", 0) + len(directions)
        return real_batch(self, directions, *a, **kw)

    pipeline.write_outputs, opacity.texel_presence = write_outputs, texel_presence
    RayBundleTracer.trace_batch = trace_batch
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for variant in VARIANTS:
            runs = []
            for _ in range(args.repeat):
                captured.clear()
                src = write_scene(Path(tmp), variant)
                options = BakeOptions(output=Path(tmp) / f"{src.stem}.baked.usda", directions=args.directions,
                                      bounces=args.bounces, texel_size=args.texel_size, target_error=None,
                                      device=args.device)
                summary = bake_stage(src, options)
                gpu = captured["gpu_ms"]
                bundles = captured["bundles"]
                runs.append((variant, summary.seconds, captured.get("presence_s", 0.0), bundles,
                             gpu.get("raster_append", 0.0) / bundles, sum(gpu.values()), summary.error,
                             summary.texels, summary.device))
                print(f"{variant}: {summary.seconds:.2f} s, {bundles} bundles, error {summary.error:.4f}, "
                      f"gpu {gpu}", file=sys.stderr)
            rows.append(min(runs, key=lambda r: r[1]))
    print(f"device: {rows[0][-1]}; {args.directions} directions, {args.bounces} bounce(s), "
          f"{args.texel_size} m texels; date {time.strftime('%Y-%m-%d')}")
    print("| cards | bake s | texel presence s (host) | bundles | append GPU ms / bundle | all passes GPU ms "
          "| est. rel. RMS error | texels |")
    print("|---|---|---|---|---|---|---|---|")
    for variant, secs, pres, bundles, append, total, err, texels, _ in rows:
        print(f"| {variant} | {secs:.2f} | {pres:.2f} | {bundles} | {append:.2f} | {total:.0f} | {err:.4f} "
              f"| {texels} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
