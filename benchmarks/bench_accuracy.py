"""rbvk's bake, as a user gets it, against converged Mitsuba 3 references: a metric that cannot hide.

For each scene: ``rbvk bake STAGE`` with the CLI defaults (plus a row's own arguments,
``--texel-size`` ...), ``rbvk render BAKED --camera CAM --width 512 --height 512`` (with
``--samples N`` where the CLI has that option, detected from ``rbvk render --help``), and
the image against a Mitsuba 3 path tracing of the same stage and camera
(``references/usd_to_mitsuba.py``, box pixel filter) over **every pixel** but those whose
first hit (pixel-centre ray, numpy ray cast of the same camera) is an emitter's shape or
nothing at all (sky), or a mesh's back side. Per scene and row (by default each scene's
first row, the CLI defaults; ``--rows all`` adds the Cornell box's texel sizes):

* ``rmse/mean``: RMS(image - reference) / mean(reference), RGB: the headline;
* ``rmse/rms``: the same over RMS(reference) (``bench_references.py``'s metric);
* ``low-freq``: rmse/mean after 8x8 box downsampling (only blocks wholly in the mask);
* ``mean ratio``: mean(image) / mean(reference);
* ``no edges``: rmse/mean without the pixels that have another prim (or sky) among their 3x3
  neighbours, where rbvk's pixel-centre samples and the reference's pixel areas differ most;
* ``ref. noise``: the reference's own rmse/mean, from its two independent halves;
* ``est.`` / ``est/meas``: the bake's printed error estimate and its ratio to rmse/mean;
* per prim (by pixel-centre hit): pixels, mean ratio, rmse/mean and the share of the squared error;
* direct / indirect: a second bake with ``--bounces 0`` against a ``max_depth 2`` reference
  (direct light only), and the indirect part = full - direct on both sides;
* ``leak`` (two rooms): the dark room's fraction of the image's luminance, rbvk and reference.

The references are rendered once and cached under ``benchmarks/out/accuracy/references/``
(``SCENE.npz``: float16 halves of the full and the direct-only image, spp, seconds, variant,
the prim-id image, emitter and back-face flags): ``--prepare-references DIR`` writes the
scene descriptions, masks and jobs for one GPU run of ``references/mitsuba_render.py batch``
(BENCHMARKS.md section 18 gives the command), ``--import-references DIR`` reads its output
back (with ``--merge-references``, pooled with the reference in place: a reference can
converge over several device sessions, section 29); without either, a missing reference is rendered on this CPU (``scalar_rgb``,
``--cpu-seconds`` a scene: far less converged; the ref. noise column shows it). Their
committed form, ``references/data/SCENE.npz`` (``--export-references``: the two means as
float16, the noise as measured from the halves, 8.0 MB for all ten), is used where the cache
is empty, so a fresh checkout needs no renders.

    python3.11 -m venv .venv-mitsuba && .venv-mitsuba/bin/pip install mitsuba numpy
    python benchmarks/bench_accuracy.py --scenes cornell,indirect --reuse-references
    python benchmarks/bench_accuracy.py --list
    python benchmarks/bench_accuracy.py --bake-only --scenes box2    # bake + render, no scoring
    python benchmarks/bench_accuracy.py --reuse-bakes --reuse-references   # score earlier bakes

Results go to ``benchmarks/out/accuracy/results.json``; the markdown table is printed.
rbvk runs from this checkout (``python -c ... rbvk.cli.main``), not from an installed copy.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

os.environ.setdefault("RBVK_VALIDATION", "0")  # before tests.conftest, which turns validation on
import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a plain checkout)
from rbvk.render.pixel_samples import DEFAULT_SAMPLES  # noqa: E402
from bench_references import mean_ratio  # noqa: E402  (one set of metric helpers)
from tests.render.reference_images import box_downsample, relative_rmse, rmse_over_mean  # noqa: E402

OUT = ROOT / "benchmarks" / "out" / "accuracy"
LUXTEST = Path(os.environ.get("RBVK_LUXTEST", ROOT.parent / "shared" / "scenes" / "luxtest"))
if not LUXTEST.exists():
    LUXTEST = Path("/work/shared/scenes/luxtest")
SCENE_DIR = HERE / "scenes"
WIDTH = HEIGHT = 512
LUMA = np.array([0.2126, 0.7152, 0.0722])


@dataclass
class Scene:
    stage: Path
    camera: str = "/Camera"
    rows: list = field(default_factory=lambda: [("defaults", [])])  # (label, extra bake arguments)
    frame: float | None = None
    dark_prefix: str | None = None  # leak check: prims of the room without light
    doc: str = ""


SCENES = {
    "cornell": Scene(ROOT / "examples" / "cornell_box.usda",
                     rows=[("defaults", []), ("target 0.02", ["--target-error", "0.02"]),
                           ("target 0.005", ["--target-error", "0.005"]),
                           ("jacobi (old defaults)", ["--solver", "jacobi", "--target-error", "0.02"]),
                           ("texel 3 cm", ["--texel-size", "0.03"]),
                           ("texel 1.5 cm", ["--texel-size", "0.015"]), ("texel 0.75 cm", ["--texel-size", "0.0075"])],
                     doc="examples/cornell_box.usda"),
    "box2": Scene(SCENE_DIR / "box2.usda", doc="Cornell-type box built independently"),
    "indirect": Scene(SCENE_DIR / "indirect.usda", doc="room lit by a RectLight aimed at a wall"),
    "sunsky": Scene(SCENE_DIR / "sunsky.usda", doc="open ground, DistantLight sun + constant DomeLight"),
    "spherewall": Scene(SCENE_DIR / "spherewall.usda", doc="small bright SphereLight 12 cm from a wall"),
    "corridor": Scene(SCENE_DIR / "corridor.usda", doc="16 m corridor, light grazing the floor"),
    "tworooms": Scene(SCENE_DIR / "tworooms.usda", dark_prefix="/World/RoomB", doc="leak check behind a 2 cm wall"),
    "lux_rect": Scene(LUXTEST / "usd" / "rect.usda", "/cameras/camera1", frame=1.0, doc="luxtest rect.usda frame 1"),
    "lux_sphere": Scene(LUXTEST / "usd" / "sphere.usda", "/cameras/camera1", frame=1.0,
                        doc="luxtest sphere.usda frame 1"),
    "lux_distant": Scene(LUXTEST / "usd" / "distant.usda", "/cameras/camera1", frame=1.0,
                         doc="luxtest distant.usda frame 1"),
}
# luxtest scenes not used: dome.usda and visibleRect.usda (light textures, which the Mitsuba
# converter refuses), cylinder.usda (no cylinder emitter in Mitsuba); disk.usda works but adds
# nothing rect.usda does not test.


# --------------------------------------------------------------------------- metrics
def compared_mask(prim_id: np.ndarray, emitter, back=None) -> np.ndarray:
    """Pixels compared: the pixel-centre ray hits a surface (prim id >= 0) that is not an emitter
    (``emitter[id]``: a UsdLux light's shape or an emissive mesh), on its front side (``back``:
    (H, W) bool, the hit's back face, which the one-sided reference shows black)."""
    hit = prim_id >= 0
    out = hit & ~np.asarray(emitter, bool)[np.maximum(prim_id, 0)]
    return out if back is None else out & ~back


def scores(image: np.ndarray, reference: np.ndarray, mask: np.ndarray, factor: int = 8) -> dict:
    """The headline metrics of one image against its reference over ``mask``."""
    small_mask = box_downsample(mask[..., None].astype(np.float64), factor)[..., 0] > 0.999
    return {"rmse_over_mean": rmse_over_mean(image, reference, mask),
            "rmse_over_rms": relative_rmse(image, reference, mask),
            "lowfreq_rmse_over_mean": rmse_over_mean(box_downsample(image[..., :3], factor),
                                                     box_downsample(reference[..., :3], factor), small_mask)
            if small_mask.any() else float("nan"),
            "mean_ratio": mean_ratio(image, reference, mask)}


def prim_edges(prim_id: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels with another prim (or nothing) among their 3x3 neighbours: where a
    pixel-centre sample and the reference's pixel-area integral differ most (partial coverage)."""
    p = np.pad(prim_id, 1, constant_values=-2)
    h, w = prim_id.shape
    out = np.zeros((h, w), bool)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            out |= p[dy:dy + h, dx:dx + w] != prim_id
    return out


def reference_noise(halves: np.ndarray, mask: np.ndarray) -> float:
    """rmse/mean of the mean of two independent halves against the truth: RMS(h0 - h1) / 2 / mean."""
    h = np.asarray(halves, np.float64)
    d = (h[0] - h[1])[..., :3][mask]
    return float(np.sqrt(np.mean(d * d)) / 2 / (0.5 * (h[0] + h[1]))[..., :3][mask].mean())


def per_prim(image, reference, mask, prim_id, names) -> list[dict]:
    """Which surface carries the error: per prim (by pixel-centre hit) its pixels, mean ratio,
    rmse/mean (over its own mean) and share of the image's squared error."""
    d2 = ((image[..., :3] - reference[..., :3]) ** 2).sum(-1)
    total = d2[mask].sum()
    rows = []
    for i, name in enumerate(names):
        sel = mask & (prim_id == i)
        if not sel.any():
            continue
        ref_mean = reference[..., :3][sel].mean()
        rows.append({"prim": name, "pixels": int(sel.sum()), "reference_mean": float(ref_mean),
                     "mean_ratio": float(image[..., :3][sel].mean() / ref_mean) if ref_mean > 0 else float("nan"),
                     "rmse_over_mean": rmse_over_mean(image, reference, sel) if ref_mean > 0 else float("nan"),
                     "rbvk_mean": float(image[..., :3][sel].mean()),
                     "error_share": float(d2[sel].sum() / total) if total > 0 else 0.0})
    return sorted(rows, key=lambda r: -r["error_share"])


def luminance_fraction(image, mask, prim_id, names, prefix) -> float:
    """Fraction of the image's luminance (over ``mask``) on the prims under ``prefix``."""
    ids = [i for i, n in enumerate(names) if n == prefix or n.startswith(prefix + "/")]
    y = image[..., :3] @ LUMA
    return float(y[mask & np.isin(prim_id, ids)].sum() / y[mask].sum())


# --------------------------------------------------------------------------- prim ids
def camera_rays(sensor: dict) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre rays of the described camera (row 0 at the top, as the images)."""
    w, h = sensor["width"], sensor["height"]
    f = np.asarray(sensor["forward"], float)
    up = np.asarray(sensor["up"], float)
    right = np.cross(f, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, f)
    tx, ty = math.tan(math.radians(sensor["fov_x"]) / 2), math.tan(math.radians(sensor["fov_y"]) / 2)
    xs = ((np.arange(w) + 0.5) / w * 2 - 1) * tx
    ys = (1 - (np.arange(h) + 0.5) / h * 2) * ty
    d = f + xs[None, :, None] * right + ys[:, None, None] * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    return np.asarray(sensor["origin"], float), d


def _light_triangles(light: dict) -> np.ndarray | None:
    m = np.asarray(light["to_world"], float)
    if light["kind"] == "rect":
        a, b = light["width"] / 2, light["height"] / 2
        c = np.array([[-a, -b, 0, 1], [a, -b, 0, 1], [a, b, 0, 1], [-a, b, 0, 1]]) @ m.T
        return np.array([[c[0], c[1], c[2]], [c[0], c[2], c[3]]])[..., :3]
    if light["kind"] == "disk":
        phi = np.linspace(0, 2 * np.pi, 65)
        r = light["radius"]
        ring = np.stack([r * np.cos(phi), r * np.sin(phi), 0 * phi, 1 + 0 * phi], -1) @ m.T
        centre = m[:, 3]
        return np.array([[centre, ring[i], ring[i + 1]] for i in range(64)])[..., :3]
    return None


def prim_ids(desc: dict) -> tuple[np.ndarray, list[str], list[bool], np.ndarray]:
    """(H, W) index of the first thing each pixel-centre ray hits (-1: nothing), with the
    names and emitter flags (the described meshes, then the lights' shapes: rect, disk,
    sphere) and an (H, W) bool of the hits on a triangle's back (clockwise) side."""
    origin, d = camera_rays(desc["sensor"])
    h, w = d.shape[:2]
    d = d.reshape(-1, 3)
    best = np.full(len(d), np.inf)
    ids = np.full(len(d), -1)
    back = np.zeros(len(d), bool)
    names, emitter, groups = [], [], []
    for shape in desc["shapes"]:
        names.append(shape["name"])
        emitter.append(bool(any(shape["emission"])))
        groups.append(np.asarray(shape["triangles"], float).reshape(-1, 3, 3))
    spheres = {}
    for light in desc["lights"]:
        tris = _light_triangles(light)
        if tris is None and light["kind"] == "sphere" and not light["treat_as_point"]:
            m = np.asarray(light["to_world"], float)
            spheres[len(names)] = (m[:3, 3], light["radius"] * abs(np.linalg.det(m[:3, :3])) ** (1 / 3))
        elif tris is None:
            continue
        names.append(light["name"])
        emitter.append(True)
        groups.append(tris if tris is not None else np.zeros((0, 3, 3)))
    for gi, tris in enumerate(groups):
        for chunk in range(0, len(tris), 16):
            t3 = tris[chunk:chunk + 16]
            a, e1, e2 = t3[:, 0], t3[:, 1] - t3[:, 0], t3[:, 2] - t3[:, 0]
            p = np.cross(d[:, None, :], e2[None])  # (N, T, 3)
            det = np.einsum("ntk,tk->nt", p, e1)
            inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-14)
            s = origin - a  # (T, 3)
            u = np.einsum("ntk,tk->nt", p, s) * inv
            q = np.cross(s, e1)  # (T, 3)
            v = (d @ q.T) * inv
            t = (e2 * q).sum(-1)[None] * inv
            ok = (np.abs(det) > 1e-14) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6)
            t = np.where(ok, t, np.inf)
            first = t.argmin(axis=1)
            t = t[np.arange(len(t)), first]
            closer = t < best
            best[closer], ids[closer] = t[closer], gi
            back[closer] = (det[np.arange(len(t)), first][closer] < 0) & (gi < len(desc["shapes"]))  # meshes only
    for gi, (c, r) in spheres.items():
        oc = origin - c
        b = d @ oc
        disc = b * b - (oc @ oc - r * r)
        t = np.where(disc >= 0, -b - np.sqrt(np.maximum(disc, 0)), np.inf)
        t = np.where(t > 1e-6, t, np.inf)
        closer = t < best
        best[closer], ids[closer], back[closer] = t[closer], gi, False
    return ids.reshape(h, w), names, emitter, back.reshape(h, w)


