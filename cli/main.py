"""The ``rbvk`` command: ``rbvk info`` and ``rbvk bundle`` (the ray-bundle demo).

Installed as ``rbvk.cli.main`` (setuptools maps the top-level ``cli/`` folder there);
it imports ``rbvk`` and ``rbvk.usd_io``, never the other way round. Vulkan is imported
lazily so that ``--help`` and the version lines of ``info`` work without a loader.
"""
from __future__ import annotations

import hashlib
import importlib.metadata
import importlib.util
import json
import logging
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

import click

import rbvk
from rbvk.bake.pipeline import MAX_BUNDLE_RES
from rbvk.bake.textures import TEXTURE_FORMATS
from rbvk.render.pixel_samples import DEFAULT_SAMPLES, MAX_SAMPLES
from rbvk.usd_io.lightmap_binding import BIND_MODES
from rbvk.vk.errors import RbvkError, VulkanUnavailable

log = logging.getLogger("rbvk")

#: Limits printed per device by `rbvk info` (a subset of rbvk.vk.instance.LIMITS + maint3).
INFO_LIMITS = ("maxStorageBufferRange", "maxFramebufferWidth", "maxMemoryAllocationSize", "timestampPeriod")
#: What `rbvk bake -o` may name: a layer USD can export (a .usdz is --package's).
LAYER_SUFFIXES = (".usda", ".usdc", ".usd")
#: At most this many scene warnings are logged one by one.
MAX_WARNINGS = 20
#: What lowers a command's host memory, for a MemoryError's message.
HOST_MEMORY_HINT = ("A bake needs less with a larger --texel-size, a smaller --max-texels (more, smaller sectors) or "
                    "a smaller --bundle-res; a render with a smaller --width and --height or fewer --samples.")


class RbvkGroup(click.Group):
    """Turns every RbvkError into `error: ...` on stderr and exit status 1, no traceback."""

    def invoke(self, ctx: click.Context):
        try:
            return super().invoke(ctx)
        except RbvkError as exc:
            click.echo(f"error: {exc}", err=True)
            ctx.exit(getattr(exc, "exit_code", 1))  # an interrupted bake: 128 + the signal (rbvk.bake.interrupt)
        except MemoryError as exc:  # the host's, not the device's (OutOfDeviceMemory is an RbvkError)
            click.echo(f"error: rbvk {ctx.invoked_subcommand or ''}: out of host memory ({exc or 'an allocation failed'})"
                       f". {HOST_MEMORY_HINT}", err=True)
            ctx.exit(1)


def _vk_modules():
    """Import the Vulkan-dependent parts; a missing loader becomes VulkanUnavailable."""
    try:
        from rbvk.vk import instance as vk_instance
        from rbvk.vk import selection
    except OSError as exc:  # cffi could not dlopen libvulkan.so.1
        raise VulkanUnavailable(f"cannot load the Vulkan loader (install libvulkan1): {exc}") from None
    return vk_instance, selection


@click.group(cls=RbvkGroup, context_settings={"help_option_names": ["-h", "--help"]},
             epilog="Environment: RBVK_DEVICE picks the device (like --device); RBVK_VALIDATION=1 turns on "
                    "the Khronos validation layer.")
@click.version_option(rbvk.__version__, prog_name="rbvk")
@click.option("-v", "--verbose", is_flag=True, help="Debug logging on stderr.")
@click.pass_context
def main(ctx: click.Context, verbose: bool) -> None:
    """Ray-bundle global illumination for USD scenes, on Vulkan.

    \b
    Examples:
      rbvk info                       # versions, shaders, devices and the choice
      rbvk info --device 1            # why device 1 would (not) be used
      rbvk bundle examples/cornell_box.usda --directions 16
      rbvk -v bundle scene.usd -n 64 -r 512 -o stats.json
    """
    logger = logging.getLogger("rbvk")
    handler = logging.StreamHandler(sys.stderr)  # the stream of this invocation
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    old_level, old_propagate = logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.DEBUG if verbose else logging.INFO)
    logger.propagate = False

    def restore() -> None:
        logger.removeHandler(handler)
        logger.setLevel(old_level)
        logger.propagate = old_propagate

    ctx.call_on_close(restore)


# ----------------------------------------------------------------------------- info
def _dist_version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def _glslang_line() -> str:
    exe = shutil.which("glslangValidator")
    if exe is None:
        return "not on PATH (only needed to build shaders: Debian package glslang-tools)"
    try:
        out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=20).stdout
        first = out.strip().splitlines()[0].strip() if out.strip() else "unknown version"
    except (OSError, subprocess.SubprocessError) as exc:
        first = f"cannot run: {exc}"
    return f"{first} ({exe})"


