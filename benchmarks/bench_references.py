"""The Cornell box against converged references: rbvk, Mitsuba 3 and Cycles, time vs error.

One command bakes ``examples/cornell_box.usda`` with rbvk at several budgets, renders each
bake from the stage's camera (``rbvk.render.offline.render_baked``, ``--samples`` a pixel,
box-averaged, so edges are pixel-area integrals as in the reference)
and measures the relative RMS error (RMS of the difference over RMS of the reference,
over the pixels the box covers entirely, RGB) against a converged Mitsuba 3 path tracing
of the same stage (converter: ``references/usd_to_mitsuba.py``). Also measured on the
same machine: Mitsuba's own time-vs-error curve (one render per spp) and the Cycles
light-map bake a Blender user would run (PyPI ``bpy``; Blender's USD importer; baked into
rbvk's ``st1`` atlas, its lights set from rbvk's UsdLux loader in Cycles' measured units
(``blender_lights``), turned into irradiance as pi x the DIFFUSE direct+indirect lighting,
checked on one light of each kind over a floor against closed forms first, and rendered
through the same ``render_baked``).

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
def rect_irradiance(radiance, height: float, x0, x1, y0, y1):
    """Irradiance at a point below a Lambertian rectangle [x0, x1] x [y0, y1] (relative to
    the point, in a plane parallel to the receiver at ``height``; arrays broadcast): pi L
    times the sum of the signed corner form factors (the closed form for a rectangle with
    one corner above the point)."""
    def corner(a, b):
        x, y = np.abs(a) / height, np.abs(b) / height
        f = (x / np.sqrt(1 + x * x) * np.arctan(y / np.sqrt(1 + x * x))
             + y / np.sqrt(1 + y * y) * np.arctan(x / np.sqrt(1 + y * y))) / (2 * math.pi)
        return np.sign(a) * np.sign(b) * f
    f = corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0)
    return math.pi * radiance * f


def disk_irradiance(radiance, radius: float, height: float, rho):
    """Irradiance from a Lambertian disk parallel to the receiver, ``height`` above it, at
    the horizontal distance ``rho`` from below its centre (the closed form of the parallel
    disk's form factor)."""
    h2, r2, p2 = height * height, radius * radius, np.asarray(rho) ** 2
    return math.pi * radiance / 2 * (1 - (h2 + p2 - r2) / np.sqrt((h2 + p2 + r2) ** 2 - 4 * r2 * p2))


def ellipse_irradiance(radiance, a: float, b: float, height: float, dx, dz, n: int = 48):
    """The same for an ellipse of semi-axes ``a`` (along x) and ``b`` (along z) centred
    (dx, dz) from the point: midpoint quadrature in the ellipse's polar coordinates
    (x = a rho cos phi, z = b rho sin phi, dA = a b rho drho dphi), n x 2n nodes."""
    rho = (np.arange(n) + 0.5) / n
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * math.pi
    rho, phi = (v.reshape(-1) for v in np.meshgrid(rho, phi))
    x = dx[..., None] + a * rho * np.cos(phi)
    z = dz[..., None] + b * rho * np.sin(phi)
    d2 = x * x + z * z + height * height
    weight = a * b * rho * (1.0 / n) * (2 * math.pi / (2 * n))
    return radiance * (height * height / (d2 * d2) * weight).sum(-1)


def _blackbody(kelvin: float) -> np.ndarray:
    """UsdLux's colour of ``kelvin``, 6500 K white (the spec's normalisation)."""
    from pxr import UsdLux

    return np.array(UsdLux.BlackbodyTemperatureAsRgb(kelvin)) / np.array(UsdLux.BlackbodyTemperatureAsRgb(6500.0))


def _floor_stage(half: float, light: str) -> str:
    """A grey floor 2 half wide at y = 0 (Y up, metres, UV ``st`` over it) and ``light``."""
    return f"""#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def Xform "World"
{{
    def Material "Grey"
    {{
        token outputs:surface.connect = </World/Grey/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
            color3f inputs:diffuseColor = (0.5, 0.5, 0.5)
            float inputs:roughness = 1
            token outputs:surface
        }}
    }}
    def Mesh "Floor" (prepend apiSchemas = ["MaterialBindingAPI"])
    {{
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-{half}, 0, {half}), ({half}, 0, {half}), ({half}, 0, -{half}), (-{half}, 0, -{half})]
        texCoord2f[] primvars:st = [(0, 0), (1, 0), (1, 1), (0, 1)] (interpolation = "vertex")
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Grey>
    }}
{light}
}}
"""


def _light(kind: str, *lines: str, ops=(), name: str = "Light") -> str:
    """A light prim ``name`` of ``kind`` with the attributes ``lines`` and the xformOps ``ops``
    ((name, type, value), in order; a name may end in ".timeSamples")."""
    order = ", ".join(f'"xformOp:{op.split(".")[0]}"' for op, _, _ in ops)
    body = [*lines, *(f"{type_} xformOp:{op} = {value}" for op, type_, value in ops),
            f"uniform token[] xformOpOrder = [{order}]"]
    return f'    def {kind} "{name}"\n    {{\n' + "".join(f"        {line}\n" for line in body) + "    }"


def _down(x: float, y: float, z: float, scale: str | None = None) -> list:
    """xformOps putting a light at (x, y, z), its -Z pointing down, scaled in its own frame."""
    ops = [("translate", "double3", f"({x}, {y}, {z})"), ("rotateX", "float", -90)]
    return ops + ([("scale", "float3", f"({scale})")] if scale else [])


def _sphere_at(cx, h, cz, radius, radiance):
    """Closed form of a uniform sphere fully above the floor: pi L (R/d)^2 cos alpha."""
    def e(x, z):
        d2 = (x - cx) ** 2 + h * h + (z - cz) ** 2
        return (math.pi * radius * radius * h / d2 ** 1.5)[..., None] * radiance
    return e


def _uniform(irradiance):
    return lambda x, z: np.ones(x.shape + (1,)) * np.asarray(irradiance)


_DOME = _light("DomeLight", "float inputs:intensity = 0.25", "float inputs:exposure = 1",
               "color3f inputs:color = (0.6, 0.75, 1)", name="Sky")
# (name, light kind, floor half width, light prims, frame, irradiance(x, z) -> (..., 3))
ANALYTIC_CASES = [
    ("rect", "rect", 2.0, _light("RectLight", "float inputs:width = 0.5", "float inputs:height = 0.3",
                                 "float inputs:intensity = 10", "color3f inputs:color = (1, 0.5, 0.25)",
                                 ops=_down(0.3, 1.0, -0.2)), None,
     lambda x, z: rect_irradiance(10.0, 1.0, 0.05 - x, 0.55 - x, -0.35 - z, -0.05 - z)[..., None]
     * np.array([1.0, 0.5, 0.25])),
    # scale (2, 1.5, 1) in the light's frame; normalized, so L = 4 x 2^1 / (1.0 x 0.45)
    ("rect, scaled, normalized, exposure", "rect", 2.0,
     _light("RectLight", "float inputs:width = 0.5", "float inputs:height = 0.3", "float inputs:intensity = 4",
            "float inputs:exposure = 1", "bool inputs:normalize = 1", "color3f inputs:color = (0.5, 1, 0.75)",
            ops=_down(-0.4, 0.8, 0.3, "2, 1.5, 1")), None,
     lambda x, z: rect_irradiance(8.0 / 0.45, 0.8, -0.9 - x, 0.1 - x, 0.075 - z, 0.525 - z)[..., None]
     * np.array([0.5, 1.0, 0.75])),
    ("disk, 4000 K", "disk", 2.0,
     _light("DiskLight", "float inputs:radius = 0.3", "float inputs:intensity = 6",
            "bool inputs:enableColorTemperature = 1", "float inputs:colorTemperature = 4000", ops=_down(0.2, 0.9, 0.1)),
     None, lambda x, z: disk_irradiance(6.0, 0.3, 0.9, np.hypot(x - 0.2, z - 0.1))[..., None] * _blackbody(4000.0)),
    # scale (1.6, 0.8, 1): an ellipse of semi-axes 0.4 (x) and 0.2 (z)
    ("disk, scaled to an ellipse", "disk", 2.0,
     _light("DiskLight", "float inputs:radius = 0.25", "float inputs:intensity = 5",
            ops=_down(0, 0.7, 0, "1.6, 0.8, 1")), None,
     lambda x, z: ellipse_irradiance(5.0, 0.4, 0.2, 0.7, -x, -z)[..., None] * np.ones(3)),
    ("sphere, normalized", "sphere", 2.0,
     _light("SphereLight", "float inputs:radius = 0.2", "float inputs:intensity = 20", "bool inputs:normalize = 1",
            ops=_down(-0.3, 0.9, 0.2)), None,
     _sphere_at(-0.3, 0.9, 0.2, 0.2, 20.0 / (4 * math.pi * 0.04) * np.ones(3))),
    # spherewall's bulb: 3 cm, 12 cm above a floor 1 m wide (texels of 1.6 cm)
    ("sphere, near", "sphere", 0.5,
     _light("SphereLight", "float inputs:radius = 0.03", "float inputs:intensity = 3000",
            "color3f inputs:color = (1, 0.9, 0.75)", ops=_down(0.1, 0.12, -0.05)), None,
     _sphere_at(0.1, 0.12, -0.05, 0.03, 3000.0 * np.array([1.0, 0.9, 0.75]))),
    # treatAsPoint: a point of intensity pi r^2 L
    ("sphere, treatAsPoint", "sphere", 2.0,
     _light("SphereLight", "float inputs:radius = 0.1", "float inputs:intensity = 50", "bool treatAsPoint = 1",
            ops=_down(0, 0.7, 0)), None, _sphere_at(0.0, 0.7, 0.0, 0.1, 50.0 * np.ones(3))),
    # luxtest's way: every parameter and the transform time-sampled; baked at frame 1, whose
    # values are those of "sphere, normalized"
    ("sphere, time-sampled (frame 1)", "sphere", 2.0,
     _light("SphereLight", "float inputs:radius.timeSamples = {0: 0.5, 1: 0.2}",
            "float inputs:intensity.timeSamples = {0: 100, 1: 20}", "bool inputs:normalize.timeSamples = {0: 0, 1: 1}",
            ops=[("translate.timeSamples", "double3", "{0: (0, 3, 0), 1: (-0.3, 0.9, 0.2)}")]),
     1.0, _sphere_at(-0.3, 0.9, 0.2, 0.2, 20.0 / (4 * math.pi * 0.04) * np.ones(3))),
    # normalized: intensity 3 is the illuminance facing it; tilted 30 degrees from straight down
    ("distant, normalized, 30 degrees", "distant", 2.0,
     _light("DistantLight", "float inputs:intensity = 3", "bool inputs:normalize = 1",
            "color3f inputs:color = (1, 0.95, 0.85)", ops=[("rotateX", "float", -60)]), None,
     _uniform(3.0 * math.cos(math.radians(30)) * np.array([1.0, 0.95, 0.85]))),
    ("dome, constant", "dome", 2.0, _DOME, None, _uniform(math.pi * 0.5 * np.array([0.6, 0.75, 1.0]))),
    # a light is no surface: the dome reaches the floor through a RectLight between them (a
    # Cycles light with MIS ends the rays that hit its front: 17-19 % dark here)
    ("rect under the dome", "rect", 2.0,
     _DOME + "\n" + _light("RectLight", "float inputs:width = 2", "float inputs:height = 2",
                           "float inputs:intensity = 0.5", ops=_down(0, 0.5, 0), name="Panel"), None,
     lambda x, z: math.pi * 0.5 * np.array([0.6, 0.75, 1.0])
     + rect_irradiance(0.5, 0.5, -1 - x, 1 - x, -1 - z, 1 - z)[..., None]),
]
ANALYTIC_TOLERANCE = 0.02  # of the mean and of the worst block of 8 x 8 texels


def cycles_analytic_check(args, samples: int = 512, n: int = 64, sub: int = 4) -> dict:
    """Cycles' baked lighting x pi against the irradiance of each light conversion
    ``blender_lights`` makes (ANALYTIC_CASES: closed forms from the stage's own numbers,
    by the spec's formulas, not rbvk's loader; one light over a floor, nothing else, so
    there is no indirect light): the mean ratio over the floor and the worst of its blocks
    of 8 x 8 texels, per channel, over the texels that get at least 5 % of the peak (the
    analytic value averaged over ``sub`` x ``sub`` points of each texel, as the bake
    averages it). This checks Blender's units as measured, the conversion (sizes, scales,
    colours, the frame of a time-sampled light) and the lighting-pass-to-irradiance factor.
    Returns the cases and "kinds": {light kind: passed} (within ANALYTIC_TOLERANCE)."""
    folder = Path(args.out_dir) / "cycles_analytic"
    folder.mkdir(parents=True, exist_ok=True)
    checks = []
    for i, (name, kind, half, prim, frame, exact) in enumerate(ANALYTIC_CASES):
        stage = folder / f"case{i}.usda"
        stage.write_text(_floor_stage(half, prim))
        raw, spec = folder / f"case{i}.npz", folder / f"case{i}.lights.json"
        conversion = blender_lights(stage, frame)
        spec.write_text(json.dumps(conversion))
        _run([args.bpy_python, HERE / "references" / "cycles_bake.py", "--", stage, raw, "--uv", "st", "--width", n,
              "--height", n, "--samples", samples, "--bounces", 4, "--lights", spec], f"cycles analytic check: {name}")
        baked = math.pi * np.load(raw)["images"][0][..., :3]
        # texel (row, col), rows top-down: s = (col + .5) / n, t = 1 - (row + .5) / n; floor
        # point x = half (2 s - 1), z = half (1 - 2 t) (st (0, 0) at (-half, +half))
        u = (np.arange(n * sub) + 0.5) / (n * sub)
        x = half * (2 * u - 1)[None, :]
        z = half * (1 - 2 * (1 - u))[:, None]
        e = exact(*np.broadcast_arrays(x, z)).reshape(n, sub, n, sub, 3).mean((1, 3))
        lit = (e >= 0.05 * e.max(axis=(0, 1))).all(-1)
        mean = baked[lit].sum(0) / e[lit].sum(0)
        tiles = [(slice(r, r + 8), slice(c, c + 8)) for r in range(0, n, 8) for c in range(0, n, 8)]
        blocks = [baked[t].reshape(-1, 3).sum(0) / e[t].reshape(-1, 3).sum(0) for t in tiles if lit[t].all()]
        worst = float(np.abs(np.array(blocks) - 1).max())
        checks.append({"case": name, "kind": kind, "frame": frame, "mean_ratio_rgb": mean.tolist(),
                       "worst_block_deviation": worst, "texels": int(lit.sum()), "blocks": len(blocks),
                       "unsupported": conversion["unsupported"],
                       "passed": bool(worst < ANALYTIC_TOLERANCE and np.abs(mean - 1).max() < ANALYTIC_TOLERANCE
                                      and not conversion["unsupported"])})
        print(f"[cycles analytic check] {name}: mean ratio {np.round(mean, 4).tolist()}, worst 8x8 block "
              f"{worst:.4f} over {len(blocks)} blocks", file=sys.stderr)
    kinds = {}
    for c in checks:
        kinds[c["kind"]] = kinds.get(c["kind"], True) and c["passed"]
    return {"checks": checks, "kinds": kinds, "samples": samples, "tolerance": ANALYTIC_TOLERANCE,
            "worst_relative_deviation": max(max(abs(m - 1) for m in c["mean_ratio_rgb"]) for c in checks),
            "worst_block_deviation": max(c["worst_block_deviation"] for c in checks)}


def cycles_rows(args, baked: Path, atlas: tuple[int, int], render, check: dict | None = None) -> list[dict]:
    """The Cycles bake of ``baked`` (its live materials, rbvk's st1 atlas) at each
    ``args.cycles_samples``, its lights set by ``blender_lights`` at ``args.frame`` (the frame
    rbvk baked; None for the Default time), each image rendered by ``render`` as a row. A
    row carries "invalid" (why, or None): a light Cycles cannot represent, or a light kind
    whose conversion failed ``check`` (cycles_analytic_check)."""
    from rbvk.bake.textures import read_exr, write_exr

    width, height = atlas
    raw = Path(args.out_dir) / "cycles_bake.npz"
    conversion = blender_lights(baked, getattr(args, "frame", None))
    spec = raw.with_suffix(".lights.json")
    spec.write_text(json.dumps(conversion, indent=1))
    _cached_run(raw, [args.bpy_python, HERE / "references" / "cycles_bake.py", "--", live_materials(baked), raw,
                      "--uv", "st1", "--width", width, "--height", height, "--bounces", args.cycles_bounces,
                      "--samples", *args.cycles_samples, "--lights", spec], "cycles bake", args.reuse)
    why = [f"not in Cycles: {u}" for u in conversion["unsupported"]]
    if check is not None:
        why += [f"the {k} conversion failed its analytic check" for k in conversion["kinds"]
                if not check["kinds"].get(k, False)]
    for w in why:
        print(f"[cycles bake] INVALID: {w}", file=sys.stderr)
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
                             f"{samples} samples, {int(run['bounces'])} bounces", float(seconds), render_s, img,
                             invalid="; ".join(why) or None, cycles_lights=json.loads(str(run["lights"]))))
    return rows