# --------------------------------------------------------------------------- rbvk CLI
def rbvk_cli(args: list, what: str, capture: bool = True, echo: bool = True) -> tuple[str, float]:
    """Runs this checkout's ``rbvk`` (its cli/ and usd_io/ mapped into rbvk as the test suite does)."""
    launcher = (f"import sys; sys.path.insert(0, {str(ROOT)!r}); import tests.conftest; "
                "from rbvk.cli.main import main; sys.argv[0] = 'rbvk'; sys.exit(main())")
    cmd = [sys.executable, "-c", launcher, *[str(a) for a in args]]
    env = {**os.environ, "RBVK_VALIDATION": os.environ.get("RBVK_VALIDATION", "0")}
    print(f"[{what}] rbvk {' '.join(str(a) for a in args)}", file=sys.stderr, flush=True)
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE if capture else sys.stderr, stderr=sys.stderr,
                          text=True)
    seconds = time.perf_counter() - start
    if proc.returncode:
        raise RuntimeError(f"{what}: rbvk {' '.join(str(a) for a in args)} failed ({proc.returncode})")
    if capture and echo:
        sys.stderr.write(proc.stdout)
    return proc.stdout or "", seconds


def render_has_samples() -> bool:
    out, _ = rbvk_cli(["render", "--help"], "render --help", echo=False)
    return re.search(r"(^|[\s,])--samples\b", out, re.M) is not None  # not --light-samples