def _shader_lines() -> list[str]:
    """Whether the SPIR-V is there, and whether it matches the manifest (and the sources)."""
    from rbvk import shaders

    spv_dir = Path(shaders.SPV_DIR)
    manifest_path = spv_dir / "manifest.json"
    files = sorted(spv_dir.rglob("*.spv")) if spv_dir.is_dir() else []
    lines = [f"{spv_dir}"]
    if not manifest_path.is_file():
        lines.append(f"missing: no manifest.json, {len(files)} .spv files (run `python build_shaders.py`, "
                     "then reinstall)")
        return lines
    try:
        entries = json.loads(manifest_path.read_text()).get("shaders", {})
    except (OSError, ValueError, AttributeError) as exc:
        return lines + [f"manifest.json unreadable: {exc}"]
    bad = []
    for key, entry in sorted(entries.items()):
        path = spv_dir / key
        if not path.is_file():
            bad.append(f"{key}: missing")
        elif hashlib.sha256(path.read_bytes()).hexdigest() != entry.get("spv_sha256"):
            bad.append(f"{key}: differs from the manifest")
    status = "present" if not bad else "INCOMPLETE"
    lines.append(f"{status}: {len(files)} .spv files, manifest lists {len(entries)}"
                 + ("" if bad else ", all match it"))
    lines += [f"  {b}" for b in bad]
    # In a source checkout, build_shaders.check also compares against glsl/ sources.
    root = spv_dir.parent.parent
    script = root / "build_shaders.py"
    if script.is_file() and (root / "glsl").is_dir():
        spec = importlib.util.spec_from_file_location("_rbvk_build_shaders", script)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # its dataclasses look the module up
        try:
            spec.loader.exec_module(module)
            reasons = module.check(root)
        except Exception as exc:  # a broken checkout must not break `info`
            lines.append(f"source checkout: cannot run build_shaders.check: {exc}")
            reasons = None
        finally:
            sys.modules.pop(spec.name, None)
        if reasons is not None:
            lines.append("source checkout: up to date with glsl/" if not reasons
                         else "source checkout: STALE (run `python build_shaders.py`)")
            lines += [f"  {r}" for r in reasons]
    return lines


def _fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(n) < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


def _device_lines(rec, features) -> list[str]:
    api = ".".join(map(str, rec.api_version))
    lines = [f"[{rec.index}] {rec.name}", f"    type {rec.device_type}, Vulkan {api}, driver {rec.driver or 'unknown'}, "
             f"vendor {rec.vendor_id:#06x}, queue family {rec.queue_family}"]
    lines.append("    features: " + ", ".join(f"{f} {'yes' if f in rec.features else 'no'}" for f in features))
    lim = []
    for name in INFO_LIMITS:
        value = rec.limits.get(name)
        if isinstance(value, int) and name.endswith(("Range", "Size")):
            lim.append(f"{name} {value} ({_fmt_bytes(value)})")
        else:
            lim.append(f"{name} {value}")
    lines.append("    limits: " + ", ".join(lim))
    heap = rec.limits.get("deviceLocalHeapBytes")
    if heap:
        lines.append(f"    device-local heap {_fmt_bytes(heap)}")
    return lines


@main.command()
@click.option("--device", "wanted", metavar="D", default=None,
              help="Device index or part of its name/driver (default: $RBVK_DEVICE, else lavapipe).")
def info(wanted: str | None) -> None:
    """Versions, shader status, every Vulkan device and which one rbvk picks.

    \b
    Examples:
      rbvk info
      rbvk info --device llvmpipe
      RBVK_DEVICE=0 rbvk info
    """
    echo = click.echo
    echo(f"rbvk {rbvk.__version__}")
    echo(f"python {platform.python_version()} ({sys.executable})")
    echo(f"numpy {_dist_version('numpy')}")
    echo(f"vulkan (python package) {_dist_version('vulkan')}")
    echo(f"usd-core {_dist_version('usd-core')}")
    echo(f"glslang: {_glslang_line()}")
    shader_lines = _shader_lines()
    echo(f"shaders: {shader_lines[0]}")
    for line in shader_lines[1:]:
        echo(f"  {line}")

    vk_instance, selection = _vk_modules()
    from rbvk.vk import debug

    wanted = wanted if wanted is not None else (os.environ.get("RBVK_DEVICE") or None)
    instance = vk_instance.Instance(validation=False)
    try:
        echo("vulkan loader {}.{}.{}".format(*instance.loader_version))
        layer = instance.available_layers.get(debug.VALIDATION_LAYER)
        requested = "requested" if vk_instance.validation_requested() else "not requested"
        if layer is None:
            echo(f"validation layer {debug.VALIDATION_LAYER}: missing (Debian package vulkan-validationlayers; "
                 f"RBVK_VALIDATION {requested})")
        else:
            echo("validation layer {}: present ({}.{}.{}; RBVK_VALIDATION {})".format(
                debug.VALIDATION_LAYER, *layer, requested))
        records = instance.device_records()
    finally:
        instance.destroy()

    req = selection.Requirements()
    echo(f"devices ({len(records)}):")
    for rec in records:
        for line in _device_lines(rec, vk_instance.FEATURES + tuple(vk_instance.EXTENSION_FEATURES)):
            echo(f"  {line}")
    need = ", ".join(sorted(req.features)) + ", " + ", ".join(f"{k} >= {v}" for k, v in req.min_limits.items())
    echo(f"requirements: Vulkan {req.api_version[0]}.{req.api_version[1]}, graphics+compute queue, {need}")
    if wanted is not None:
        echo(f"requested: {wanted!r}")
    chosen = selection.select_device(records, req, wanted)  # raises, listing every rejection
    echo(f"chosen: [{chosen.chosen.index}] {chosen.chosen.name}: {chosen.why}")
    if chosen.rejections:
        echo("not chosen:")
        for label, reasons in chosen.rejections.items():
            echo(f"  {label}: {'; '.join(reasons)}")


# ----------------------------------------------------------------------------- bundle
def _write_json_atomic(path: Path, data: dict) -> None:
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise RbvkError(f"cannot write {path}: {exc}") from None
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise RbvkError(f"cannot write {path}: {exc}") from None
        raise


