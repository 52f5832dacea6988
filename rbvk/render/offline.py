"""`rbvk render` of a baked stage: the USD camera's view lit by the light maps.

Stages, in order: **scene** (triangles, materials, the bake's `primvars:st1` and
`rbvk:lightmap:file`, and any SH maps `rbvk:lightmap:sh:*`; meshes the bake did not bake
lit by its light probes, rbvk.render.probe_lighting), **camera** (usd_io.camera),
**raster** (depth-tested, one draw; each fragment is albedo / pi * E + emission, times
the camera exposure, where E is the irradiance map at st1 or, for a mesh with SH light
maps, their cosine-lobe convolution at the fragment's normal, with textured albedo and
emission looked up per pixel at their st; opacity: a cutout discards fragments below
opacityThreshold, a partial opacity is hashed alpha, glsl/passes/render_lightmap.frag)
and **read back** the linear image.

**Samples a pixel** (`samples`, `rbvk render --samples`, default DEFAULT_SAMPLES): the
raster is repeated with the projection shifted by each sub-pixel offset of
`pixel_samples` (clip x, y moved by the offset from the pixel centre, so the pixel's one
raster sample lands on it; Vulkan's framebuffer convention, which the camera's
world-to-clip follows: pixel (i, j) is the square [i, i + 1] x [j, j + 1], centre at
+0.5, y down) and the read-back images are averaged on the host (one colour image on the
GPU and one float64 sum on the host, whatever the count): a box filter over the pixel
square, so each pixel estimates the pixel-area integral a box-filtered path tracer's
pixel does. One sample is the pixel centre, exactly the single-sample raster. Each
sample's texture lookups are filtered over its own share of the pixel and its hashed
alpha is seeded by its index, so the mean is the pixel's texture mean and alpha blend.

Displaced meshes (rbvk.bake.displacement, as the bake reads them) go through the
tessellation stages with the bake's functions (glsl/include/tessellation.glsl), at a
level where a micro-triangle is no larger than a pixel where the surface is nearest (the
pixel's, not a sample's: on lavapipe, levels from 34 up drop fragments).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import vulkan as vk

from ..layouts import RENDER_BINDINGS, RENDER_PUSH
from ..bake.staging import place
from ..vk import buffer as buf
from ..vk.buffer import Buffer
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.errors import RbvkError
from ..vk.image import COLOR_ATTACHMENT, DEPTH_ATTACHMENT, SAMPLED, TRANSFER_DST, TRANSFER_SRC, Image, Sampler
from ..vk.pipeline import Framebuffer, GraphicsPipeline, PipelineLayout, RenderPass
from .pixel_samples import DEFAULT_SAMPLES, pixel_samples, sample_grid, shifted_projection
from .probe_lighting import load_probe_field

COLOR = vk.VK_FORMAT_R32G32B32A32_SFLOAT
DEPTH = vk.VK_FORMAT_D32_SFLOAT


def baked_scene(path: Path, frame=None):
    """(triangles, per-corner atlas uvs (T, 3, 2) in sampler coordinates, albedo (T, 3),
    emission (T, 3), irradiance atlas (H, W, 3), SHMaps, PackedTextures of the textured
    inputs, Displacement or None) of a stage written by `rbvk bake`. A bake in sectors has
    one atlas per sector: they are placed side by side in one image (and so are their SH
    maps) and each mesh's uvs moved to its own."""
    from pxr import UsdGeom

    from ..bake.displacement import load_displacement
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
    displacement = load_displacement(stage, scene, materials, frame, warnings)
    packed = pack_textures(scene, materials, stage, warnings, frame)
    uvs = np.zeros((len(scene.triangles), 3, 2))
    texture_of = np.zeros(len(scene.triangles), np.int64)
    textures: dict[str, int] = {}
    sh = SHMaps(np.zeros(len(scene.triangles), np.int32))
    field_ = load_probe_field(stage)
    probe_lit = np.zeros(len(scene.triangles), bool)  # meshes the bake did not bake, lit by its light probes
    for i, prim_path in enumerate(scene.prim_paths):
        sel = scene.tri_prim == i
        prim = stage.GetPrimAtPath(prim_path)
        st1 = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st1")
        attr = prim.GetAttribute("rbvk:lightmap:file")
        if (not st1 or not attr or attr.Get() is None) and field_ is not None:
            probe_lit |= sel
            continue
        if not st1 or not attr or attr.Get() is None:
            raise RbvkError(f"{path}: {prim_path}: primvars:st1 / rbvk:lightmap:file: not baked (run rbvk bake), "
                            "and no light probes to light it by (rbvk bake --probes)")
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
        sh.add(prim, sel, texture_of[sel][0] if sel.any() else 0)
    images = [read_exr(Path(t))[..., :3] for t in textures]
    if probe_lit.any():  # one more light map, of their own, lit by the probes where they are now
        from .probe_lighting import probe_lit_atlas

        uvs[probe_lit], lit = probe_lit_atlas(scene.triangles[probe_lit], scene.tri_prim[probe_lit], field_)
        texture_of[probe_lit] = len(images)
        images.append(lit)
    images = images or [np.zeros((1, 1, 3))]
    width, height = sum(im.shape[1] for im in images), max(im.shape[0] for im in images)
    atlas = np.zeros((height, width, 3))
    x0 = 0
    for k, im in enumerate(images):
        atlas[:im.shape[0], x0:x0 + im.shape[1]] = im
        sh.place(k, x0, im.shape[:2], atlas.shape[:2])
        sel = texture_of == k
        uvs[sel] = (uvs[sel] * [im.shape[1], im.shape[0]] + [x0, 0]) / [width, height]
        x0 += im.shape[1]
    return scene.triangles, uvs, albedo, emission, atlas, sh, packed, displacement