def parse_bake(stdout: str) -> dict:
    """The bake's summary line: either solver's (stochastic iteration: rounds and burn-in;
    Jacobi: bounces and the last bounce's directions)."""
    m = re.search(r"baked in ([\d.]+) s: (?:stochastic iteration, (\d+) rounds \((\d+) burn-in\)|(\d+) bounces), "
                  r"(\d+) directions.*estimated error ([\d.]+)%.*atlas (\d+)x(\d+) \((\d+) texels of ([\d.e-]+) m\)",
                  stdout)
    if not m:
        return {"summary": stdout.strip().splitlines()[-1] if stdout.strip() else ""}
    iteration = m[2] is not None
    return {"bake_seconds": float(m[1]), "solver": "iteration" if iteration else "jacobi",
            "bounces": int(m[2] if iteration else m[4]), "burn_in": int(m[3]) if iteration else 0,
            "directions": int(m[5]), "estimated_error": float(m[6]) / 100, "atlas": [int(m[7]), int(m[8])],
            "texels": int(m[9]), "texel_size": float(m[10])}


def bake_and_render(scene: Scene, folder: Path, extra: list, samples: int | None,
                    reuse: bool = False) -> tuple[np.ndarray, dict]:
    """Bakes and renders into ``folder`` (``render.exr``, ``info.json``); ``reuse`` keeps an earlier
    run's result there when it was made with the same arguments."""
    from rbvk.bake.textures import read_exr

    folder.mkdir(parents=True, exist_ok=True)
    exr, info_path = folder / "render.exr", folder / "info.json"
    if reuse and info_path.exists() and exr.exists():
        info = json.loads(info_path.read_text())
        if info.get("args") == [str(a) for a in extra] and info.get("render_samples") == samples:
            print(f"[{folder.name}] reusing {exr}", file=sys.stderr)
            return np.asarray(read_exr(exr), np.float64)[..., :3], info
    baked = folder / (scene.stage.stem + ".baked.usda")
    frame = ["--frame", scene.frame] if scene.frame is not None else []
    out, wall = rbvk_cli(["bake", scene.stage, "-o", baked, *frame, *extra], f"bake {folder.name}")
    info = {**parse_bake(out), "bake_wall_seconds": wall, "args": [str(a) for a in extra]}
    image, info["render_wall_seconds"] = render_layer(scene, baked, exr, samples)
    info["render_samples"] = samples
    info_path.write_text(json.dumps(info, indent=1))
    return image, info