def _summary_lines(s: dict) -> list[str]:
    gpu_total = sum(s["gpu_ms"].values())
    lines = [
        f"stage: {s['stage']} ({s['triangles']} triangles, {s['meshes']} meshes)",
        f"device: {s['device']}",
        f"directions: {s['directions']} (seed {s['seed']}), resolution {s['resolution']}x{s['resolution']}",
        f"total fragments: {s['total_fragments']}",
        f"covered pixels: {s['covered_pixels']} "
        f"({s['covered_pixels'] / max(s['directions'] * s['resolution'] ** 2, 1):.1%} of all pixels)",
        f"mean fragments per covered pixel: {s['mean_fragments_per_covered_pixel']:.3f}",
        f"max list length: {s['max_list_length']}",
        "GPU ms per pass (sum over directions): "
        + ", ".join(f"{k} {v:.3f}" for k, v in s["gpu_ms"].items()) + f"; total {gpu_total:.3f}",
        f"GPU ms per direction: {gpu_total / max(s['directions'], 1):.3f}",
        f"host ms per direction: {s['host_ms_per_direction']:.3f} "
        f"(wall {s['wall_ms_per_direction']:.3f}; coverage read-back {s['readback_ms_per_direction']:.3f} excluded)",
        f"tiles: {s['tiles_per_direction_max']} per direction at most, {s['tiles_total']} in all, "
        f"{s['count_passes']} counting passes",
        f"node buffer: {s['node_capacity']} nodes, {s['node_buffer_bytes']} bytes "
        f"({_fmt_bytes(s['node_buffer_bytes'])})",
        f"peak GPU memory: {s['peak_gpu_memory_bytes']} bytes ({_fmt_bytes(s['peak_gpu_memory_bytes'])})",
    ]
    return lines


@main.command()
@click.argument("stage", type=click.Path(dir_okay=True, path_type=Path))
@click.option("-n", "--directions", default=64, show_default=True, type=click.IntRange(min=1),
              help="Number of bundle directions.")
@click.option("-r", "--resolution", default=256, show_default=True, type=click.IntRange(min=1),
              help="Bundle image edge in pixels (R x R rays per direction).")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(min=0),  # numpy seeds are >= 0
              help="Seed of the direction set's random rotation.")
@click.option("--frame", default=None, type=float, help="USD time code (default: the stage's start time).")
@click.option("--device", "wanted", metavar="D", default=None,
              help="Device index or part of its name/driver (default: $RBVK_DEVICE, else lavapipe).")
@click.option("--max-nodes", default=None, type=click.IntRange(min=1),
              help="Cap on the nodes of one tile (forces tiling when lower than a direction needs).")
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write the summary (and per-direction numbers) as JSON, atomically.")
@click.option("--geometry", "bundle_geometry", type=click.Choice(["triangles", "points"]), default="triangles",
              show_default=True, help="Fill the lists from the triangles or from point splats (imperfect ray-bundle "
                                      "tracing, as `rbvk render --bundle-geometry points`).")
@click.option("--splat-points", default=16384, show_default=True, type=click.IntRange(min=1),
              help="With --geometry points: scene points (raised until their discs fit 8 pixels).")
@click.option("--view", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write what the first direction's bundle sees (.png or .exr): each pixel's first surface, "
                   "|n.d| tinted by triangle, black where the ray meets nothing (with points: the splats).")
