"""The Python API, for pipelines that drive rbvk without its command line (farm tools,
DCC scripts): `rbvk.bake` and `rbvk.render`, the same work as `rbvk bake` and
`rbvk render`, with the results returned instead of printed.

    import rbvk
    summary = rbvk.bake("scene.usda", "out/scene.baked.usda", target_error=0.02, probes="auto",
                        progress=lambda p: print(p.stage, p.directions, p.error))
    image = rbvk.render(summary.output, camera="/Camera", width=512, height=512, output="out/view.exr")

Errors are rbvk.vk.errors.RbvkError (the CLI's `error:` messages: file, prim and
attribute named), TypeError for an unknown keyword.
"""
from __future__ import annotations

import dataclasses
import shutil
import tempfile
from pathlib import Path


def bake(stage, output=None, *, progress=None, **options):
    """Bake `stage` (a path) into light maps and a new layer, `output` (default beside it,
    STEM.baked.usda), as `rbvk bake` does; returns the summary (rbvk.bake.pipeline.
    BakeSummary: output, textures, seconds, directions, error, probes, warnings, ...).
    `options` are rbvk.bake.pipeline.BakeOptions' fields (the CLI's options: directions,
    bundle_res, texel_size, bounces, target_error, time_limit, seed, device, frame, sh,
    max_texels, solver, error_camera, bind, texture_format, package, resume, denoise,
    probes ("auto" or a spacing in metres), stitch_seams, memory_budget (bytes, or "512M")).
    `progress(BakeProgress)` is called after every exchange batch (stage, bounce or round,
    directions, error, elapsed seconds)."""
    from .bake.light_probes import parse_probes
    from .bake.pipeline import BakeOptions, bake_stage
    from .vk.errors import RbvkError

    known = {f.name for f in dataclasses.fields(BakeOptions)} - {"output"}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(f"rbvk.bake: unknown option {', '.join(unknown)} (options: {', '.join(sorted(known))})")
    if options.get("probes") is not None:  # "auto", "none" or a spacing (a number or its text)
        options["probes"] = parse_probes(str(options["probes"]))
    if options.get("memory_budget") is not None:  # bytes, or their text with a K, M or G suffix
        from .vk.memory import budget_bytes

        try:
            options["memory_budget"] = budget_bytes(options["memory_budget"])
        except ValueError as exc:
            raise RbvkError(f"rbvk.bake: memory_budget: {exc}") from None
    stage = Path(stage)
    if not stage.exists():
        raise RbvkError(f"{stage}: no such file")
    return bake_stage(stage, BakeOptions(output=None if output is None else Path(output), **options), progress)


def render(stage, camera: str = "/Camera", width: int = 640, height: int = 480, output=None, *, frame=None,
           samples: int | None = None, device: str | None = None, tonemap: str = "clamp", background: bool = True):
    """(height, width, 4) linear RGBA of `stage` seen from `camera`, as `rbvk render` does:
    a stage that holds a bake by its light maps (`samples` a pixel, default
    rbvk.render.pixel_samples.DEFAULT_SAMPLES; meshes it did not bake by its light
    probes), any other lit every frame; written to `output` (.exr linear, .png through
    `tonemap`) when given. `background`: the DomeLight where no surface is seen."""
    from .render.offline import write_image
    from .usd_io.bake_layer import has_bake

    stage = Path(stage)
    if has_bake(stage):
        from .render.offline import render_baked
        from .render.pixel_samples import DEFAULT_SAMPLES
        from .vk.commands import CommandPool
        from .vk.device import Device

        with Device(device, features=("tessellationShader",)) as dev, CommandPool(dev, "render/commands") as cmds:
            image = render_baked(dev, cmds, stage, camera, width, height, frame,
                                 DEFAULT_SAMPLES if samples is None else samples, background)
    else:
        image = _render_dynamic(stage, camera, width, height, frame, device, tonemap, background)
    if output is not None:
        write_image(Path(output), image, tonemap)
    return image


def _render_dynamic(stage: Path, camera: str, width: int, height: int, frame, device, tonemap: str,
                    background: bool):
    """One frame of the every-frame lighting (rbvk.render.dynamic), read back linear."""
    from .bake.textures import read_exr
    from .render.dynamic import RenderOptions, render_frames

    options = RenderOptions(width, height, camera, tonemap=tonemap, background=background)
    folder = Path(tempfile.mkdtemp(prefix=".rbvk-render-"))
    try:
        [path] = render_frames(stage, folder, 1, options, "exr", frame, 1.0, device)
        return read_exr(Path(path))
    finally:
        shutil.rmtree(folder, ignore_errors=True)


__all__ = ["bake", "render"]