def render_layer(scene: Scene, baked: Path, exr: Path, samples: int | None) -> tuple[np.ndarray, float]:
    """``rbvk render`` of a baked layer from the scene's camera at WIDTH x HEIGHT into ``exr``:
    (the RGB image, the command's wall seconds). Without the DomeLight's background: the
    references hide emitters seen directly (the metric leaves them out), so a silhouette
    pixel's uncovered part is black in both."""
    from rbvk.bake.textures import read_exr

    frame = ["--frame", scene.frame] if scene.frame is not None else []
    sample_args = ["--samples", samples] if samples else []
    _, seconds = rbvk_cli(["render", baked, "--camera", scene.camera, "--width", WIDTH, "--height", HEIGHT, "-o", exr,
                           "--background", "none", *frame, *sample_args], f"render {baked.parent.name}")
    return np.asarray(read_exr(exr), np.float64)[..., :3], seconds


# --------------------------------------------------------------------------- references
def reference_dir() -> Path:
    return OUT / "references"


def describe(name: str, scene: Scene) -> dict:
    from references.usd_to_mitsuba import describe_stage

    return describe_stage(scene.stage, scene.camera, WIDTH, HEIGHT, scene.frame)


def prepare_references(names: list[str], folder: Path, groups: int = 6, seed_base: int | None = None) -> None:
    """Descriptions, compared-pixel masks and JOBS.json for ``mitsuba_render.py batch`` (full,
    weight 3; max_depth 2, weight 1). Seeds from ``seed_base`` (default: from the clock, so
    that a render meant to be pooled does not repeat an earlier one's samples; ``merged``
    refuses one that does)."""
    if seed_base is None:
        seed_base = 1200 + int(time.time() // 60) % 2800  # seed x 1000003 + pass < 2^32
    folder.mkdir(parents=True, exist_ok=True)
    jobs, files = [], {}
    for i, name in enumerate(names):
        desc = describe(name, SCENES[name])
        (folder / f"{name}.json").write_text(json.dumps(desc))
        ids, _, emitter, back = prim_ids(desc)
        np.save(folder / f"{name}.mask.npy", compared_mask(ids, emitter, back))
        files[name] = f"refs{i * groups // len(names)}"
        common = {"name": name, "desc": f"{name}.json", "mask": f"{name}.mask.npy"}
        jobs.append({**common, "max_depth": 64, "weight": 3.0, "seed": seed_base + 2 * i})
        jobs.append({**common, "max_depth": 2, "weight": 1.0, "seed": seed_base + 2 * i + 1})
    (folder / "jobs.json").write_text(json.dumps({"jobs": jobs, "files": files}, indent=1))
    print(f"wrote {folder}/jobs.json ({len(jobs)} jobs)", file=sys.stderr)


def import_references(folder: Path, device: str, merge: bool = False) -> None:
    """Splits the batch's group files into one cached ``SCENE.npz`` each (plus the prim ids);
    with ``merge``, each is pooled with the scene's present reference (``merged``)."""
    data = {}
    for f in sorted(folder.glob("refs*.npz")):
        with np.load(f, allow_pickle=False) as z:
            data.update({k: z[k] for k in z.files})
    names = sorted({k.split(".")[0] for k in data})
    for name in names:
        rendered = {depth for depth in ("d64", "d2") if f"{name}.{depth}.halves" in data}
        if rendered != {"d64", "d2"} and not (merge and rendered and have_reference(name)):
            print(f"{name}: incomplete in {folder} (a depth missing, nothing to merge it with), skipped",
                  file=sys.stderr)
            continue
        parts = {k[len(name) + 1:]: v for k, v in data.items() if k.startswith(name + ".")}
        if merge and have_reference(name):
            parts, device = merged(name, parts, device)
        store_reference(name, parts, device)


def merged(name: str, parts: dict, device: str) -> tuple[dict, str]:
    """A batch's new renders pooled with the scene's present reference (``pooled``), so a
    reference can converge over several device sessions. The pooled form keeps the means alone."""
    old = load_reference(name)
    ids, _, emitter, back = prim_ids(describe(name, SCENES[name]))
    mask = compared_mask(ids, emitter, back)
    out = {}
    for depth in ("d64", "d2"):
        if f"{depth}.halves" not in parts:  # this batch did not render that depth: kept as it was
            out.update({f"{depth}.{k}": np.asarray(old[f"{depth}_{k}"]) for k in ("spp", "seconds", "noise", "variant")})
            out.update({f"{depth}.mean": old[f"{depth}_image"].astype(np.float32),
                        f"{depth}.sampler": np.array(_sampler(old, depth + "_")),
                        f"{depth}.seeds": used_seeds(old, depth)})
            continue
        seeds = check_new_seeds(name, depth, old, parts)
        halves = parts[f"{depth}.halves"].astype(np.float64)
        new_noise = reference_noise(halves, mask)
        mean, spp, noise = pooled((old[f"{depth}_image"], float(old[f"{depth}_spp"]), float(old[f"{depth}_noise"])),
                                  (halves.mean(0), float(parts[f"{depth}.spp"]), new_noise))
        out.update({f"{depth}.mean": mean.astype(np.float32), f"{depth}.spp": np.array(int(spp)),
                    f"{depth}.seconds": np.array(float(old[f"{depth}_seconds"]) + float(parts[f"{depth}.seconds"])),
                    f"{depth}.noise": np.array(noise), f"{depth}.variant": parts[f"{depth}.variant"],
                    f"{depth}.sampler": np.array(f"{_sampler(old, depth + '_')} + {_sampler(parts, depth + '.')}"),
                    f"{depth}.seeds": seeds})
        print(f"{name} {depth}: {int(old[depth + '_spp'])} + {int(parts[depth + '.spp'])} spp, noise "
              f"{float(old[depth + '_noise']):.4f} and {new_noise:.4f} -> {noise:.4f}",
              file=sys.stderr)
    return out, f"{old['device']}; pooled with {device}"


# Seeds of the committed references' renders from before the references recorded them
# (prepare_references' old fixed seeds, session 10's indirect): a new render must not repeat them.
LEGACY_SEEDS = frozenset(range(11, 31)) | frozenset(range(101, 121)) | {911, 1001}


def used_seeds(reference: dict, depth: str) -> np.ndarray:
    """The batch seeds a reference's renders at ``depth`` used (``LEGACY_SEEDS`` where it
    predates the record)."""
    key = f"{depth}_seeds"
    return np.asarray(reference[key] if key in reference else sorted(LEGACY_SEEDS), np.int64)


def check_new_seeds(name: str, depth: str, old: dict, parts: dict) -> np.ndarray:
    """The seeds of the reference pooled with ``parts``; refuses a new render whose seed an
    earlier render of it used (the same samples twice: the pooled noise figure would lie)."""
    before = used_seeds(old, depth)
    seed = int(parts.get(f"{depth}.seed", -1))
    if seed in set(before.tolist()):
        raise SystemExit(f"{name} {depth}: the new render's seed {seed} was used by the reference already "
                         "(its samples would count twice); render again with other seeds")
    return np.append(before, seed) if seed >= 0 else before


def _sampler(reference, prefix: str) -> str:
    """The Mitsuba sampler a reference (or a batch's parts) was rendered with; references
    before the ``sampler`` key used ``independent``."""
    key = prefix + "sampler"
    return str(reference[key]) if key in reference else "independent"


def pooled(a: tuple, b: tuple) -> tuple[np.ndarray, float, float]:
    """Two independent renders (image, samples a pixel, rmse/mean noise) of one scene as one:
    the means weighted by the inverse of their noise squared, so a render whose sampler
    stratifies (less noise a sample) counts for what it is worth; the pooled noise is
    1 / sqrt(1/s_a^2 + 1/s_b^2). With equal noise a sample this is the weighting by samples."""
    (image_a, n_a, s_a), (image_b, n_b, s_b) = a, b
    w_a, w_b = 1.0 / s_a ** 2, 1.0 / s_b ** 2
    return (w_a * image_a + w_b * image_b) / (w_a + w_b), n_a + n_b, 1.0 / math.sqrt(w_a + w_b)


def store_reference(name: str, parts: dict, device: str) -> None:
    desc = describe(name, SCENES[name])
    ids, names, emitter, back = prim_ids(desc)
    path = reference_dir() / f"{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **{k.replace(".", "_"): v for k, v in parts.items()}, prim_id=ids.astype(np.int16), back=back,
                        prim_names=np.array(names), emitter=np.array(emitter), device=np.array(device),
                        stage=np.array(str(SCENES[name].stage)), camera=np.array(SCENES[name].camera))
    print(f"wrote {path}", file=sys.stderr)


