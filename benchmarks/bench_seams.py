"""Light-map seams (rbvk.bake.seams): the step they leave and what stitching costs.

1. The wall of tests/bake/test_seams_bake.py (two meshes side by side, bounce light only)
   baked with the CLI's defaults with and without `--stitch-seams`: the step between
   the two charts' lookups just either side of the shared edge (RMS and largest, over
   the mean), the light 10 cm away (unchanged by stitching), the bake's seconds.
2. The cost: `find_seams` and `stitch` of three RGB maps (irradiance, lit, one SH
   coefficient's worth) over the atlases of the bundled and benchmark scenes at their
   default texels, and of a tiled terrain (N x N meshes of a flat grid, every tile edge
   a seam): seams, samples, seconds, peak host memory (tracemalloc).

    python benchmarks/bench_seams.py [--tiles 16] [--skip-bake]
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.append(str(ROOT))  # tests.bake.*; rbvk itself as installed (cli/ and usd_io/ in place)


def wall_rows() -> list[dict]:
    import rbvk
    from tests.bake.test_seams_bake import STAGE, along_the_seam

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        stage = Path(tmp) / "wall.usda"
        stage.write_text(STAGE)
        away = {}
        for stitch in (False, True):
            layer = Path(tmp) / f"stitch{int(stitch)}" / "wall.baked.usda"
            start = time.perf_counter()
            summary = rbvk.bake(stage, layer, stitch_seams=stitch)
            seconds = time.perf_counter() - start
            left, right = along_the_seam(layer, 1e-4)
            mean = 0.5 * (left + right).mean()
            away[stitch] = np.concatenate(along_the_seam(layer, 0.1))
            rows.append(dict(stitch=stitch, seconds=seconds, rms_step=float(np.sqrt(np.mean((right - left) ** 2)) / mean),
                             max_step=float(np.abs(right - left).max() / mean), estimate=summary.error))
        rows[1]["away_change"] = float(np.abs(away[True] / away[False] - 1).max())
    return rows


def terrain(tiles: int, quads: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A 16 m flat grid of (tiles * quads)^2 quads, one mesh per tile."""
    n = tiles * quads
    xs = np.linspace(-8, 8, n + 1)
    tris, groups = [], []
    for i in range(n):
        for j in range(n):
            a, b, c, d = ([xs[i], 0, xs[j]], [xs[i + 1], 0, xs[j]], [xs[i + 1], 0, xs[j + 1]], [xs[i], 0, xs[j + 1]])
            tris += [[a, c, b], [a, d, c]]
            groups += [(i // quads) * tiles + j // quads] * 2
    return np.array(tris, float), np.array(groups)


def cost_row(name: str, triangles: np.ndarray, groups: np.ndarray, texel: float) -> dict:
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.seams import find_seams, stitch
    from rbvk.bake.textures import with_gutter

    atlas = build_atlas(triangles, groups, texel)
    rng = np.random.default_rng(0)
    maps = [with_gutter(np.where(atlas.covered[..., None], 1 + 0.02 * rng.standard_normal(atlas.covered.shape + (3,)),
                                 0.0), atlas.covered) for _ in range(3)]
    tracemalloc.start()
    start = time.perf_counter()
    seams = find_seams(triangles, atlas.uvs, atlas.width, atlas.height)
    found = time.perf_counter() - start
    steps = []
    for image in maps:
        a, b = seams.lookups(image)
        out = stitch(image, seams, atlas.covered)
        a2, b2 = seams.lookups(out)
        steps.append((np.sqrt(np.mean((a - b) ** 2)) if len(a) else 0.0, np.sqrt(np.mean((a2 - b2) ** 2)) if len(a) else 0.0))
    seconds = time.perf_counter() - start
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return dict(scene=name, triangles=len(triangles), atlas=f"{atlas.width}x{atlas.height}", seams=seams.edges,
                samples=seams.samples, find_s=found, total_s=seconds, peak_mib=peak / 2 ** 20,
                step_before=float(np.mean([s[0] for s in steps])), step_after=float(np.mean([s[1] for s in steps])))


def scene_rows(tiles: int) -> list[dict]:
    from rbvk.bake.pipeline import load_scene

    stages = [ROOT / "examples" / "cornell_box.usda"] + sorted((ROOT / "benchmarks" / "scenes").glob("*.usda"))
    rows = []
    for path in stages:
        scene = load_scene(path, None)
        corners = scene.triangles.reshape(-1, 3)
        radius = 0.5 * float(np.linalg.norm(corners.max(axis=0) - corners.min(axis=0)))
        rows.append(cost_row(path.stem, scene.triangles, scene.groups, 2 * radius / 128))
    tris, groups = terrain(tiles)
    rows.append(cost_row(f"terrain {tiles}x{tiles} meshes", tris, groups, 16 / 1024))
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--tiles", type=int, default=16)
    parser.add_argument("--skip-bake", action="store_true")
    args = parser.parse_args(argv)
    if not args.skip_bake:
        print("| stitched | bake s | step RMS / mean | largest step / mean | estimate | 10 cm away: largest change |")
        print("|---|---|---|---|---|---|")
        for r in wall_rows():
            print(f"| {'yes' if r['stitch'] else 'no'} | {r['seconds']:.1f} | {r['rms_step']:.5f} | {r['max_step']:.5f} | "
                  f"{r['estimate']:.4f} | {r.get('away_change', float('nan')):.2e} |")
        print()
    print("| scene | triangles | atlas | seams | samples | find s | find + 3 stitches s | peak MiB | "
          "step RMS before (2 % texel noise) | after |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in scene_rows(args.tiles):
        print(f"| {r['scene']} | {r['triangles']} | {r['atlas']} | {r['seams']} | {r['samples']} | {r['find_s']:.3f} | "
              f"{r['total_s']:.3f} | {r['peak_mib']:.1f} | {r['step_before']:.4f} | {r['step_after']:.5f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
