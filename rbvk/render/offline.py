"""`rbvk render` of a baked stage: the USD camera's view lit by the light maps.

Stages, in order: **scene** (triangles, materials, the bake's `primvars:st1` and
`rbvk:lightmap:file`), **camera** (usd_io.camera), **raster** (depth-tested, one
draw; each fragment is albedo / pi * E(st1) + emission, times the camera exposure, with
textured albedo and emission looked up per pixel at their st) and **read back** the
linear image.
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
    emission (T, 3), irradiance atlas (H, W, 3), PackedTextures of the textured inputs) of
    a stage written by `rbvk bake`. A bake in sectors has one atlas per sector: they are
    placed side by side in one image and each mesh's uvs moved to its own."""
    from pxr import UsdGeom

    from ..bake.pipeline import surface_constants
    from ..bake.texel_materials import pack_textures
    from ..bake.textures import read_exr
    from ..usd_io.common import open_stage
    from ..usd_io.materials import load_materials
    from ..usd_io.mesh import load_triangles

    stage, _ = open_stage(path)
    scene = load_triangles(stage, frame)
    warnings: list[str] = []
    materials = load_materials(stage, scene.prim_paths, frame)
    albedo, emission, _ = surface_constants(scene, materials, warnings)
    packed = pack_textures(scene, materials, stage, warnings, frame)
    uvs = np.zeros((len(scene.triangles), 3, 2))
    texture_of = np.zeros(len(scene.triangles), np.int64)
    textures: dict[str, int] = {}
    for i, prim_path in enumerate(scene.prim_paths):
        sel = scene.tri_prim == i
        prim = stage.GetPrimAtPath(prim_path)
        st1 = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st1")
        attr = prim.GetAttribute("rbvk:lightmap:file")
        if not st1 or not attr or attr.Get() is None:
            raise RbvkError(f"{path}: {prim_path}: primvars:st1 / rbvk:lightmap:file: not baked (run rbvk bake)")
        resolved = attr.Get().resolvedPath
        if not resolved:
            raise RbvkError(f"{path}: {prim_path}: rbvk:lightmap:file: {attr.Get().path} does not resolve")
        values = np.asarray(st1.Get(), dtype=np.float64)
        corner = values[scene.tri_corners[sel]]
        if i in scene.prim_instancer and scene.tri_instance is not None:
            # point instances: the prototype's st1 scaled and offset per instance
            so = UsdGeom.PrimvarsAPI(stage.GetPrimAtPath(scene.prim_instancer[i])).GetPrimvar(
                "rbvk:lightmapScaleOffset")
            if not so or so.Get() is None:
                raise RbvkError(f"{path}: {scene.prim_instancer[i]}: primvars:rbvk:lightmapScaleOffset: not baked")
            per = np.asarray(so.Get(), np.float64)[scene.tri_instance[sel]][:, None, :]
            corner = corner * per[..., :2] + per[..., 2:]
        uvs[sel] = np.stack([corner[..., 0], 1.0 - corner[..., 1]], axis=-1)  # st (0,0) is the lower left
        texture_of[sel] = textures.setdefault(resolved, len(textures))
    images = [read_exr(Path(t))[..., :3] for t in textures] or [np.zeros((1, 1, 3))]
    width, height = sum(im.shape[1] for im in images), max(im.shape[0] for im in images)
    atlas = np.zeros((height, width, 3))
    x0 = 0
    for k, im in enumerate(images):
        atlas[:im.shape[0], x0:x0 + im.shape[1]] = im
        sel = texture_of == k
        uvs[sel] = (uvs[sel] * [im.shape[1], im.shape[0]] + [x0, 0]) / [width, height]
        x0 += im.shape[1]
    return scene.triangles, uvs, albedo, emission, atlas, packed