def make_cpu_references(args, names: list[str]) -> None:
    """Fallback without a GPU: the same batch on this machine's CPU (``scalar_rgb``), less converged."""
    folder = OUT / "cpu_batch"
    prepare_references(names, folder)
    subprocess.run([args.mitsuba_python, HERE / "references" / "mitsuba_render.py", "batch", folder / "jobs.json",
                    folder, "--variant", args.variant, "--seconds", str(args.cpu_seconds * len(names)),
                    "--spp-per-pass", "4", "--target-noise", "0.003"], check=True)
    import_references(folder, f"CPU ({args.variant}, {os.cpu_count()} cores)")


DATA = HERE / "references" / "data"  # committed: the means only (float16), the noise as measured from the halves


def export_reference(name: str) -> Path:
    """The committed form of a cached reference: both means as float16, the noise from the halves."""
    ref = load_reference(name)
    out = {k: v for k, v in ref.items() if not k.endswith(("_halves", "_image")) and k != "path"}
    for depth in ("d64", "d2"):
        out[f"{depth}_mean"] = ref[f"{depth}_image"].astype(np.float16)
    out["stage"] = np.array(os.path.relpath(str(ref["stage"]), ROOT))
    DATA.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA / f"{name}.npz", **out)
    return DATA / f"{name}.npz"