def bundle(stage: Path, directions: int, resolution: int, seed: int, frame: float | None, wanted: str | None,
           max_nodes: int | None, output: Path | None, bundle_geometry: str, splat_points: int,
           view: Path | None) -> None:
    """Trace ray-bundles through STAGE and report fragment and timing statistics.

    Builds per-pixel fragment lists of the whole scene along each of N stratified
    directions; the summary goes to stdout, progress (on a terminal) and logs to stderr.

    \b
    Examples:
      rbvk bundle examples/cornell_box.usda --directions 16
      rbvk bundle scene.usd -n 256 -r 1024 --device 1 -o bundle.json
      rbvk bundle scene.usd --max-nodes 100000     # force tiling
      rbvk bundle scene.usd -n 1 --geometry points --view splats.png
    """
    from rbvk.bundle.directions import bundle_directions
    from rbvk.usd_io import load_triangles

    if view is not None and view.suffix.lower() not in (".png", ".exr"):
        raise click.UsageError(f"--view {view}: use .png or .exr")
    start = time.perf_counter()
    scene = load_triangles(stage, frame)
    for w in scene.warnings[:MAX_WARNINGS]:
        log.warning("%s", w)
    if len(scene.warnings) > MAX_WARNINGS:
        log.warning("... and %d more scene warnings", len(scene.warnings) - MAX_WARNINGS)
    if not len(scene):
        raise RbvkError(f"{stage}: no visible mesh triangles to trace")
    log.info("loaded %d triangles from %d meshes in %.0f ms", len(scene), len(scene.prim_paths),
             (time.perf_counter() - start) * 1e3)
    dirs = bundle_directions(directions, seed)

    _vk_modules()
    import numpy as np

    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import NODE_NONE, RayBundleTracer
    from rbvk.layouts import BUNDLE_NODE
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device
    from rbvk.vk.memory import Allocation

    stderr = sys.stderr
    progress = stderr.isatty()
    per_direction = []
    with ExitStack() as stack:
        device = Device(wanted, features=("tessellationShader",))
        stack.callback(device.destroy)
        Allocation.reset_peak()
        pool = CommandPool(device, "cli/commands")
        stack.callback(pool.destroy)
        geometry = BundleGeometry(device, pool, scene.triangles)
        stack.callback(geometry.destroy)
        raster = None
        if bundle_geometry == "points":
            from rbvk.passes.bundle_splat import SplatPoints, splat_raster

            splats = SplatPoints.sample(scene.triangles - geometry.center, splat_points,
                                        2 * geometry.radius / resolution, np.random.default_rng(seed))
            raster = splat_raster(splats)
            log.info("%d splat points, disc radius %.3g m", len(splats), splats.radius)
        tracer = RayBundleTracer(device, geometry, resolution, max_nodes=max_nodes, raster=raster)
        stack.callback(tracer.destroy)
        images = []

        t0 = time.perf_counter()
        fragments_so_far = 0
        for k, direction in enumerate(dirs, 1):
            covered = max_list = 0
            readback_ms = 0.0
            for tile in tracer.trace(direction):
                if view is not None and k == 1:
                    from rbvk.bundle.view import first_hit_view

                    images.append((tile.tile, first_hit_view(tile, scene.triangles)))
                r0 = time.perf_counter()
                heads = tracer.heads.read(tracer.commands)[: tile.tile.height, : tile.tile.width]
                covered += int(np.count_nonzero(heads != NODE_NONE))
                readback_ms += (time.perf_counter() - r0) * 1e3
                max_list = max(max_list, tile.max_list)
            st = tracer.stats[-1]
            fragments_so_far += st.fragments
            per_direction.append({
                "direction": [float(x) for x in direction],
                "fragments": int(st.fragments),
                "covered_pixels": covered,
                "max_list_length": int(max_list),
                "tiles": int(st.tiles),
                "counted": bool(st.counted),
                "gpu_ms": {key: float(v) for key, v in st.gpu_ms.items()},
                "wall_ms": float(st.wall_ms),
                "readback_ms": readback_ms,
                "host_ms": max(float(st.host_ms) - readback_ms, 0.0),
            })
            elapsed = time.perf_counter() - t0
            if progress:
                stderr.write(f"\rdirections {k}/{len(dirs)}, elapsed {elapsed:.1f} s, {fragments_so_far} fragments, "
                             f"{elapsed * 1e3 / k:.2f} ms/dir\x1b[K")
                stderr.flush()
            log.debug("direction %d/%d: %d fragments, %d covered pixels, max list %d, %d tiles, gpu %s",
                      k, len(dirs), st.fragments, covered, max_list, st.tiles,
                      {key: round(float(v), 3) for key, v in st.gpu_ms.items()})
        if progress:
            stderr.write("\n")
        capacity = int(tracer.capacity)
        device_name = device.record.name
        peak = int(Allocation.peak_bytes)

    n = len(per_direction)
    gpu_ms: dict[str, float] = {}
    for d in per_direction:
        for key, v in d["gpu_ms"].items():
            gpu_ms[key] = gpu_ms.get(key, 0.0) + v
    total_fragments = sum(d["fragments"] for d in per_direction)
    covered_pixels = sum(d["covered_pixels"] for d in per_direction)
    summary = {
        "rbvk_version": rbvk.__version__,
        "stage": str(stage),
        "triangles": int(len(scene)),
        "meshes": len(scene.prim_paths),
        "bundle_geometry": bundle_geometry,
        "device": device_name,
        "directions": n,
        "resolution": resolution,
        "seed": seed,
        "total_fragments": total_fragments,
        "covered_pixels": covered_pixels,
        "mean_fragments_per_covered_pixel": total_fragments / covered_pixels if covered_pixels else 0.0,
        "max_list_length": max(d["max_list_length"] for d in per_direction),
        "gpu_ms": gpu_ms,
        "host_ms_per_direction": sum(d["host_ms"] for d in per_direction) / n,
        "wall_ms_per_direction": sum(d["wall_ms"] for d in per_direction) / n,
        "readback_ms_per_direction": sum(d["readback_ms"] for d in per_direction) / n,
        "tiles_per_direction_max": max(d["tiles"] for d in per_direction),
        "tiles_total": sum(d["tiles"] for d in per_direction),
        "count_passes": sum(d["counted"] for d in per_direction),
        "node_capacity": capacity,
        "node_buffer_bytes": capacity * BUNDLE_NODE.size,
        "peak_gpu_memory_bytes": peak,
        "scene_warnings": scene.warnings,
        "per_direction": per_direction,
    }
    for line in _summary_lines(summary):
        click.echo(line)
    if output is not None:
        _write_json_atomic(output, summary)
        log.info("wrote %s", output)
    if view is not None:
        from rbvk.render.offline import write_image

        picture = np.zeros((resolution, resolution, 4), np.float32)
        for t, part in images:
            picture[t.y0:t.y0 + t.height, t.x0:t.x0 + t.width] = part
        write_image(view, picture)
        click.echo(f"wrote {view}")


if __name__ == "__main__":  # pragma: no cover
    main()


