"""Where denoising a light map helps and where it hurts: bench_accuracy's metric
(rmse/mean against the converged reference) by image region, for earlier runs' images.

Regions of the Cornell box's image (pixel-centre prim ids of the reference): the contact
band (floor and block pixels within ``--band`` pixels of a floor/block boundary: the
blocks' contact shadows, where a denoiser's blur moves light into the shadow), the rest
of the compared image, and all of it; each without the pixels next to another prim
(bench_accuracy's ``no edges``: partial pixel coverage, the same in every run). The mean
ratio in the band shows a blur's bias: a washed-out contact shadow is brighter than the
reference's.

Then the light maps themselves (``textures/*.irradiance.exr`` beside the images) against
the first run's (the best bake, standing in for converged texels: its own error counts
in every row): RMS difference over its mean, split into a low-frequency part (the
difference's box mean over 9x9 covered texels) and the texel-scale rest, which is what a
denoiser can see; and the RMS of what each run changed against the run before it.

Every bench_accuracy run of the Cornell box's default row writes cornell/defaults/, so
copy the folder aside after each (BENCHMARKS.md section 26):

    python benchmarks/bench_accuracy.py --scenes cornell --reuse-references --no-direct \\
        --bake-args --target-error 0.03 --denoise
    cp -r benchmarks/out/accuracy/cornell/defaults benchmarks/out/accuracy/run_t03d
    python benchmarks/bench_denoise_regions.py default=benchmarks/out/accuracy/run_default \\
        "0.03 + denoise=benchmarks/out/accuracy/run_t03d" ...
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_accuracy import compared_mask, load_reference, prim_edges  # noqa: E402
from bench_references import mean_ratio  # noqa: E402
from tests.render.reference_images import rmse_over_mean  # noqa: E402  (bench_accuracy put the root on sys.path)

MAP_BOX = 9  # texels a side of the low-frequency part's box mean
FLOOR, BLOCKS = "/World/Box/Floor", ("/World/Box/TallBlock", "/World/Box/ShortBlock")


def grow(mask: np.ndarray, pixels: int) -> np.ndarray:
    """`mask` grown by `pixels` (a square neighbourhood, one pixel a step)."""
    out = mask.copy()
    for _ in range(pixels):
        p = np.pad(out, 1)
        out = p[1:-1, 1:-1] | p[:-2, 1:-1] | p[2:, 1:-1] | p[1:-1, :-2] | p[1:-1, 2:]
    return out


def regions(scene: str, band: int) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """({name: (H, W) bool}, reference image)."""
    ref = load_reference(scene)
    prim_id, names = ref["prim_id"].astype(np.int64), [str(n) for n in ref["prim_names"]]
    compared = compared_mask(prim_id, ref["emitter"], ref["back"]) & ~prim_edges(prim_id)
    floor = prim_id == names.index(FLOOR)
    blocks = np.isin(prim_id, [names.index(b) for b in BLOCKS])
    boundary = (floor & grow(blocks, 1)) | (blocks & grow(floor, 1))
    contact = compared & (floor | blocks) & grow(boundary, band)
    return {"all": compared, "contact band": contact, "rest": compared & ~contact}, ref["d64_image"]


def irradiance_map(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """(irradiance (H, W, 3), covered (H, W)) of the bake in ``folder``."""
    from rbvk.bake.textures import read_exr

    (path,) = (Path(folder) / "textures").glob("*.irradiance.exr")
    rgba = np.asarray(read_exr(path), np.float64)
    return rgba[..., :3], rgba[..., 3] > 0.5


def map_split(image: np.ndarray, reference: np.ndarray, covered: np.ndarray) -> tuple[float, float, float]:
    """(all, low-frequency, texel-scale) RMS of image - reference over the covered texels,
    relative to the reference's mean; low = the difference's mean over MAP_BOX^2 covered texels."""
    from scipy.ndimage import uniform_filter

    diff = np.where(covered[..., None], image - reference, 0.0)
    weight = uniform_filter(covered.astype(np.float64), MAP_BOX)
    low = uniform_filter(diff, (MAP_BOX, MAP_BOX, 1)) / np.maximum(weight, 1e-12)[..., None]
    mean = reference[covered].mean()
    return tuple(float(np.sqrt(np.mean(x[covered] ** 2)) / mean) for x in (diff, low, diff - low))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", metavar="LABEL=FOLDER", help="A folder holding bench_accuracy's images.npz.")
    ap.add_argument("--scene", default="cornell")
    ap.add_argument("--band", type=int, default=8, help="Pixels either side of a floor/block boundary.")
    args = ap.parse_args(argv)
    masks, reference = regions(args.scene, args.band)
    print("| run | " + " | ".join(f"{name} rmse/mean" for name in masks) + " | contact band mean ratio |")
    print("|---|" + "---:|" * (len(masks) + 1))
    for run in args.runs:
        label, folder = run.split("=", 1)
        with np.load(Path(folder) / "images.npz") as z:
            image = z["rbvk"].astype(np.float64)
        cells = [f"{rmse_over_mean(image, reference, m):.4f}" for m in masks.values()]
        ratio = mean_ratio(image, reference, masks["contact band"])
        print(f"| {label} | " + " | ".join(cells) + f" | {ratio:.4f} |")
    print(f"\npixels: " + ", ".join(f"{name} {int(m.sum())}" for name, m in masks.items()))

    maps = [(run.split("=", 1)[0], *irradiance_map(run.split("=", 1)[1])) for run in args.runs]
    best, covered = maps[0][1], maps[0][2]
    print(f"\n| light map | against {maps[0][0]} | low-frequency ({MAP_BOX}x{MAP_BOX}) | texel-scale | "
          "changed from the row above |")
    print("|---|---:|---:|---:|---:|")
    for k, (label, image, cov) in enumerate(maps[1:], 1):
        if not np.array_equal(cov, covered):
            print(f"| {label} | (another atlas) | | | |")
            continue
        split = map_split(image, best, covered)
        changed = map_split(image, maps[k - 1][1], covered)[0] if k > 1 else float("nan")
        print(f"| {label} | " + " | ".join(f"{v:.4f}" for v in split) + f" | {changed:.4f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