def load_reference(name: str) -> dict:
    """The cached reference (with its halves) or else the committed one (means); ``d64_image``,
    ``d2_image`` and, with ``mask``, the noise are filled in either way."""
    path = reference_dir() / f"{name}.npz"
    if not path.exists():
        path = DATA / f"{name}.npz"
    with np.load(path, allow_pickle=False) as z:
        ref = {k: z[k] for k in z.files}
    mask = compared_mask(ref["prim_id"].astype(np.int64), ref["emitter"], ref["back"])
    for depth in ("d64", "d2"):
        if f"{depth}_halves" in ref:
            halves = ref[f"{depth}_halves"].astype(np.float64)
            ref[f"{depth}_image"] = halves.mean(0)
            ref[f"{depth}_noise"] = np.array(reference_noise(halves, mask))
        else:
            ref[f"{depth}_image"] = ref[f"{depth}_mean"].astype(np.float64)
    ref["path"] = np.array(str(path))
    return ref


def have_reference(name: str) -> bool:
    return (reference_dir() / f"{name}.npz").exists() or (DATA / f"{name}.npz").exists()


# --------------------------------------------------------------------------- benchmark
def bake_rows(args, name: str, samples: int | None) -> list:
    """The scene's bakes and renders: [(label, extra, image, info, direct image or None, direct info)]."""
    scene = SCENES[name]
    # the first row (the CLI defaults) unless --rows names others, or all of them with --rows all
    rows = scene.rows[:1] if not args.rows else [r for r in scene.rows if r[0] in args.rows or args.rows == ["all"]]
    out = []
    for r, (label, extra) in enumerate(rows):
        folder = OUT / name / re.sub(r"[^A-Za-z0-9.]+", "_", label)
        extra = [*extra, *args.bake_args]
        image, info = bake_and_render(scene, folder, extra, samples, args.reuse_bakes)
        dimg = dinfo = None
        if r == 0 and not args.no_direct:
            dimg, dinfo = bake_and_render(scene, folder / "direct", [*extra, "--bounces", "0"], samples,
                                          args.reuse_bakes)
        out.append((label, extra, image, info, dimg, dinfo, folder))
    return out