def _bytes(ctx, param, value):
    if value is None:
        return None
    from rbvk.vk.memory import budget_bytes

    try:
        return budget_bytes(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


def _positive_float(ctx, param, value):
    if value is not None and not (value > 0 and math.isfinite(value)):  # click takes "inf" and "nan"
        raise click.BadParameter("must be a finite number > 0")
    return value


@main.command()
@click.argument("stage", type=click.Path(dir_okay=False, path_type=Path))
@click.option("-o", "--output", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Output layer, .usda, .usdc or .usd (default: STAGE's name with .baked.usda); textures go to "
                   "textures/ beside it, the .usdz of --package beside it too.")
@click.option("--directions", "-n", default=None, type=click.IntRange(min=2),
              help="Most bundle directions: in all with --solver iteration (default 16384), per bounce with "
                   "jacobi (default 4096).")
@click.option("--bundle-res", default=None, type=click.IntRange(1, MAX_BUNDLE_RES),
              help="Bundle resolution R (default: a bundle pixel no larger than a texel).")
@click.option("--texel-size", default=None, type=float, callback=_positive_float,
              help="Light-map texel size in metres (default: 1/128 of the scene's bounding-sphere radius).")
@click.option("--bounces", default=None, type=click.IntRange(min=0),
              help="Bounces of indirect light, exactly (the Jacobi solver); 0: direct light only. Default: every "
                   "bounce (stochastic iteration).")
@click.option("--solver", type=click.Choice(["iteration", "jacobi"]), default=None,
              help="Exchange loop: iteration (stochastic iteration, every bounce in one sweep of directions; the "
                   "default) or jacobi (bounce by bounce; the default with --bounces; without it, until a bounce "
                   "adds < 1 % of the energy).")
@click.option("--sh", type=click.Choice(["0", "1", "2", "auto"]), default="auto", show_default=True,
              help="Light maps: 0 irradiance only, 1 adds SH L1 of incident radiance (4 RGB textures), 2 SH L2 "
                   "(9); auto per material: 0 without a normal map, 1 for a rough normal-mapped one, else 2.")
@click.option("--target-error", default=0.01, show_default=True, type=float, callback=_positive_float,
              help="Stop once the estimated relative RMS error is below this (jacobi: each bounce's).")
@click.option("--time-limit", default=None, type=float, callback=_positive_float, help="Seconds for the whole bake.")
@click.option("--seed", default=0, show_default=True, type=click.IntRange(min=0),  # numpy seeds are >= 0
              help="Seed of the directions' random rotations.")
@click.option("--device", "wanted", metavar="D", default=None, help="Vulkan device index or name (see rbvk info).")
@click.option("--frame", default=None, type=float, help="USD time code (default: the stage's start time).")
@click.option("--max-texels", default=None, type=click.IntRange(min=1024),
              help="Largest light-map atlas baked in one piece (default 2048^2); a vast scene beyond it is "
                   "baked in sectors against a coarse whole-scene solution, one texture set each.")
@click.option("--error-camera", default="all", show_default=True, metavar="all|none|PATH",
              help="Whose view the error estimate (and --target-error) weighs the light map by: all the stage's "
                   "cameras (surface area where it has none), none (surface area), or one camera's path.")
@click.option("--bind", type=click.Choice(BIND_MODES), default="variant", show_default=True,
              help="How the emit-only light-map material is bound: variant (a variant set `lighting` on the root "
                   "prims, baked | live, baked selected), full (for every purpose) or preview (the preview "
                   "purpose only: usdview shows the bake, full-purpose renderers and importers do not).")
@click.option("--package", is_flag=True,
              help="Also write OUT's name with .usdz: the layer, its input and every texture in one file that "
                   "opens from any folder.")
@click.option("--texture-format", type=click.Choice(TEXTURE_FORMATS), default="exr", show_default=True,
              help="exr: scanline half EXRs; tx: tiled, MIP-mapped half EXRs (OpenImageIO make_texture, as "
                   "maketx writes; still named .exr). A PNG preview of the lit map is written either way.")
@click.option("--json", "as_json", is_flag=True,
              help="Print the summary as one JSON object on stdout instead of the summary lines.")
@click.option("--denoise", is_flag=True,
              help="Denoise the light maps (irradiance, SH L0) chart by chart with Intel Open Image Denoise's "
                   "RTLightmap filter, on the CPU; needs the optional package pyoidn (pip install 'rbvk[denoise]'). "
                   "The error estimate stays that of the bake before denoising.")
@click.option("--probes", default="none", show_default=True, metavar="none|auto|SPACING",
              help="Also bake light probes for what moves through the scene: SH L2 of the incident radiance on a "
                   "grid over the scene's bounds, SPACING metres apart (auto: its longest edge / 8), those inside "
                   "geometry dropped; written to the layer as the Points prim /rbvk_light_probes.")
@click.option("--stitch-seams/--no-stitch-seams", default=True, show_default=True,
              help="Make the light maps agree where two charts meet on one surface (two meshes side by side, or "
                   "a mesh the unwrap cut): both sides' texels along the shared edge are solved together so the "
                   "lookups match, as Unity's and Bakery's seam stitching do. Creases and T-junctions are left alone.")
@click.option("--memory-budget", default=None, metavar="BYTES", callback=_bytes,
              help="Device memory the bake may hold at once, in bytes or with a K, M or G suffix (default: 90 % of "
                   "the device's memory): what does not fit falls back as on a smaller device (area-light shadow "
                   "maps at half the edge, bundles traced in tiles, the atlas in sectors), so the peak stays under it.")
@click.option("--resume", is_flag=True,
              help="Continue an interrupted bake from the checkpoint it left beside the output (OUT.checkpoint/); "
                   "refused if the stage, the options or rbvk changed since.")
def bake(stage: Path, output: Path | None, directions: int, bundle_res: int | None, texel_size: float | None,
         bounces: int | None, sh: str, target_error: float, time_limit: float | None, seed: int,
         wanted: str | None, frame: float | None, max_texels: int | None, solver: str | None, bind: str,
         package: bool, texture_format: str, as_json: bool, error_camera: str, denoise: bool,
         probes: str, stitch_seams: bool, memory_budget: int | None, resume: bool) -> None:
    """Bake global illumination of STAGE into light maps and a new USD layer.

    The input is never modified: the new layer sublayers it and holds only overs (the
    light-map UVs `primvars:st1`, `rbvk:lightmap:file` on each mesh, and an emit-only
    light-map material bound as --bind says). Progress goes to stderr: one rewritten
    line on a terminal, in a pipe a line every 30 s ($RBVK_PROGRESS_SECONDS); the
    summary to stdout.

    \b
    Examples:
      rbvk bake examples/cornell_box.usda
      rbvk bake scene.usda -o out/scene.baked.usda --texel-size 0.05 --target-error 0.01
      rbvk bake scene.usda --bounces 2 --directions 512 --device nvidia
      rbvk bake scene.usda -o out/scene.baked.usda --package --json   # out/scene.baked.usdz too
    """
    from rbvk.bake.light_probes import parse_probes
    from rbvk.bake.pipeline import BakeOptions, bake_stage

    try:
        probe_option = parse_probes(probes)
    except RbvkError as exc:
        raise click.BadParameter(str(exc), param_hint="'--probes'") from None
    if not stage.exists():
        raise RbvkError(f"{stage}: no such file")
    if output is not None and output.suffix.lower() not in LAYER_SUFFIXES:
        raise click.BadParameter(f"{output.name}: the layer must be {', '.join(LAYER_SUFFIXES)} (--package writes a "
                                 ".usdz beside it)", param_hint="'-o' / '--output'")
    if solver == "iteration" and bounces:
        raise click.UsageError("--bounces K counts Jacobi bounces: use it with --solver jacobi (stochastic "
                               "iteration carries every bounce)")
    if denoise:
        from rbvk.bake.denoise import DenoiserMissing, load_denoiser

        try:
            load_denoiser()
        except DenoiserMissing as exc:  # a usage error (exit 2): the option cannot be used here
            raise click.UsageError(str(exc)) from None
    _vk_modules()
    options = BakeOptions(output, directions, bundle_res, texel_size, bounces, target_error, time_limit, seed,
                          wanted, frame, sh, max_texels, solver, bind=bind, texture_format=texture_format,
                          package=package, error_camera=error_camera, resume=resume, denoise=denoise,
                          probes=probe_option, stitch_seams=stitch_seams, memory_budget=memory_budget)
    from rbvk.bake.progress import BakeProgressLine

    with BakeProgressLine(sys.stderr) as progress:
        summary = bake_stage(stage, options, progress)
    if as_json:
        click.echo(json.dumps(_bake_json(summary)))
        return
    for path in _bake_outputs(summary):
        click.echo(f"wrote {path}")
    loop = (f"stochastic iteration, {summary.bounces} rounds ({summary.burn_in} burn-in), {summary.directions} "
            f"directions" if summary.solver == "iteration" else
            f"{summary.bounces} bounces, {summary.directions} directions in the last")
    seen = "; ".join(([f"before denoising with {summary.denoised}"] if summary.denoised else [])
                     + ([f"as seen from {', '.join(summary.error_cameras)}"] if summary.error_cameras else []))
    seen = f" ({seen})" if seen else ""
    click.echo(f"baked in {summary.seconds:.1f} s: {loop}, estimated error {summary.error:.2%}{seen}, atlas "
               f"{summary.atlas[0]}x{summary.atlas[1]} ({summary.texels} texels of {summary.texel_size:.3g} m), "
               f"bundles {summary.bundle_res}^2, "
               + (f"{summary.sectors} sectors, " if summary.sectors > 1 else "")
               + f"peak GPU memory {_fmt_bytes(summary.peak_gpu_bytes)} of a {_fmt_bytes(summary.memory_budget)} "
               "budget")
    if summary.probes is not None:
        p = summary.probes
        click.echo(f"light probes: {len(p.positions)} of a {'x'.join(str(n) for n in p.dims)} grid of {p.spacing:.3g} m "
                   f"({p.dropped} dropped: inside geometry or beyond the scene's bounding sphere), estimated error "
                   f"{p.error:.2%}")


def _bake_outputs(summary) -> list[Path]:
    return [summary.output] + list(summary.textures) + ([summary.package] if summary.package else [])


def _bake_json(summary) -> dict:
    """`rbvk bake --json`: the summary lines' figures, the files written and the warnings."""
    loop = ({"rounds": summary.bounces, "burn_in_rounds": summary.burn_in} if summary.solver == "iteration" else
            {"bounces": summary.bounces})
    return {"seconds": summary.seconds, "estimated_error": summary.error,
            "error_cameras": list(summary.error_cameras), "solver": summary.solver, **loop,
            # the estimate is the bake's before denoising; "denoiser" names what denoised it
            "denoised": bool(summary.denoised), "denoiser": summary.denoised,
            "directions": summary.directions, "peak_gpu_bytes": summary.peak_gpu_bytes,
            "memory_budget_bytes": summary.memory_budget, "stage_seconds": dict(summary.stage_seconds),
            "texel_size_m": summary.texel_size, "atlas": list(summary.atlas), "texels": summary.texels,
            "bundle_resolution": summary.bundle_res, "sectors": summary.sectors, "device": summary.device,
            "outputs": [str(p) for p in _bake_outputs(summary)], "warnings": list(summary.warnings),
            "light_probes": None if summary.probes is None else
            {"count": len(summary.probes.positions), "dropped": summary.probes.dropped,
             "spacing_m": summary.probes.spacing, "estimated_error": summary.probes.error}}


@main.command()
@click.argument("stage", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--camera", default="/Camera", show_default=True, help="Path of the UsdGeom.Camera prim.")
@click.option("--width", default=640, show_default=True, type=click.IntRange(min=1))
@click.option("--height", default=480, show_default=True, type=click.IntRange(min=1))
@click.option("-o", "--output", type=click.Path(path_type=Path), default=None,
              help="out.exr (linear) or out.png (clamped sRGB); with --frames, a folder for frame_NNNN files.")
@click.option("--device", "wanted", metavar="D", default=None, help="Vulkan device index or name (see rbvk info).")
@click.option("--frame", default=None, type=float, help="USD time code (with --frames: the first one).")
@click.option("--frames", default=None, type=click.IntRange(min=1),
              help="Render this many frames (time codes --frame, +--time-step, ...) into the -o folder.")
@click.option("--time-step", default=1.0, show_default=True, type=float, help="Time codes between frames.")
@click.option("--format", "fmt", type=click.Choice(["exr", "png"]), default="exr", show_default=True,
              help="Frame files with --frames: linear EXR or tone-mapped sRGB PNG.")
@click.option("--interactive", is_flag=True, help="Open a window (GLFW, Vulkan swapchain); keys below.")
@click.option("--gi", type=click.Choice(["auto", "dynamic"]), default="auto", show_default=True,
              help="auto: a baked stage is shown with its bake, any other lit every frame; dynamic: always "
                   "light every frame (ignore a bake).")
@click.option("--estimator", type=click.Choice(["direct", "vpl", "bidir", "reference"]), default="bidir",
              show_default=True, help="Dynamic lighting: direct (shadow-mapped direct light); vpl (plus "
                                      "VPL indirect light, where the GI passes are in the build); bidir (VPLs "
                                      "and eye subpaths along ray-bundles, combined by MIS); reference "
                                      "(every frame re-randomised and accumulated while nothing moves).")
@click.option("--eye-directions", default=16, show_default=True, type=click.IntRange(1, 64),
              help="bidir: ray-bundle directions (eye subpaths) a frame.")
@click.option("--eye-bundle-res", default=256, show_default=True, type=click.IntRange(min=1),
              help="bidir: resolution R of those bundles (R x R parallel rays).")
@click.option("--eye-bounces", default=None, type=click.IntRange(1, 16), metavar="K",
              help="bidir: bounces of each eye subpath; beyond the first, each continues in a random one of "
                   "the frame's bundles, all kept in memory (more needs --eye-directions >= 2). Default: from "
                   "the scene's area-weighted mean albedo a, the least K whose left-out light a^(K+1) is under "
                   "1 %, at most 8 (the log says which and why).")
@click.option("--bundle-geometry", type=click.Choice(["triangles", "points"]), default="triangles",
              show_default=True, help="bidir: fill those bundles by rasterizing the triangles, or by splatting "
                                      "scene points (the seed's imperfect ray-bundle tracing: discs of 3x the "
                                      "area each point stands for, ~5 % holes).")
@click.option("--splat-points", default=16384, show_default=True, type=click.IntRange(min=1),
              help="bidir with points: scene points, raised where needed so that no disc is wider than 8 bundle "
                   "pixels.")
@click.option("--temporal", type=click.Choice(["on", "off"]), default="on", show_default=True,
              help="Dynamic lighting: the estimator re-randomised every frame; while nothing moves the frames "
                   "accumulate into a running mean (each --frames file the mean so far); when the camera or "
                   "geometry moves, temporal reprojection (history blended with weight 0.85, rejected at "
                   "disocclusions) and the mean starts anew; a light change resets it. off: each frame alone.")
@click.option("--light-samples", default=4, show_default=True, type=click.IntRange(min=1),
              help="Points (each with its shadow map) per rect, disk or cylinder light.")
@click.option("--tonemap", type=click.Choice(["clamp", "aces"]), default="clamp", show_default=True,
              help="Display transform of PNG output and the window: clamp (Blender's Standard) or the ACES "
                   "filmic curve (highlights roll off); EXR stays linear.")
@click.option("--samples", default=None, type=click.IntRange(1, MAX_SAMPLES), metavar="N",
              help=f"Baked stage: samples a pixel (default {DEFAULT_SAMPLES}), a grid over the pixel square "
                   "(sqrt(N) x sqrt(N) for a square N), box-filtered: each pixel is the mean over its area; 1: "
                   "the pixel centre alone.")
@click.option("--tessellation", type=click.Choice(["auto", "off", "phong"]), default="auto", show_default=True,
              help="Dynamic lighting: the G-buffer's tessellation stages for meshes with rbvk:tessellation = "
                   "\"phong\" (Phong tessellation) or a displacement texture (auto); none (off); or Phong "
                   "tessellation of every mesh besides (phong).")
@click.option("--background", type=click.Choice(["dome", "none"]), default="dome", show_default=True,
              help="Where no surface is: the DomeLight along each ray (dome), or black with alpha 0 (none: for "
                   "compositing, or to compare with a renderer that hides emitters).")
def render(stage: Path, camera: str, width: int, height: int, output: Path | None, wanted: str | None,
           frame: float | None, frames: int | None, time_step: float, fmt: str, interactive: bool, gi: str,
           estimator: str, eye_directions: int, eye_bundle_res: int, eye_bounces: int | None, bundle_geometry: str,
           splat_points: int, temporal: str, light_samples: int, samples: int | None, tonemap: str,
           tessellation: str, background: str) -> None:
    """Render a stage from its USD camera.

    A stage written by `rbvk bake` is shown with its baked lighting: each pixel is the
    surface's albedo / pi times its baked irradiance plus emission, times the camera's
    exposure. Any other stage, or --gi dynamic, is lit anew every frame: a G-buffer,
    direct light from every UsdLux light with shadow maps, emission, tone mapping (the
    DomeLight only as unoccluded ambient, with a warning). Where no surface is, the
    DomeLight is the background (its texture along each ray). EXR output is linear, PNG is
    sRGB through --tonemap.

    \b
    Keys in the --interactive window (the title shows per-pass GPU ms):
      {keys}

    \b
    Examples:
      rbvk render examples/cornell_box.baked.usda --camera /Camera -o cornell.png
      rbvk render scene.baked.usda --width 1920 --height 1080 -o frame.exr
      rbvk render examples/cornell_box.usda --frames 4 -o frames/ --format png
      rbvk render examples/cornell_box.usda --interactive
    """
    if not stage.exists():
        raise RbvkError(f"{stage}: no such file")
    if interactive and frames:
        raise click.UsageError("--interactive and --frames: choose one")
    if not interactive:
        if output is None:
            raise click.UsageError("-o/--output is required (a file, or a folder with --frames)")
        if not frames and output.suffix.lower() not in (".exr", ".png"):
            raise click.UsageError(f"-o {output}: use .exr or .png")
        if frames and output.suffix.lower() in (".exr", ".png"):
            raise click.UsageError(f"-o {output}: with --frames, -o names a folder (files frame_NNNN.{fmt})")
    _vk_modules()
    from rbvk.render.dynamic import RenderOptions, check_estimator
    from rbvk.usd_io.bake_layer import has_bake

    baked = gi == "auto" and has_bake(stage)
    if not baked:
        check_estimator(estimator)
        if samples is not None:
            log.warning("%s: --samples applies to a baked stage's render; ignored when lighting every frame", stage)
    options = RenderOptions(width, height, camera, estimator, light_samples, tonemap=tonemap,
                            eye_directions=eye_directions, eye_bundle_res=eye_bundle_res, eye_bounces=eye_bounces,
                            temporal=temporal == "on", tessellation=tessellation, bundle_geometry=bundle_geometry,
                            splat_points=splat_points, background=background == "dome")
    if interactive:
        from rbvk.render.window import run_window

        if baked:
            log.warning("%s: the window lights the stage every frame (its bake is not shown there)", stage)
            check_estimator(estimator)
        run_window(stage, options, frame, wanted)
        return
    if not baked:
        from rbvk.render.dynamic import render_frames

        def progress(i, t, path, gpu_ms, accumulated):
            ms = ", ".join(f"{k} {v:.2f}" for k, v in gpu_ms.items())
            mean = f"; the mean of {accumulated} frames" if accumulated > 1 else ""
            click.echo(f"wrote {path} (time {t if t is not None else 'default'}{mean}; GPU ms: {ms})")

        if frames:
            render_frames(stage, output, frames, options, fmt, frame, time_step, wanted, progress)
        else:
            tmp_dir = Path(tempfile.mkdtemp(prefix=".rbvk-render-", dir=output.parent if output.parent.exists()
                                            else None))
            try:
                [path] = render_frames(stage, tmp_dir, 1, options, output.suffix.lower()[1:], frame, time_step,
                                       wanted)
                output.parent.mkdir(parents=True, exist_ok=True)
                os.replace(path, output)
            finally:
                shutil.rmtree(tmp_dir, ignore_errors=True)
            click.echo(f"wrote {output} ({width}x{height}, lit every frame: direct light with shadow maps)")
        return
    from rbvk.render.offline import render_baked, write_image
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device

    times = [frame] if not frames else [(frame or 0.0) + i * time_step for i in range(frames)]
    samples = DEFAULT_SAMPLES if samples is None else samples
    with Device(wanted, features=("tessellationShader",)) as device, \
            CommandPool(device, "render/commands") as commands:  # tessellation: displaced meshes
        for i, t in enumerate(times):
            path = output if not frames else output / f"frame_{i:04d}.{fmt}"
            write_image(path, render_baked(device, commands, stage, camera, width, height, t, samples,
                                           background == "dome"), tonemap)
            click.echo(f"wrote {path} ({width}x{height}, {samples} sample{'s' * (samples > 1)} a pixel)")


def _with_window_keys(command: click.Command) -> click.Command:
    """The window's key list (written once, in rbvk.render.window) in the command's help."""
    from rbvk.render.window import KEYS

    command.help = command.help.replace("{keys}", KEYS.replace("\n", "\n      "))
    return command


_with_window_keys(render)
