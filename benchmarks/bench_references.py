"""The Cornell box against converged references: rbvk, Mitsuba 3 and Cycles, time vs error.

One command bakes ``examples/cornell_box.usda`` with rbvk at several budgets, renders each
bake from the stage's camera (``rbvk.render.offline.render_baked``, ``--samples`` a pixel,
box-averaged, so edges are pixel-area integrals as in the reference)
and measures the relative RMS error (RMS of the difference over RMS of the reference,
over the pixels the box covers entirely, RGB) against a converged Mitsuba 3 path tracing
of the same stage (converter: ``references/usd_to_mitsuba.py``). Also measured on the
same machine: Mitsuba's own time-vs-error curve (one render per spp) and the Cycles
light-map bake a Blender user would run (PyPI ``bpy``; Blender's USD importer; baked into
rbvk's ``st1`` atlas, turned into irradiance as pi x the DIFFUSE direct+indirect lighting,
checked on an analytic RectLight first, and rendered through the same ``render_baked``).

Mitsuba and bpy run in their own virtual environments (``--mitsuba-python``,
``--bpy-python``; default ``.venv-mitsuba`` / ``.venv-bpy`` in the checkout):

    python3.11 -m venv .venv-mitsuba && .venv-mitsuba/bin/pip install mitsuba numpy
    python3.11 -m venv .venv-bpy && .venv-bpy/bin/pip install bpy
    python benchmarks/bench_references.py                      # everything
    python benchmarks/bench_references.py --skip-cycles --targets 0.04 0.02
    RBVK_DEVICE=nvidia python benchmarks/bench_references.py --skip-mitsuba --skip-cycles \\
        --reference benchmarks/out/references/cornell_box.128x128.reference.npz

The converged reference is computed once and cached (``--reference``, default under
``benchmarks/out/references/``; 16384 spp took 46 min on 2 shared cores): an ``.npz``
with the image (exposure applied), two independent halves (its own noise, reported as
"ref. noise") and how it was made. Mitsuba runs its ``scalar_rgb`` variant by default
(``llvm_ad_rgb`` aborts with the system's LLVM 15 here; ``--variant`` to choose).
``--reuse`` keeps the raw Mitsuba-curve and Cycles results of an earlier run in
``--out-dir``. Raw results go to ``results.json`` there and every row's image (with the
reference and the pixel mask) to ``images.npz``; the table is printed.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(HERE))


# --------------------------------------------------------------------------- metrics
from tests.render.reference_images import relative_rmse  # noqa: E402  (shared with bench_reference_mode)


def mean_ratio(image: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> float:
    """Mean of the image over the mean of the reference (1 = no overall bias)."""
    return float(image[..., :3][mask].mean() / reference[..., :3][mask].mean())


# --------------------------------------------------------------------------- helpers
def _run(cmd: list[str], what: str) -> None:
    print(f"[{what}] {' '.join(str(c) for c in cmd)}", file=sys.stderr, flush=True)
    proc = subprocess.run([str(c) for c in cmd], stdout=sys.stderr, stderr=sys.stderr)
    if proc.returncode:
        raise SystemExit(f"{what} failed with status {proc.returncode}")


def _cached_run(raw: Path, cmd: list, what: str, reuse: bool) -> None:
    """Run ``cmd`` (which writes ``raw``) unless ``reuse`` and ``raw`` exists; a
    ``raw.inprogress`` marker means another run is writing it: wait for that instead."""
    marker = raw.with_suffix(".inprogress")
    while marker.exists() and not raw.exists():
        time.sleep(10)
    if reuse and raw.exists():
        print(f"[{what}] reusing {raw}", file=sys.stderr)
        return
    marker.touch()
    try:
        _run(cmd, what)
    finally:
        marker.unlink()


def _copy_stage(stage: Path, folder: Path) -> Path:
    """A private copy of the (single-file) stage, so each bake writes its own textures/."""
    folder.mkdir(parents=True, exist_ok=True)
    dst = folder / stage.name
    shutil.copyfile(stage, dst)
    return dst


class Renderer:
    """One Vulkan device for all renders of baked stages."""

    def __init__(self, device: str | None, camera: str, width: int, height: int, samples: int):
        from rbvk.vk.commands import CommandPool
        from rbvk.vk.device import Device

        self.device = Device(device)
        self.commands = CommandPool(self.device, "bench/commands")
        self.args = camera, width, height
        self.samples = samples

    def __call__(self, baked: Path) -> tuple[np.ndarray, float]:
        from rbvk.render.offline import render_baked

        start = time.perf_counter()
        image = render_baked(self.device, self.commands, baked, *self.args, samples=self.samples)
        seconds = time.perf_counter() - start
        return np.asarray(image, np.float64), seconds

    def close(self) -> None:
        self.commands.destroy()
        self.device.destroy()


# --------------------------------------------------------------------------- Mitsuba
def mitsuba_reference(args, desc_path: Path, desc: dict) -> dict:
    """Load the cached reference or compute it (passes of 256 spp, two halves)."""
    path = Path(args.reference)
    if path.exists():
        ref = np.load(path, allow_pickle=False)
        return {k: ref[k] for k in ref.files}
    if args.skip_mitsuba or not Path(args.mitsuba_python).exists():
        raise SystemExit(f"{path}: no reference image; run once with Mitsuba (--mitsuba-python) to make it")
    raw = path.with_suffix(".run.npz")
    passes = max(2, args.reference_spp // 256)
    _cached_run(raw, [args.mitsuba_python, HERE / "references" / "mitsuba_render.py", "render", desc_path, raw,
                      "--variant", args.variant, "--max-depth", args.max_depth, "--spp-per-pass", 256,
                      "--passes", passes, "--seed", 1000], "mitsuba reference", True)
    run = np.load(raw)
    exposure = desc["sensor"]["exposure"]
    out = {"image": run["image"] * exposure, "halves": run["halves"] * exposure,
           "spp": np.array(256 * passes), "seconds": run["seconds"][-1:], "variant": run["variant"],
           "max_depth": run["max_depth"], "stage": np.array(str(args.stage)), "camera": np.array(args.camera)}
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **out)
    return out


def mitsuba_curve(args, desc_path: Path, desc: dict) -> list[dict]:
    raw = Path(args.out_dir) / "mitsuba_curve.npz"
    _cached_run(raw, [args.mitsuba_python, HERE / "references" / "mitsuba_render.py", "curve", desc_path, raw,
                      "--variant", args.variant, "--max-depth", args.max_depth, "--seed", 1, "--spp",
                      *args.mitsuba_spp], "mitsuba curve", args.reuse)
    run = np.load(raw)
    rows = []
    for img, seconds, spp in zip(run["images"], run["seconds"], run["spp"]):
        rows.append(_pending(f"Mitsuba 3 path ({run['variant']})", f"{spp} spp", float(seconds), None,
                             img * desc["sensor"]["exposure"]))
    return rows


# --------------------------------------------------------------------------- Cycles
def rect_irradiance(radiance: float, height: float, x0: float, x1: float, y0: float, y1: float) -> float:
    """Irradiance at a point below a Lambertian rectangle [x0, x1] x [y0, y1] (relative to
    the point, in a plane parallel to the receiver at ``height``): pi L times the sum of
    the signed corner form factors (the closed form for a rectangle with one corner above
    the point)."""
    def corner(a, b):
        x, y = abs(a) / height, abs(b) / height
        f = (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
             + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2 * math.pi)
        return math.copysign(1, a) * math.copysign(1, b) * f
    f = corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0)
    return math.pi * radiance * f


ANALYTIC_STAGE = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{
    def Material "Grey"
    {
        token outputs:surface.connect = </World/Grey/Surface.outputs:surface>
        def Shader "Surface"
        {
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
            float inputs:roughness = 1
            token outputs:surface
        }
    }
    def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-2, 0, 2), (2, 0, 2), (2, 0, -2), (-2, 0, -2)]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Grey>
    }
    def RectLight "Light"
    {
        float inputs:width = 0.5
        float inputs:height = 0.3
        float inputs:intensity = 10
        color3f inputs:color = (1, 0.5, 0.25)
        double3 xformOp:translate = (0.3, 1, -0.2)
        float xformOp:rotateX = -90
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
    }
}
"""


