"""`rbvk render` of a baked stage: the USD camera's view lit by the light maps.

Stages, in order: **scene** (triangles, materials, the bake's `primvars:st1` and
`rbvk:lightmap:file`), **camera** (usd_io.camera), **raster** (depth-tested, one
draw per run of plain or displaced triangles; each fragment is albedo / pi * E(st1) +
emission, times the camera exposure) and **read back** the linear image.

Displaced meshes (rbvk.bake.displacement, as the bake reads them) go through the
tessellation stages with the bake's functions (glsl/include/tessellation.glsl), at a
level where a micro-triangle is no larger than a pixel where the surface is nearest.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import vulkan as vk

from ..layouts import RENDER_BINDINGS, RENDER_PUSH
from ..vk import buffer as buf
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.errors import RbvkError
from ..vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, SAMPLED, TRANSFER_DST, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import Framebuffer, GraphicsPipeline, PipelineLayout, RenderPass

COLOR = vk.VK_FORMAT_R32G32B32A32_SFLOAT
DEPTH = vk.VK_FORMAT_D32_SFLOAT


def baked_scene(path: Path, frame=None):
    """(triangles, per-corner atlas uvs (T, 3, 2) in sampler coordinates, albedo (T, 3),
    emission (T, 3), irradiance texture path, Displacement or None) of a stage written
    by `rbvk bake`."""
    from pxr import UsdGeom

    from ..bake.displacement import load_displacement
    from ..bake.pipeline import surface_constants
    from ..usd_io.common import open_stage
    from ..usd_io.materials import load_materials
    from ..usd_io.mesh import load_triangles

    stage, _ = open_stage(path)
    scene = load_triangles(stage, frame)
    warnings: list[str] = []
    materials = load_materials(stage, scene.prim_paths, frame)
    albedo, emission, _ = surface_constants(scene, materials, warnings)
    displacement = load_displacement(stage, scene, materials, frame, warnings)
    uvs = np.zeros((len(scene.triangles), 3, 2))
    textures = set()
    for i, prim_path in enumerate(scene.prim_paths):
        sel = scene.tri_prim == i
        prim = stage.GetPrimAtPath(prim_path)
        st1 = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st1")
        attr = prim.GetAttribute("rbvk:lightmap:file")
        if not st1 or not attr or attr.Get() is None:
            raise RbvkError(f"{path}: {prim_path}: primvars:st1 / rbvk:lightmap:file: not baked (run rbvk bake)")
        values = np.asarray(st1.Get(), dtype=np.float64)
        corner = values[scene.tri_corners[sel]]
        uvs[sel] = np.stack([corner[..., 0], 1.0 - corner[..., 1]], axis=-1)  # st (0,0) is the lower left
        textures.add(attr.Get().resolvedPath)
    if len(textures) != 1 or not next(iter(textures)):
        raise RbvkError(f"{path}: rbvk:lightmap:file: expected one resolvable light-map atlas, found {textures}")
    return scene.triangles, uvs, albedo, emission, next(iter(textures)), displacement


def render_baked(device, commands, path: Path, camera: str, width: int, height: int, frame=None) -> np.ndarray:
    """(height, width, 4) linear RGBA of the baked stage seen from `camera`."""
    from ..bake.textures import read_exr
    from ..usd_io.camera import load_camera

    from ..bundle.geometry import draw_ranges

    tris, uvs, albedo, emission, texture, displacement = baked_scene(path, frame)
    mask = displacement.mask(len(tris)) if displacement is not None else np.zeros(len(tris), bool)
    if mask.any() and not device.has_tessellation:
        raise RbvkError(f"{device.record.name}: the scene has displacement but the device lacks tessellationShader")
    view = load_camera(str(path), camera, width, height, frame)
    irradiance = read_exr(Path(texture))
    rgba = np.concatenate([irradiance[..., :3], np.ones(irradiance.shape[:2] + (1,))], axis=2).astype(np.float32)
    owned = []
    try:
        def keep(r):
            owned.append(r)
            return r

        tex = keep(Image(device, rgba.shape[1], rgba.shape[0], COLOR, SAMPLED | TRANSFER_DST, "render/irradiance"))
        tex.upload(commands, rgba)
        sampler = keep(Sampler(device, "render/linear"))
        set_layout = keep(DescriptorSetLayout(device, RENDER_BINDINGS))
        dset = keep(DescriptorSet(set_layout, "render/descriptors"))
        dset.write("u_irradiance", tex, sampler)
        layout = keep(PipelineLayout(device, [set_layout], RENDER_PUSH.size, "render/layout"))
        render_pass = keep(RenderPass(device, "render/pass", depth_format=DEPTH, color_format=COLOR))
        color = keep(Image(device, width, height, COLOR, COLOR_ATTACHMENT | TRANSFER_SRC, "render/color"))
        depth = keep(Image(device, width, height, DEPTH, DEPTH_ATTACHMENT, "render/depth"))
        fb = keep(Framebuffer(render_pass, width, height, "render/fb", depth=depth, color=color))
        heights = displacement.height_map if mask.any() else np.zeros((1, 1))
        hmap = keep(Image(device, heights.shape[1], heights.shape[0], vk.VK_FORMAT_R32_SFLOAT, SAMPLED | TRANSFER_DST,
                          "render/height_map"))  # 1 x 1 stand-in without displacement (every binding is read)
        hmap.upload(commands, np.asarray(heights, np.float32))
        dset.write("u_displacement_heights", hmap, sampler)
        ranges = draw_ranges(mask)
        pipelines = {}
        if not mask.all():
            pipelines[False] = keep(GraphicsPipeline(device, layout, render_pass,
                                                     ["passes/render_lightmap.vert", "passes/render_lightmap.frag"],
                                                     [3, 2, 3, 3], "render/lightmap"))
        if mask.any():  # only a displaced scene builds the tessellation pipeline
            pipelines[True] = keep(GraphicsPipeline(
                device, layout, render_pass, ["passes/render_lightmap_tess.vert", "passes/render_lightmap.tesc",
                                              "passes/render_lightmap.tese", "passes/render_lightmap.frag"],
                [3, 2, 3, 3, 3, 2], "render/lightmap_tess", patch_vertices=3))
        streams = []
        per_corner = [("positions", tris), ("uvs", uvs), ("albedo", np.repeat(albedo[:, None], 3, 1)),
                      ("emission", np.repeat(emission[:, None], 3, 1))]
        if mask.any():
            per_corner += [("normals", displacement.normals[mask]), ("height_uvs", displacement.uvs[mask])]
        for name, data in per_corner:
            data32 = np.ascontiguousarray(data, np.float32)
            b = keep(Buffer(device, max(data32.nbytes, 16), buf.VERTEX | buf.TRANSFER_DST, f"render/{name}"))
            if data32.size:
                b.upload(commands, data32)
            streams.append(b)
        push = RENDER_PUSH.zeros()
        push["row0"], push["row1"], push["row2"], push["row3"] = view.world_to_clip
        push["exposure"][0] = view.exposure
        if mask.any():
            level = render_tess_level(view, height, tris, displacement, mask, device.limits)
            push["tessellation"][:3] = level, displacement.phong_alpha, displacement.scale
        with commands.one_shot("render/draw") as cmd:
            fb.begin(cmd)
            layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, dset)
            layout.push(cmd, push)
            for run in ranges:
                pipelines[run.displaced].bind(cmd)
                # each run's rows: per-triangle streams at its start, displaced ones at its compact row
                offsets = [36 * run.start, 24 * run.start, 36 * run.start, 36 * run.start]
                if run.displaced:
                    offsets += [36 * run.first_displaced, 24 * run.first_displaced]
                vk.vkCmdBindVertexBuffers(cmd, 0, len(offsets), [s.handle for s in streams[:len(offsets)]], offsets)
                vk.vkCmdDraw(cmd, 3 * run.count, 1, 0, 0)
            fb.end(cmd)
        color.layout = vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL  # the render pass's final layout
        return color.read(commands)
    finally:
        for r in reversed(owned):
            r.destroy()


def render_tess_level(view, height: int, triangles, displacement, mask, limits) -> float:
    """The level at which a displaced micro-triangle is at most one pixel where the
    displaced triangles come nearest the camera (the bake's rule, with the render's
    pixel in place of the bundle's)."""
    from ..bundle.tessellation import tessellation_level

    corners = triangles[mask]
    distance = max(float(np.linalg.norm(corners - np.asarray(view.position), axis=2).min()), 1e-6)
    # the clip matrix's y row is P11 times the camera's unit up axis: P11 = 2 / (window
    # height at unit distance), so a pixel at `distance` spans 2 distance / (P11 height)
    p11 = float(np.linalg.norm(view.world_to_clip[1, :3]))
    level, _ = tessellation_level(corners, displacement.uvs[mask], displacement, 2 * distance / (p11 * height),
                                  float(limits["maxTessellationGenerationLevel"]))
    return level


def write_image(path: Path, image: np.ndarray) -> None:
    """Linear half EXR, or (for .png) the clamped sRGB encoding of the linear values."""
    import os

    import OpenImageIO as oiio

    from ..bake.textures import write_exr

    path = Path(path)
    if path.suffix.lower() == ".exr":
        write_exr(path, image, {"rbvk:quantity": "outgoing radiance (UsdLux units) x camera exposure"})
        return
    lin = np.clip(image[..., :3], 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    pixels = np.ascontiguousarray(np.round(srgb * 255), np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    out = oiio.ImageOutput.create(str(tmp))
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.UINT8)
    if out is None or not out.open(str(tmp), spec) or not out.write_image(pixels):
        raise OSError(f"cannot write {path}: {oiio.geterror()}")
    out.close()
    os.replace(tmp, path)