@dataclass
class SHMaps:
    """The SH light maps of a bake: per triangle the order of its mesh's maps (0: the
    irradiance map), and per coefficient one map laid out as the irradiance atlas."""

    tri_order: np.ndarray  # (T,) int
    files: dict[int, list[str]] = field(default_factory=dict)  # per irradiance texture: its maps, in order
    maps: list[np.ndarray] = field(default_factory=list)  # per coefficient (H, W, 3)

    def add(self, prim, sel: np.ndarray, texture: int) -> None:
        from ..bake.sh_maps import SH_NAMES, coefficients

        attr = prim.GetAttribute("rbvk:lightmap:shOrder")
        order = int(attr.Get()) if attr and attr.Get() is not None else 0
        files = []
        for name in SH_NAMES[:coefficients(order) if order else 0]:
            a = prim.GetAttribute(f"rbvk:lightmap:sh:{name}")
            if not a or a.Get() is None or not a.Get().resolvedPath:
                raise RbvkError(f"{prim.GetStage().GetRootLayer().identifier}: {prim.GetPath()}: "
                                f"rbvk:lightmap:sh:{name}: missing or unresolvable (shOrder {order})")
            files.append(a.Get().resolvedPath)
        known = self.files.get(texture, [])
        if files[:len(known)] != known[:len(files)]:
            raise RbvkError(f"{prim.GetPath()}: rbvk:lightmap:sh:*: not the SH maps of its atlas's other meshes")
        self.files[texture] = max(known, files, key=len)
        self.tri_order[sel] = order

    def place(self, texture: int, x0: int, size: tuple[int, int], atlas_size: tuple[int, int]) -> None:
        """Put irradiance texture `texture`'s SH maps at column x0 of the composed atlas."""
        from ..bake.textures import read_exr

        files = self.files.get(texture, [])
        while len(self.maps) < len(files):
            self.maps.append(np.zeros(atlas_size + (3,)))
        for k, f in enumerate(files):
            im = read_exr(Path(f))[..., :3]
            if im.shape[:2] != tuple(size):
                raise RbvkError(f"{f}: {im.shape[1]}x{im.shape[0]}: not the size of its irradiance map")
            self.maps[k][:size[0], x0:x0 + size[1]] = im

    def grid(self, commands, device):
        """The coefficient maps side by side in one RGBA float image (3 columns), and
        (columns, rows); (None, (1, 1)) when there are none."""
        if not self.maps:
            return None, (1, 1)
        cols, rows = min(3, len(self.maps)), -(-len(self.maps) // 3)
        h, w = self.maps[0].shape[:2]
        pixels = np.zeros((rows * h, cols * w, 4), np.float32)
        for k, m in enumerate(self.maps):
            r, c = divmod(k, cols)
            pixels[r * h:(r + 1) * h, c * w:(c + 1) * w, :3] = m
        image = Image(device, pixels.shape[1], pixels.shape[0], COLOR, SAMPLED | TRANSFER_DST, "render/sh")
        image.upload(commands, pixels)
        return image, (cols, rows)


def check_image_size(device, width: int, height: int) -> None:
    """Refuse, before anything is allocated, an image larger than the device's largest
    framebuffer (else the validation layer and an out-of-memory error come first)."""
    lim = device.limits
    most_w = min(lim["maxFramebufferWidth"], lim["maxImageDimension2D"])
    most_h = min(lim["maxFramebufferHeight"], lim["maxImageDimension2D"])
    if width > most_w or height > most_h:
        raise RbvkError(f"--width {width} --height {height}: larger than the largest image {device.record.name} "
                        f"renders ({most_w} x {most_h})")


def render_baked(device, commands, path: Path, camera: str, width: int, height: int, frame=None,
                 samples: int = DEFAULT_SAMPLES, background: bool = True) -> np.ndarray:
    """(height, width, 4) linear RGBA of the baked stage seen from `camera`, each pixel
    the mean of `samples` sub-pixel samples (`pixel_samples`; alpha: the covered
    fraction), the DomeLight behind the surfaces (rbvk.render.dome_background) unless
    `background` is False (black)."""
    from ..usd_io.camera import load_camera
    from ..usd_io.common import open_stage
    from ..usd_io.lights import load_lights
    from .dome_background import stage_dome

    scene = baked_scene(path, frame)
    stage, _ = open_stage(path)
    return draw_lightmap(device, commands, scene, load_camera(stage, camera, width, height, frame), width,
                         height, samples, background=stage_dome(load_lights(stage, frame)) if background else None)


def draw_lightmap(device, commands, scene: tuple, view, width: int, height: int,
                  samples: int = DEFAULT_SAMPLES, background=None) -> np.ndarray:
    """(height, width, 4) linear RGBA of `scene` (baked_scene's tuple: triangles, atlas
    uvs, albedo, emission, irradiance atlas, SHMaps, PackedTextures, Displacement or
    None) seen through `view` (its world_to_clip, exposure and position), each pixel the
    mean of `samples` sub-pixel samples: what `rbvk render` draws, and what the bake's
    view weights (rbvk.bake.view_weights) look up. `background`
    (rbvk.render.dome_background.DomeBackground, or None: black) is what each sample
    that no fragment covers shows; alpha stays the covered fraction."""
    from ..bundle.geometry import draw_ranges

    check_image_size(device, width, height)
    offsets = pixel_samples(samples)
    share = 1.0 / np.asarray(sample_grid(samples), np.float64)
    tris, uvs, albedo, emission, irradiance, sh, packed, displacement = scene
    mask = displacement.mask(len(tris)) if displacement is not None else np.zeros(len(tris), bool)
    if mask.any() and not device.has_tessellation:
        raise RbvkError(f"{device.record.name}: the scene has displacement but the device lacks tessellationShader")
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
                           ("s_triangle_textures", packed.triangle_textures), ("s_triangle_opacity", packed.opacity),
                           ("s_triangle_tangents", packed.tangents)):
            b = keep(Buffer(device, max(data.nbytes, 64), buf.STORAGE | buf.TRANSFER_DST, f"render/{name[2:]}"))
            if data.nbytes:
                b.upload(commands, np.ascontiguousarray(data))
            dset.write(name, b)
        sh_image, sh_grid = sh.grid(commands, device)
        dset.write("u_sh", tex if sh_image is None else keep(sh_image), sampler)  # L0: a stand-in, never read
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
                                                     [3, 2, 3, 3, 4, 2, 2, 2, 2], "render/lightmap"))
        if mask.any():  # only a displaced scene builds the tessellation pipeline
            pipelines[True] = keep(GraphicsPipeline(
                device, layout, render_pass, ["passes/render_lightmap_tess.vert", "passes/render_lightmap.tesc",
                                              "passes/render_lightmap.tese", "passes/render_lightmap.frag"],
                [3, 2, 3, 3, 4, 2, 2, 2, 2, 3, 2], "render/lightmap_tess", patch_vertices=3))
        streams = []
        normal = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
        normal_order = np.concatenate([normal, sh.tri_order[:, None]], axis=1)  # the face's, as the bake's texels
        per_corner = [("positions", tris), ("uvs", uvs), ("albedo", np.repeat(albedo[:, None], 3, 1)),
                      ("emission", np.repeat(emission[:, None], 3, 1)),
                      ("normal_order", np.repeat(normal_order[:, None], 3, 1)),
                      ("albedo_st", packed.albedo_st), ("emission_st", packed.emission_st),
                      ("opacity_st", packed.opacity_st), ("normal_st", packed.normal_st)]
        if mask.any():
            per_corner += [("normals", displacement.normals[mask]), ("height_uvs", displacement.uvs[mask])]
        for name, data in per_corner:
            data32 = np.ascontiguousarray(data, np.float32)
            b = keep(Buffer(device, max(data32.nbytes, 16), buf.VERTEX | buf.TRANSFER_DST, f"render/{name}"))
            if data32.size:
                b.upload(commands, data32)
            streams.append(b)
        push = RENDER_PUSH.zeros()
        push["exposure"][0] = view.exposure
        push["sh_grid"] = [int(sh.tri_order.max(initial=0)), *sh_grid, 0]
        if mask.any():
            level = render_tess_level(view, height, tris, displacement, mask, device.limits)
            push["tessellation"][:3] = level, displacement.phong_alpha, displacement.scale
        push["pixel_sample"][:2] = share
        total = None
        for k, offset in enumerate(offsets):
            push["row0"], push["row1"], push["row2"], push["row3"] = shifted_projection(view.world_to_clip, offset,
                                                                                        width, height)
            push["pixel_sample"][2] = k
            with commands.one_shot("render/draw") as cmd:
                fb.begin(cmd)
                layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_GRAPHICS, dset)
                layout.push(cmd, push)
                for run in ranges:
                    pipelines[run.displaced].bind(cmd)
                    # each run's rows: per-triangle streams at its start, displaced ones at its compact row
                    starts = [36 * run.start, 24 * run.start, 36 * run.start, 36 * run.start, 48 * run.start,
                              24 * run.start, 24 * run.start, 24 * run.start, 24 * run.start]
                    if run.displaced:
                        starts += [36 * run.first_displaced, 24 * run.first_displaced]
                    vk.vkCmdBindVertexBuffers(cmd, 0, len(starts), [s.handle for s in streams[:len(starts)]],
                                              starts)
                    vk.vkCmdDraw(cmd, 3 * run.count, 1, 0, 0)
                fb.end(cmd)
            color.layout = vk.VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL  # the render pass's final layout
            image = color.read(commands)
            if background is not None:
                image = _behind(image, background, view, offset)
            if samples == 1:
                return image
            total = image.astype(np.float64) if total is None else total + image
        return (total / samples).astype(np.float32)
    finally:
        for r in reversed(owned):
            r.destroy()