def cycles_analytic_check(args) -> dict:
    """Cycles' baked lighting x pi against the closed-form irradiance of one RectLight
    (radiance 10 x (1, 0.5, 0.25), 0.5 m x 0.3 m, 1 m above a 4 m floor, no other
    geometry, so there is no indirect light): the ratio checks both Blender's USD light
    conversion and the lighting-pass-to-irradiance factor, per channel."""
    folder = Path(args.out_dir) / "cycles_analytic"
    folder.mkdir(parents=True, exist_ok=True)
    stage = folder / "rect_over_floor.usda"
    stage.write_text(ANALYTIC_STAGE)
    n = 64
    raw = folder / "bake.npz"
    _run([args.bpy_python, HERE / "references" / "cycles_bake.py", "--", stage, raw, "--uv", "st", "--width", n,
          "--height", n, "--samples", 1024, "--bounces", 4], "cycles analytic check")
    lighting = np.load(raw)["images"][0][..., :3]
    # texel (row, col) centre: s = (col + .5) / n, t = 1 - (row + .5) / n (rows top-down);
    # floor point x = -2 + 4 s, z = 2 - 4 t; the light is centred at (0.3, -0.2)
    worst, checks = 0.0, []
    for row, col in ((n // 2, n // 2), (n // 2 - 10, n // 2 + 12), (10, 50)):
        s, t = (col + 0.5) / n, 1 - (row + 0.5) / n
        x, z = -2 + 4 * s, 2 - 4 * t
        e = rect_irradiance(10.0, 1.0, 0.3 - 0.25 - x, 0.3 + 0.25 - x, -0.2 - 0.15 - z, -0.2 + 0.15 - z)
        ratio = (math.pi * lighting[row, col]) / (e * np.array([1.0, 0.5, 0.25]))
        checks.append({"texel": [row, col], "analytic_E": e, "ratio_rgb": ratio.tolist()})
        worst = max(worst, float(np.abs(ratio - 1).max()))
    return {"checks": checks, "worst_relative_deviation": worst, "samples": 1024}


def cycles_rows(args, baked: Path, atlas: tuple[int, int], render) -> list[dict]:
    from rbvk.bake.textures import read_exr, write_exr

    width, height = atlas
    raw = Path(args.out_dir) / "cycles_bake.npz"
    _cached_run(raw, [args.bpy_python, HERE / "references" / "cycles_bake.py", "--", live_materials(baked), raw, "--uv", "st1",
                      "--width", width, "--height", height, "--bounces", args.cycles_bounces, "--samples",
                      *args.cycles_samples, "--sky", json.dumps(usdlux_sky(baked))], "cycles bake", args.reuse)
    run = np.load(raw)
    baked = baked.resolve()
    texture = Path(read_baked_texture(baked)).resolve()
    alpha = read_exr(texture)[..., 3:4]
    rows = []
    for lighting, seconds, samples in zip(run["images"], run["seconds"], run["samples"]):
        folder = Path(args.out_dir) / f"cycles_{samples}"
        if folder.exists():
            shutil.rmtree(folder)
        shutil.copytree(baked.parent, folder, ignore=shutil.ignore_patterns("*.lit.exr"))
        irradiance = math.pi * lighting[..., :3]  # DIFFUSE lighting pass = E / pi (checked above)
        write_exr(folder / texture.relative_to(baked.parent), np.concatenate([irradiance, alpha], axis=2),
                  {"rbvk:quantity": f"irradiance baked by Cycles {run['blender']} ({samples} samples)"})
        img, render_s = render(folder / baked.name)
        rows.append(_pending(f"Cycles bake (Blender {run['blender']})",
                             f"{samples} samples, {int(run['bounces'])} bounces", float(seconds), render_s, img))
    return rows


def usdlux_sky(stage: Path) -> dict:
    """What UsdLux says the stage's DistantLights (irradiance, by prim name, as Blender's
    importer names the suns) and constant DomeLight (radiance) give, for cycles_bake.py to
    set instead of the importer's conversion; a textured dome is refused."""
    from rbvk.usd_io.lights import distant_irradiance, load_lights

    sky = {"suns": {}, "dome": None}
    for light in load_lights(stage):
        if light.kind == "distant":
            irradiance = distant_irradiance(light)
            sky["suns"][light.path.rsplit("/", 1)[-1]] = [float(c) for c in irradiance]
        elif light.kind == "dome":
            if light.texture_file:
                raise NotImplementedError(f"{stage}: {light.path}: a textured DomeLight is not set up for Cycles")
            sky["dome"] = [float(c) for c in light.radiance * light.diffuse]
    return sky


def live_materials(baked: Path) -> Path:
    """A layer over `baked` that selects the `live` variant of every `lighting` variant
    set (rbvk.usd_io.lightmap_binding): the stage's own materials with the bake's st1 UVs,
    what a Blender user bakes. Blender's importer takes the default selection, `baked`,
    whose emit-only light-map material has a black diffuse colour: Cycles then drops the
    diffuse closure and bakes 0 everywhere. The layer repeats the stage metadata, which USD
    reads from the root layer only: without ``metersPerUnit`` the importer takes USD's
    fallback of 0.01 and shrinks the scene 100x, but not a point light's radius (Blender
    scales no point light), which then swallows the room (spherewall 500x bright)."""
    from pxr import Sdf, Usd

    from rbvk.usd_io.lightmap_binding import LIVE, VARIANT_SET

    baked = Path(baked).resolve()
    out = baked.with_name(baked.name.split(".")[0] + ".cycles_input.usda")
    layer = Sdf.Layer.CreateAnonymous("cycles_input.usda")
    layer.subLayerPaths.append(baked.name)
    source = Sdf.Layer.FindOrOpen(str(baked))  # kept: its pseudo-root lives as long as it does
    for key in ("metersPerUnit", "upAxis", "defaultPrim", "startTimeCode", "endTimeCode", "timeCodesPerSecond",
                "framesPerSecond"):
        if key in source.pseudoRoot.ListInfoKeys():
            layer.pseudoRoot.SetInfo(key, source.pseudoRoot.GetInfo(key))
    stage = Usd.Stage.Open(str(baked))
    for prim in stage.Traverse():
        if prim.GetVariantSets().HasVariantSet(VARIANT_SET):
            spec = Sdf.CreatePrimInLayer(layer, prim.GetPath())
            spec.specifier = Sdf.SpecifierOver
            spec.variantSelections[VARIANT_SET] = LIVE
    layer.Export(str(out))
    return out


def read_baked_texture(baked: Path) -> str:
    """The one irradiance atlas (``rbvk:lightmap:file``) of a baked layer."""
    from pxr import Usd

    stage = Usd.Stage.Open(str(baked))
    files = {p.GetAttribute("rbvk:lightmap:file").Get().resolvedPath for p in stage.Traverse()
             if p.HasAttribute("rbvk:lightmap:file")}
    if len(files) != 1 or not next(iter(files)):
        raise SystemExit(f"{baked}: expected one resolvable rbvk:lightmap:file, found {files}")
    return next(iter(files))


# --------------------------------------------------------------------------- rows
IMAGES: dict[str, np.ndarray] = {}  # every row's camera image, saved beside results.json


def _pending(method, budget, seconds, render_s, image, **extra) -> dict:
    """A measured row whose error is computed once the reference is there."""
    IMAGES[f"{method} | {budget}"] = np.asarray(image[..., :3], np.float32)
    return {"method": method, "budget": budget, "seconds": seconds, "render_seconds": render_s, "image": image,
            **extra}


def _score(row: dict, reference, mask, noise) -> dict:
    image = row.pop("image")
    e = relative_rmse(image, reference, mask)
    return {**row, "relative_rmse": e, "rmse_minus_ref_noise": math.sqrt(max(e * e - noise * noise, 0.0)),
            "mean_ratio": mean_ratio(image, reference, mask)}


def rbvk_rows(args, render) -> tuple[list[dict], Path, tuple[int, int]]:
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    budgets = [("target", t) for t in args.targets] + [("directions", n) for n in args.directions_list]
    results, first = [], None
    for kind, value in budgets:
        folder = Path(args.out_dir) / f"rbvk_{kind}_{value}"
        stage = _copy_stage(Path(args.stage), folder)
        options = BakeOptions(output=folder / (stage.stem + ".baked.usda"), bounces=args.bounces,
                              device=args.device, target_error=value if kind == "target" else 1e-9,
                              directions=int(value) if kind == "directions" else args.directions)
        s = bake_stage(stage, options)
        img, render_s = render(s.output)
        if first is None:
            first = (s.output, s.atlas)
        budget = (f"--target-error {value}" if kind == "target" else f"--directions {value}")
        results.append(_pending("rbvk bake", budget, s.seconds, render_s, img, bounces=s.bounces,
                                directions=s.directions, estimated_error=s.error, atlas=list(s.atlas),
                                texels=s.texels, bundle_res=s.bundle_res, coverage=img[..., 3]))
        print(f"rbvk {budget}: {s.seconds:.1f} s, {s.bounces} bounces, {s.directions} directions", file=sys.stderr)
    return results, first[0], first[1]


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from references.usd_to_mitsuba import describe_stage

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", default=str(ROOT / "examples" / "cornell_box.usda"))
    ap.add_argument("--camera", default="/Camera")
    ap.add_argument("--width", type=int, default=128)
    ap.add_argument("--height", type=int, default=128)
    ap.add_argument("--samples", type=int, default=16,
                    help="rbvk render samples a pixel (rbvk render --samples: a grid, box filter).")
    ap.add_argument("--targets", type=float, nargs="*", default=[0.08, 0.04, 0.02], help="rbvk --target-error values.")
    ap.add_argument("--directions-list", type=int, nargs="*", default=[],
                    help="rbvk bakes at exactly these --directions (no error target).")
    ap.add_argument("--directions", type=int, default=4096, help="rbvk's most directions a bounce (target rows).")
    ap.add_argument("--bounces", type=int, default=None, help="rbvk --bounces (default: until < 1 %% energy).")
    ap.add_argument("--device", default=None, help="rbvk's Vulkan device (index or name; or RBVK_DEVICE).")
    ap.add_argument("--out-dir", default=str(HERE / "out" / "references"))
    ap.add_argument("--reference", default=None, help="Converged reference .npz (made once and cached).")
    ap.add_argument("--reference-spp", type=int, default=16384)
    ap.add_argument("--max-depth", type=int, default=64, help="Mitsuba path depth (converged: albedo <= 0.725).")
    ap.add_argument("--variant", default="scalar_rgb")
    ap.add_argument("--mitsuba-python", default=str(ROOT / ".venv-mitsuba" / "bin" / "python"))
    ap.add_argument("--mitsuba-spp", type=int, nargs="+", default=[4, 16, 64, 256, 1024])
    ap.add_argument("--skip-mitsuba", action="store_true", help="No Mitsuba runs (the reference must exist).")
    ap.add_argument("--bpy-python", default=str(ROOT / ".venv-bpy" / "bin" / "python"))
    ap.add_argument("--cycles-samples", type=int, nargs="+", default=[16, 64, 256, 1024])
    ap.add_argument("--cycles-bounces", type=int, default=64)
    ap.add_argument("--skip-cycles", action="store_true")
    ap.add_argument("--reuse", action="store_true",
                    help="Reuse the raw Mitsuba-curve and Cycles results in --out-dir when present.")
    args = ap.parse_args(argv)
    out_dir = Path(args.out_dir).resolve()
    args.out_dir = str(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stage_name = Path(args.stage).stem
    args.reference = args.reference or str(out_dir / f"{stage_name}.{args.width}x{args.height}.reference.npz")

    desc = describe_stage(args.stage, args.camera, args.width, args.height)
    desc_path = out_dir / f"{stage_name}.{args.width}x{args.height}.mitsuba.json"
    desc_path.write_text(json.dumps(desc))
    if args.skip_mitsuba and not Path(args.reference).exists():
        raise SystemExit(f"{args.reference}: no reference image (copy it here, or run once with Mitsuba)")
    if not args.skip_cycles and not Path(args.bpy_python).exists():
        raise SystemExit(f"--bpy-python {args.bpy_python}: not found (or pass --skip-cycles)")

    render = Renderer(args.device, args.camera, args.width, args.height, args.samples)
    pending, extra = [], {}
    try:
        pending, baked, atlas = rbvk_rows(args, render)
        device = render.device.record.name
        if not args.skip_mitsuba:
            pending += mitsuba_curve(args, desc_path, desc)
        if not args.skip_cycles:
            extra["cycles_analytic_check"] = cycles_analytic_check(args)
            pending += cycles_rows(args, baked, atlas, render)
    finally:
        render.close()

    ref = mitsuba_reference(args, desc_path, desc)  # last: it may still be rendering elsewhere
    reference = np.asarray(ref["image"], np.float64)[..., :3]
    if reference.shape[:2] != (args.height, args.width):
        raise SystemExit(f"{args.reference}: image is {reference.shape[1]}x{reference.shape[0]}, "
                         f"not {args.width}x{args.height}")
    # the pixels the box covers entirely (every sample of the first rbvk render hit a surface)
    mask = pending[0].pop("coverage") >= 1.0 - 1e-6
    for row in pending:
        row.pop("coverage", None)
    halves = np.asarray(ref["halves"], np.float64)[..., :3]
    noise = relative_rmse(halves[0], halves[1], mask) / 2  # of the mean of both halves
    rows = [_score(row, reference, mask, noise) for row in pending]

    cpu = "" if args.skip_mitsuba and args.skip_cycles else (
        f", {platform.processor() or platform.machine()} with {os.cpu_count()} CPUs (Mitsuba, Cycles)")
    header = (f"{device} (rbvk){cpu}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: "
              f"{Path(args.stage).name} {args.width}x{args.height}, {int(mask.sum())} pixels compared, reference "
              f"{int(ref['spp'])} spp Mitsuba {ref['variant']} max_depth {int(ref['max_depth'])} "
              f"(its own relative noise {noise:.4f})")
    print("\n" + header + "\n")
    print("| method | budget | time s | render s | rel. RMSE | minus ref. noise | mean / ref |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        rs = f"{r['render_seconds']:.2f}" if r["render_seconds"] is not None else "-"
        print(f"| {r['method']} | {r['budget']} | {r['seconds']:.1f} | {rs} | {r['relative_rmse']:.4f} | "
              f"{r['rmse_minus_ref_noise']:.4f} | {r['mean_ratio']:.4f} |")
    if "cycles_analytic_check" in extra:
        c = extra["cycles_analytic_check"]
        print(f"\nCycles analytic check (pi x DIFFUSE lighting vs closed-form RectLight irradiance): worst relative "
              f"deviation {c['worst_relative_deviation']:.4f} over {len(c['checks'])} texels x RGB")
    result = {"header": header, "device": device, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": sys.argv,
              "reference": str(args.reference), "reference_noise": noise, "pixels": int(mask.sum()),
              "rows": rows, **extra}
    (out_dir / "results.json").write_text(json.dumps(result, indent=1, default=str))
    np.savez_compressed(out_dir / "images.npz", reference=reference.astype(np.float32), mask=mask,
                        names=np.array(list(IMAGES)), images=np.stack(list(IMAGES.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