def render_baked(device, commands, path: Path, camera: str, width: int, height: int, frame=None) -> np.ndarray:
    """(height, width, 4) linear RGBA of the baked stage seen from `camera`."""
    from ..usd_io.camera import load_camera

    tris, uvs, albedo, emission, irradiance, packed = baked_scene(path, frame)
    view = load_camera(str(path), camera, width, height, frame)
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
        # material textures (stand-ins of one element where the scene has none: every
        # binding must point at a live buffer)
        for name, data in (("s_material_texels", packed.texels), ("s_material_textures", packed.records),
                           ("s_triangle_textures", packed.triangle_textures)):
            b = keep(Buffer(device, max(data.nbytes, 64), buf.STORAGE | buf.TRANSFER_DST, f"render/{name[2:]}"))
            if data.nbytes:
                b.upload(commands, np.ascontiguousarray(data))
            dset.write(name, b)
        layout = keep(PipelineLayout(device, [set_layout], RENDER_PUSH.size, "render/layout"))
        render_pass = keep(RenderPass(device, "render/pass", depth_format=DEPTH, color_format=COLOR))
        color = keep(Image(device, width, height, COLOR, COLOR_ATTACHMENT | TRANSFER_SRC, "render/color"))
        depth = keep(Image(device, width, height, DEPTH, DEPTH_ATTACHMENT, "render/depth"))
        fb = keep(Framebuffer(render_pass, width, height, "render/fb", depth=depth, color=color))
        pipeline = keep(GraphicsPipeline(device, layout, render_pass,
                                         ["passes/render_lightmap.vert", "passes/render_lightmap.frag"],
                                         [3, 2, 3, 3, 2, 2], "render/lightmap"))
        streams = []
        for name, data in (("positions", tris), ("uvs", uvs), ("albedo", np.repeat(albedo[:, None], 3, 1)),
                           ("emission", np.repeat(emission[:, None], 3, 1)), ("albedo_st", packed.albedo_st),
                           ("emission_st", packed.emission_st)):
            data32 = np.ascontiguousarray(data, np.float32)
            b = keep(Buffer(device, max(data32.nbytes, 16), buf.VERTEX | buf.TRANSFER_DST, f"render/{name}"))
            if data32.size:
                b.upload(commands, data32)
            streams.append(b)
        push = RENDER_PUSH.zeros()
        push["row0"], push["row1"], push["row2"], push["row3"] = view.world_to_clip
        push["exposure"][0] = view.exposure
        with commands.one_shot("render/draw") as cmd:
            fb.begin(cmd)
            pipeline.bind(cmd)
            layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, dset)
            layout.push(cmd, push)
            if len(tris):
                vk.vkCmdBindVertexBuffers(cmd, 0, len(streams), [s.handle for s in streams], [0] * len(streams))
                vk.vkCmdDraw(cmd, 3 * len(tris), 1, 0, 0)
            fb.end(cmd)
        color.layout = vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL  # the render pass's final layout
        return color.read(commands)
    finally:
        for r in reversed(owned):
            r.destroy()


def write_image(path: Path, image: np.ndarray) -> None:
    """Linear half EXR, or (for .png) the clamped sRGB encoding of the linear values."""
    from ..bake.textures import write_exr

    path = Path(path)
    if path.suffix.lower() == ".exr":
        write_exr(path, image, {"rbvk:quantity": "outgoing radiance (UsdLux units) x camera exposure"})
        return
    lin = np.clip(image[..., :3], 0.0, 1.0)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055)
    write_png(path, np.round(srgb * 255))


def write_png(path: Path, srgb8: np.ndarray) -> None:
    """(H, W, 3+) sRGB-encoded 8-bit values as an RGB PNG, written atomically."""
    import os

    import OpenImageIO as oiio

    path = Path(path)
    pixels = np.ascontiguousarray(srgb8[..., :3], np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    out = oiio.ImageOutput.create(str(tmp))
    spec = oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, oiio.UINT8)
    if out is None or not out.open(str(tmp), spec) or not out.write_image(pixels):
        raise OSError(f"cannot write {path}: {oiio.geterror()}")
    out.close()
    os.replace(tmp, path)