# Blender 5.0.1 Cycles' light units, measured (references/cycles_light_units.py; BENCHMARKS
# section 32): with ``normalize`` on, a light of strength S = energy x 2^exposure x color emits
# the radiance S / (pi A), A its emitting area (a sphere's 4 pi r^2 with r = shadow_soft_size,
# the object's scale ignored; an area light's size x size_y, or pi/4 x size x size_y for a disk
# or ellipse, times the object's scale); a point of radius 0 the intensity S / (4 pi); a sun
# the irradiance S on a surface facing it, whatever its angle. (With ``normalize`` off, which
# the USD importer sets from UsdLux's, S / pi is the radiance of every area light and sphere,
# whatever its size, and a sun's S its radiance.)
Y_UP_TO_BLENDER = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])  # +90 degrees about X


class Unrepresentable(ValueError):
    """A UsdLux light (or a feature of it) that Cycles' lights cannot reproduce."""


def _blender_frame(light, to_blender: np.ndarray, width: float, height: float):
    """(rotation 3x3 with columns Blender's local X, Y, Z, the world edge lengths along them)
    of a planar light whose local X and Y are scaled to ``width`` and ``height``: the frame's
    -Z is the side the light emits to (UsdLux's local -Z side)."""
    x, y = (to_blender @ light.transform[i, :3] * s for i, s in ((0, width), (1, height)))
    sx, sy = float(np.linalg.norm(x)), float(np.linalg.norm(y))
    if abs(x @ y) > 1e-6 * sx * sy:
        raise Unrepresentable("its transform shears the light's plane (a parallelogram, not a rectangle or ellipse)")
    x, y = x / sx, y / sy
    n = np.cross(x, y)
    emits = to_blender @ -light.transform[2, :3]  # towards local -Z
    if n @ emits > 0:  # Blender emits towards its local -Z = -(x cross y): flip y
        y, n = -y, -n
    return np.stack([x, y, n], axis=1), sx, sy