def run_scene(args, name: str, samples: int | None) -> dict:
    scene = SCENES[name]
    baked = bake_rows(args, name, samples)
    ref = load_reference(name)
    full, direct = ref["d64_image"], ref["d2_image"]
    prim_id, names = ref["prim_id"].astype(np.int64), [str(n) for n in ref["prim_names"]]
    mask = compared_mask(prim_id, ref["emitter"], ref["back"])
    inner = mask & ~prim_edges(prim_id)
    result = {"scene": name, "doc": scene.doc, "stage": str(scene.stage), "camera": scene.camera,
              "pixels": int(mask.sum()), "edge_pixels": int((mask & ~inner).sum()), "back_face_pixels": int((ref["back"] & (prim_id >= 0)
                                                        & ~np.asarray(ref["emitter"], bool)[np.maximum(prim_id, 0)]).sum()),
              "reference": {
                  "device": str(ref["device"]), "variant": str(ref["d64_variant"]),
                  "spp": int(ref["d64_spp"]), "seconds": float(ref["d64_seconds"]),
                  "noise": float(ref["d64_noise"]), "direct_spp": int(ref["d2_spp"]),
                  "direct_noise": float(ref["d2_noise"]), "file": str(ref["path"])},
              "rows": []}
    for label, extra, image, info, dimg, dinfo, folder in baked:
        row = {"label": label, "bake_args": extra, **info, **scores(image, full, mask),
               "rmse_over_mean_no_edges": rmse_over_mean(image, full, inner)}
        noise = result["reference"]["noise"]
        row["rmse_over_mean_minus_noise"] = math.sqrt(max(row["rmse_over_mean"] ** 2 - noise ** 2, 0.0))
        if "estimated_error" in info:
            row["estimate_over_measured"] = info["estimated_error"] / row["rmse_over_mean"]
            if row["rmse_over_mean_minus_noise"] > 0:  # against the converged image the reference estimates
                row["estimate_over_measured_minus_noise"] = info["estimated_error"] / row["rmse_over_mean_minus_noise"]
        row["prims"] = per_prim(image, full, mask, prim_id, names)
        if scene.dark_prefix:
            row["leak"] = {"prefix": scene.dark_prefix,
                           "rbvk": luminance_fraction(image, mask, prim_id, names, scene.dark_prefix),
                           "reference": luminance_fraction(full, mask, prim_id, names, scene.dark_prefix)}
        if dimg is not None:
            ind, ref_ind = image - dimg, full - direct
            mean = full[..., :3][mask].mean()
            row["direct"] = {**scores(dimg, direct, mask), "bake_wall_seconds": dinfo["bake_wall_seconds"],
                             "reference_fraction": float(direct[..., :3][mask].mean() / mean),
                             "error_over_full_mean": float(np.sqrt(np.mean((dimg - direct)[..., :3][mask] ** 2)) / mean)}
            row["indirect"] = {"mean_ratio": float(ind[..., :3][mask].mean() / ref_ind[..., :3][mask].mean()),
                               "rmse_over_own_mean": rmse_over_mean(ind, ref_ind, mask),
                               "error_over_full_mean": float(np.sqrt(np.mean((ind - ref_ind)[..., :3][mask] ** 2))
                                                             / mean)}
        result["rows"].append(row)
        np.savez_compressed(folder / "images.npz", rbvk=image.astype(np.float32), reference=full.astype(np.float32),
                            mask=mask)
        print(table([result]), file=sys.stderr, flush=True)
    return result