def _behind(image: np.ndarray, background, view, offset) -> np.ndarray:
    """One sample's image with `background` along the camera ray of each uncovered (or,
    under hashed alpha, partly covered) pixel, times the exposure, weighted by 1 - alpha."""
    from .dome_background import camera_rays

    rows, cols = np.nonzero(image[..., 3] < 1.0)
    if len(rows):
        height, width = image.shape[:2]
        rays = camera_rays(view.world_to_clip, view.position, width, height, offset, (rows, cols))
        image = image.copy()
        image[rows, cols, :3] += ((1.0 - image[rows, cols, 3:]) * background.along(rays) * view.exposure)
    return image


def render_tess_level(view, height: int, triangles, displacement, mask, limits) -> float:
    """The bake's level (rbvk.bundle.tessellation.surface_level) with the render's pixel
    where the tessellated triangles come nearest the camera in place of the bundle's."""
    from ..bundle.tessellation import camera_pixel_size, surface_level

    corners = triangles[mask]
    pixel = camera_pixel_size(corners, view.position, view.world_to_clip, height)
    level, _ = surface_level(corners, np.asarray(displacement.normals)[mask], displacement.uvs[mask], displacement,
                             pixel, float(limits["maxTessellationGenerationLevel"]))
    return level


def write_image(path: Path, image: np.ndarray, tonemap: str = "clamp") -> None:
    """Linear half EXR, or (for .png) the sRGB encoding of the linear values through
    the `tonemap` display transform (rbvk.render.tonemap)."""
    from ..bake.textures import write_exr
    from .tonemap import srgb_encode
    from .tonemap import tonemap as display

    path = Path(path)
    if path.suffix.lower() == ".exr":
        write_exr(path, image, {"rbvk:quantity": "outgoing radiance (UsdLux units) x camera exposure"})
        return
    write_png(path, np.round(srgb_encode(display(image[..., :3], tonemap)) * 255))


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
    place(tmp, path)