def blender_light(light, to_blender: np.ndarray = Y_UP_TO_BLENDER) -> dict:
    """Blender 5.0.1 light settings that emit what the UsdLux ``light`` (rbvk's loader, at
    the time it was loaded) emits, by the measured units above, with ``normalize`` on; the
    diffuse multiplier is folded into the energy (a light map is all diffuse).
    ``to_blender``: the 3x3 rotation from the stage's axes to Blender's (the importer turns
    a Y-up stage about X). Returns {"name", "path", "type", "energy", "color", "matrix"
    (4x4, column vectors, unit scale), and "shape", "size", "size_y" (AREA), "radius"
    (POINT), "angle" (SUN, radians)}; raises :class:`Unrepresentable` for what Cycles
    lacks: ShapingAPI, light textures, cylinders, ellipsoids, a DistantLight wider than
    180 degrees; a DomeLight is the world's (:func:`blender_lights`)."""
    if light.kind == "cylinder":
        raise Unrepresentable("Cycles has no cylinder light")
    if light.kind == "dome":
        raise ValueError(f"{light.path}: a DomeLight is the world's background, not a Blender light")
    if light.shaping is not None:
        raise Unrepresentable("ShapingAPI (cone, focus, IES) does not map exactly onto a Cycles spot light")
    if light.texture_file:
        raise Unrepresentable("a light texture is not set up for Cycles")
    radiance = np.asarray(light.radiance, np.float64) * light.diffuse
    rotation = np.eye(3)  # a sphere's orientation does not matter
    out = {"name": light.path.rsplit("/", 1)[-1], "path": light.path}
    if light.kind in ("rect", "disk"):
        across = (light.width, light.height) if light.kind == "rect" else (2 * light.radius, 2 * light.radius)
        rotation, sx, sy = _blender_frame(light, to_blender, *across)
        area = sx * sy if light.kind == "rect" else math.pi / 4 * sx * sy
        shape = "RECTANGLE" if light.kind == "rect" else "DISK" if math.isclose(sx, sy, rel_tol=1e-9) else "ELLIPSE"
        out.update(type="AREA", shape=shape, size=sx, size_y=sy)
        strength = math.pi * area * radiance
    elif light.kind == "sphere":
        lin = light.linear
        scale = float(np.linalg.norm(lin[0]))
        if not np.allclose(lin @ lin.T, scale * scale * np.eye(3), rtol=1e-9, atol=1e-12 * scale * scale):
            raise Unrepresentable("a non-uniform scale makes the sphere an ellipsoid (Cycles' spheres are round)")
        r = light.radius * scale
        out.update(type="POINT", radius=0.0 if light.treat_as_point else r)
        strength = 4 * math.pi ** 2 * r * r * radiance  # a point: intensity pi r^2 L = S / (4 pi)
    else:  # distant
        if light.angle > 180.0:
            raise Unrepresentable(f"an angle of {light.angle:g} degrees is more than Blender's sun allows (180)")
        from rbvk.usd_io.lights import distant_irradiance

        travel = to_blender @ light.axis
        x = np.cross(travel, [0.0, 0.0, 1.0] if abs(travel[2]) < 0.9 else [1.0, 0.0, 0.0])
        x /= np.linalg.norm(x)
        rotation = np.stack([x, np.cross(-travel, x), -travel], axis=1)
        out.update(type="SUN", angle=math.radians(light.angle))
        strength = distant_irradiance(light)  # facing it; the diffuse multiplier included
    matrix = np.eye(4)
    matrix[:3, :3] = rotation
    matrix[:3, 3] = to_blender @ light.position
    peak = float(strength.max())
    out.update(energy=peak, color=(strength / peak if peak > 0 else np.ones(3)).tolist(), matrix=matrix.tolist())
    return out