def _f(v, fmt="{:.4f}") -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def table(results: list[dict]) -> str:
    lines = ["| scene | row | bake s | render s | rmse/mean | ref. noise | minus noise | no edges | rmse/rms | low-freq (8x) "
             "| mean ratio | est. | est/meas | est/(meas. minus noise) | direct rmse/mean (ratio) "
             "| indirect err/mean (ratio) | worst prim (share) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        for row in res["rows"]:
            d, i = row.get("direct"), row.get("indirect")
            worst = row["prims"][0] if row["prims"] else None
            lines.append(
                f"| {res['scene']} | {row['label']} | {_f(row.get('bake_wall_seconds'), '{:.0f}')} "
                f"| {_f(row.get('render_wall_seconds'), '{:.1f}')} | **{_f(row['rmse_over_mean'])}** "
                f"| {_f(res['reference']['noise'])} | {_f(row['rmse_over_mean_minus_noise'])} "
                f"| {_f(row['rmse_over_mean_no_edges'])} "
                f"| {_f(row['rmse_over_rms'])} | {_f(row['lowfreq_rmse_over_mean'])} | {_f(row['mean_ratio'])} "
                f"| {_f(row.get('estimated_error'))} "
                f"| {_f(row.get('estimate_over_measured'), '{:.2f}')} "
                f"| {_f(row.get('estimate_over_measured_minus_noise'), '{:.2f}')} "
                f"| {_f(d['rmse_over_mean']) + ' (' + _f(d['mean_ratio'], '{:.3f}') + ')' if d else '-'} "
                f"| {_f(i['error_over_full_mean']) + ' (' + _f(i['mean_ratio'], '{:.3f}') + ')' if i else '-'} "
                f"| {worst['prim'].split('/')[-1] + ' (' + _f(worst['error_share'], '{:.0%}') + ')' if worst else '-'} |")
    for res in results:
        for row in res["rows"]:
            if "leak" in row:
                lines.append(f"\nleak ({res['scene']}, {row['label']}): {row['leak']['prefix']} holds "
                             f"{row['leak']['rbvk']:.2e} of rbvk's luminance, {row['leak']['reference']:.2e} of the "
                             "reference's")
    return "\n".join(lines)


def prim_tables(results: list[dict], top: int = 6) -> str:
    out = []
    for res in results:
        for row in res["rows"][:1]:
            out.append(f"\n{res['scene']} ({row['label']}): | prim | pixels | ref. mean | mean ratio | rmse/mean "
                       "| error share |")
            out.append("|---|---|---|---|---|---|")
            for p in row["prims"][:top]:
                out.append(f"| {p['prim']} | {p['pixels']} | {p['reference_mean']:.3g} | {_f(p['mean_ratio'], '{:.3f}')} "
                           f"| {_f(p['rmse_over_mean'])} | {p['error_share']:.1%} |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=",".join(SCENES), help="Comma-separated scene names (--list).")
    ap.add_argument("--rows", nargs="*",
                    help="Row labels to run (default: each scene's first, the CLI defaults; 'all': every row, "
                         "e.g. the Cornell box's texel sizes, --list shows them).")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--reuse-references", action="store_true",
                    help="Only use cached references (fail where one is missing) instead of rendering on the CPU.")
    ap.add_argument("--prepare-references", type=Path, metavar="DIR")
    ap.add_argument("--import-references", type=Path, metavar="DIR")
    ap.add_argument("--reference-device", default="GPU (cuda_ad_rgb)")
    ap.add_argument("--merge-references", action="store_true",
                    help="With --import-references: pool the new renders with each scene's present reference.")
    ap.add_argument("--export-references", action="store_true",
                    help="Write the cached references' committed form (means, float16) to references/data/.")
    ap.add_argument("--mitsuba-python", default=str(ROOT / ".venv-mitsuba" / "bin" / "python"))
    ap.add_argument("--variant", default="scalar_rgb", help="Mitsuba variant of CPU references.")
    ap.add_argument("--cpu-seconds", type=float, default=600.0, help="CPU reference seconds per scene.")
    ap.add_argument("--samples", type=int, default=DEFAULT_SAMPLES,
                    help="rbvk render --samples, where the CLI has it (default: the CLI's own default).")
    ap.add_argument("--bake-args", nargs=argparse.REMAINDER, default=[],
                    help="Extra arguments for every bake (last on the line).")
    ap.add_argument("--no-direct", action="store_true", help="Skip the --bounces 0 bake (direct/indirect split).")
    ap.add_argument("--reuse-bakes", action="store_true",
                    help="Keep an earlier run's bake and render of a row (same arguments) instead of baking again.")
    ap.add_argument("--bake-only", action="store_true", help="Only bake and render (no reference needed).")
    ap.add_argument("--out", type=Path, default=OUT / "results.json")
    args = ap.parse_args(argv)
    names = [n for n in args.scenes.split(",") if n]
    if args.list:
        for n, s in SCENES.items():
            print(f"{n}: {s.doc} ({s.stage}; rows {', '.join(r[0] for r in s.rows)})")
        return 0
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        raise SystemExit(f"unknown scenes {unknown}; --list")
    if args.prepare_references:
        prepare_references(names, args.prepare_references)
        return 0
    if args.import_references:
        import_references(args.import_references, args.reference_device, args.merge_references)
        return 0
    samples = args.samples if render_has_samples() else None
    if args.bake_only:
        for n in names:
            bake_rows(args, n, samples)
        return 0
    if args.export_references:
        for n in names:
            print(f"wrote {export_reference(n)}", file=sys.stderr)
        return 0
    missing = [n for n in names if not have_reference(n)]
    if missing and args.reuse_references:
        raise SystemExit(f"no reference for {missing} under {reference_dir()} or {DATA}")
    if missing:
        make_cpu_references(args, missing)
    results = []
    for n in names:
        results.append(run_scene(args, n, samples))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip()
        args.out.write_text(json.dumps({"commit": commit, "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                                        "render_samples": samples, "results": results}, indent=1))
    print(table(results))
    print(prim_tables(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