def blender_lights(stage, frame=None) -> dict:
    """Every UsdLux light rbvk's loader finds on ``stage`` at ``frame`` (a number, or None for
    the Default time), for cycles_bake.py to set in place of the importer's conversion:
    {"lights": [blender_light(...)], "dome": constant radiance RGB or None, "unsupported":
    ["path: why"], "kinds": the light kinds converted}. Blender 5.0.1's importer takes
    neither time-sampled values at the frame rbvk bakes (luxtest) nor, in its sun, UsdLux's
    units; Cycles has no cylinder light, spot cone of UsdLux's shape or light texture, so
    those are listed in "unsupported" (the Cycles rows are then marked invalid) rather
    than converted approximately."""
    from pxr import Usd, UsdGeom

    from rbvk.usd_io.lights import load_lights

    opened = Usd.Stage.Open(str(stage))
    to_blender = Y_UP_TO_BLENDER if UsdGeom.GetStageUpAxis(opened) == UsdGeom.Tokens.y else np.eye(3)
    out = {"lights": [], "dome": None, "unsupported": [], "kinds": []}
    for light in load_lights(opened, frame):
        try:
            if light.kind == "dome":
                if light.texture_file:
                    raise Unrepresentable("a textured DomeLight is not set up for Cycles")
                out["dome"] = [float(c) for c in light.radiance * light.diffuse]
            else:
                out["lights"].append(blender_light(light, to_blender))
            out["kinds"] = sorted({*out["kinds"], light.kind})
        except Unrepresentable as exc:
            out["unsupported"].append(f"{light.path} ({light.type_name}): {exc}")
    return out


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
            pending += cycles_rows(args, baked, atlas, render, extra["cycles_analytic_check"])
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
        budget = r["budget"] + (f" (invalid: {r['invalid']})" if r.get("invalid") else "")
        print(f"| {r['method']} | {budget} | {r['seconds']:.1f} | {rs} | {r['relative_rmse']:.4f} | "
              f"{r['rmse_minus_ref_noise']:.4f} | {r['mean_ratio']:.4f} |")
    if "cycles_analytic_check" in extra:
        c = extra["cycles_analytic_check"]
        print(f"\nCycles analytic check (pi x DIFFUSE lighting vs closed forms, {len(c['checks'])} lights): worst mean "
              f"deviation {c['worst_relative_deviation']:.4f}, worst 8x8 block {c['worst_block_deviation']:.4f}; "
              f"passed: {c['kinds']}")
    result = {"header": header, "device": device, "date": time.strftime("%Y-%m-%d %H:%M:%S"), "argv": sys.argv,
              "reference": str(args.reference), "reference_noise": noise, "pixels": int(mask.sum()),
              "rows": rows, **extra}
    (out_dir / "results.json").write_text(json.dumps(result, indent=1, default=str))
    np.savez_compressed(out_dir / "images.npz", reference=reference.astype(np.float32), mask=mask,
                        names=np.array(list(IMAGES)), images=np.stack(list(IMAGES.values())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
