"""`rbvk bake`: a USD stage in, light maps and a USD layer out.

The stages, in order:

1. **scene**: triangles, materials and lights from the stage (rbvk.usd_io);
2. **layout**: the light-map atlas at the texel size (xatlas charts, texel areas);
3. **transport**: direct light (DistantLights as bundles, area lights by explicit
   sampling with shadow maps), then bounces of radiance exchange on ray-bundles until
   the target error (rbvk.bake.solver);
4. **output**: irradiance and lit-albedo EXRs in `textures/`, and a layer that
   sublayers the input with overs only (rbvk.usd_io.bake_layer).
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger("rbvk.bake")


@dataclass
class BakeOptions:
    output: Path | None = None
    directions: int = 4096
    bundle_res: int | None = None
    texel_size: float | None = None
    bounces: int | None = None
    target_error: float | None = 0.02
    time_limit: float | None = None
    seed: int = 0
    device: str | None = None
    frame: float | None = None
    sh: str = "auto"  # "0", "1" or "auto" (L1 where a material has a normal map)


@dataclass
class BakeSummary:
    output: Path
    textures: list[Path]
    seconds: float
    directions: int
    bounces: int
    error: float
    peak_gpu_bytes: int
    texels: int
    atlas: tuple[int, int]
    bundle_res: int
    texel_size: float
    device: str = ""
    warnings: list[str] = field(default_factory=list)


@dataclass
class Scene:
    path: Path
    triangles: np.ndarray  # (T, 3, 3) metres
    groups: np.ndarray  # (T,) chart group: one per mesh
    albedo: np.ndarray  # (T, 3)
    emission: np.ndarray  # (T, 3) outgoing radiance
    meshes: object  # usd_io SceneTriangles
    dome: np.ndarray  # constant DomeLight radiance
    distant: list  # solver.DistantSource
    area: list  # solver.AreaSource, explicitly sampled
    warnings: list[str]
    dome_texture: np.ndarray | None = None  # lat-long (H, W, 3) that `dome` scales
    dome_world_to_texture: np.ndarray | None = None
    needs_direction: bool = False  # a material has a normal map: SH light maps pay off
    stage: object = None  # the composed input stage (read-only)


def load_scene(path: Path, frame: float | None) -> Scene:
    from ..usd_io.lights import load_lights
    from ..usd_io.materials import load_materials
    from ..usd_io.mesh import load_triangles
    from ..usd_io.light_field import distant_irradiance_exact
    from .light_samples import area_light_source
    from .solver import DistantSource

    from ..usd_io.common import open_stage

    stage, _ = open_stage(path)  # composed once, read by all three loaders
    meshes = load_triangles(stage, frame)
    warnings = list(meshes.warnings)
    materials = load_materials(stage, meshes.prim_paths, frame)
    warnings += materials.warnings
    lights = load_lights(stage, frame)
    warnings += lights.warnings
    albedo, emission, needs_direction = surface_constants(meshes, materials, warnings)
    dome, distant, area, dome_light = np.zeros(3), [], [], None
    for light in lights:
        if light.kind == "dome":
            if dome_light is not None:
                warnings.append(f"{light.path}: a second DomeLight is ignored (only one is baked)")
                continue
            dome_light, dome = light, light.radiance * light.diffuse
            if light.texture_file and light.texture_format not in ("latlong", "automatic", ""):
                warnings.append(f"{light.path}: texture:format {light.texture_format!r} not supported: constant used")
        elif light.kind == "distant":
            e = distant_irradiance_exact(light, -light.axis) * light.diffuse
            distant.append(DistantSource(-light.axis, e, light.angle))
        else:
            source = area_light_source(light)  # None: a black light texture, nothing to transport
            if source is not None:
                area.append(source)
    dome_texture = dome_rows = None
    if dome_light is not None and dome_light.texture_file and dome_light.texture_format in ("latlong", "automatic", ""):
        from ..usd_io.light_field import dome_texture_to_world, load_light_texture

        dome_texture = load_light_texture(dome_light.texture_file)
        dome_rows = np.linalg.inv(dome_texture_to_world(dome_light))
    return Scene(Path(path), meshes.triangles, meshes.tri_prim, albedo, emission, meshes, dome, distant, area,
                 warnings, dome_texture, dome_rows, needs_direction, stage)


def surface_constants(meshes, materials, warnings: list[str]):
    """Per-triangle albedo and emission (T, 3) from each mesh's bound material (the
    spec's 0.18 grey where none is bound), and whether any material has a normal map."""
    n = len(meshes.triangles)
    albedo, emission = np.full((n, 3), 0.18), np.zeros((n, 3))
    needs_direction = False
    for i, prim in enumerate(meshes.prim_paths):
        mat = materials.get(prim)
        if mat is None:
            continue
        sel = meshes.tri_prim == i
        albedo[sel] = _constant(mat.diffuse_color, prim, "diffuseColor", warnings)
        emission[sel] = _constant(mat.emissive_color, prim, "emissiveColor", warnings)
        needs_direction = needs_direction or mat.normal.is_textured
    return albedo, emission, needs_direction


def _constant(inp, prim: str, name: str, warnings: list[str]) -> np.ndarray:
    """A material input as a constant colour; textures are averaged, with a warning."""
    if inp.is_textured:
        from .textures import read_exr

        try:
            pixels = read_exr(Path(inp.texture.file))
            mean = pixels[..., :3].reshape(-1, pixels.shape[-1] if pixels.ndim == 3 else 1)[:, :3].mean(axis=0)
        except OSError:
            mean = np.asarray(inp.value, float)
        warnings.append(f"{prim}: {name} texture baked with its mean colour (per-texel albedo not yet used)")
        return np.broadcast_to(np.asarray(mean, float)[:3], (3,))
    return np.broadcast_to(np.asarray(inp.value, float), (3,))


def scene_defaults(scene: Scene, options: BakeOptions, max_resolution: int) -> tuple[float, int]:
    """Texel size from the scene's extent (1/128 of its bounding sphere's diameter)
    unless given; bundle resolution so a bundle pixel is half a texel (no larger than a
    texel, and about 4 hits a texel per direction, which keeps per-texel noise down)."""
    from ..bundle.frame import bounding_sphere

    centre, radius = bounding_sphere(scene.triangles.reshape(-1, 3))
    texel = options.texel_size or float(2 * radius / 128)
    res = options.bundle_res or int(np.ceil(2 * (2 * radius * 1.02) / texel))
    return texel, int(min(max(res, 16), max_resolution))


def bake_stage(path: Path, options: BakeOptions, progress=None) -> BakeSummary:
    from ..vk.commands import CommandPool
    from ..vk.device import Device
    from ..vk.memory import Allocation
    from .atlas import build_atlas
    from .solver import bake

    start = time.perf_counter()
    path = Path(path)
    output = Path(options.output) if options.output else path.with_name(path.stem + ".baked.usda")

    scene = load_scene(path, options.frame)                                   # 1. scene
    for w in scene.warnings:
        log.warning("%s", w)
    # Model only what the scene needs: direction (SH L1) only where a normal map uses it.
    sh_order = 1 if options.sh == "1" or (options.sh == "auto" and scene.needs_direction) else 0
    log.info("light maps: %s", "SH L1" if sh_order else "L0 (irradiance)")
    with Device(options.device, features=("shaderBufferFloat32AtomicAdd",)) as device:
        texel, res = scene_defaults(scene, options, 4096)
        atlas = build_atlas(scene.triangles, scene.groups, texel)             # 2. layout
        log.info("atlas %dx%d at %.3g m a texel, bundles %d^2", atlas.width, atlas.height, texel, res)
        with CommandPool(device, "bake/commands") as commands:
            result = bake(device, commands, scene.triangles, scene.albedo, scene.emission, atlas,  # 3. transport
                          options.directions, options.bounces, res, options.seed, scene.dome,
                          tuple(scene.distant), tuple(scene.area), options.target_error, options.time_limit,
                          progress=progress, dome_texture=scene.dome_texture,
                          dome_world_to_texture=scene.dome_world_to_texture, sh_order=sh_order)
        peak = Allocation.peak_bytes
        device_name = device.record.name
    textures = write_outputs(scene, atlas, result, output, options, texel, res)  # 4. output
    return BakeSummary(output, textures, time.perf_counter() - start, result.directions, result.bounces,
                       result.error, peak, int(atlas.covered.sum()), (atlas.width, atlas.height), res, texel,
                       device_name, scene.warnings)


def _warn(scene: Scene, text: str) -> None:
    scene.warnings.append(text)
    log.warning("%s", text)


def write_outputs(scene: Scene, atlas, result, output: Path, options: BakeOptions, texel: float,
                  res: int) -> list[Path]:
    from .. import __version__
    from ..usd_io.bake_layer import BakedMesh, write_bake_layer
    from .textures import dilate, write_exr

    stem = output.name.split(".")[0]
    tex_dir = output.parent / "textures"
    covered = atlas.covered
    texel_albedo = np.where(covered[..., None], scene.albedo[np.maximum(atlas.texel_triangle, 0)], 0.0)
    lit = texel_albedo * result.irradiance / np.pi + np.where(
        covered[..., None], scene.emission[np.maximum(atlas.texel_triangle, 0)], 0.0)
    meta = {"rbvk:quantity": "irradiance W m^-2 (UsdLux units), front side", "rbvk:uvSet": "st1",
            "rbvk:directions": result.directions, "rbvk:bounces": result.bounces,
            "rbvk:estimatedRelativeRmsError": f"{result.error:.4g}"}
    irr_path, lit_path = tex_dir / f"{stem}.irradiance.exr", tex_dir / f"{stem}.lit.exr"
    alpha = covered[..., None].astype(np.float32)
    write_exr(irr_path, np.concatenate([dilate(result.irradiance, covered), alpha], axis=2), meta)
    write_exr(lit_path, dilate(lit, covered), {**meta, "rbvk:quantity": "albedo * irradiance / pi + emission"})
    sh_files = {}
    if result.sh is not None:
        for k, name in enumerate(SH_NAMES):
            sh_path = tex_dir / f"{stem}.sh.{name}.exr"
            write_exr(sh_path, dilate(result.sh[..., k, :], covered),
                      {**meta, "rbvk:quantity": f"SH {name} of incident radiance", "rbvk:shBasis": SH_BASIS})
            sh_files[name] = f"textures/{sh_path.name}"

    from pxr import Usd, UsdGeom

    meshes = []
    sc = scene.meshes
    source = scene.stage
    for i, prim in enumerate(sc.prim_paths):
        sel = np.flatnonzero(sc.tri_prim == i)
        if sc.tri_instance is not None and (sc.tri_instance[sel] >= 0).any():
            _warn(scene, f"{prim}: point-instanced: its light map is not written back yet")
            continue
        n_fv = len(UsdGeom.Mesh(source.GetPrimAtPath(prim)).GetFaceVertexIndicesAttr().Get(options.frame or
                                                                                        Usd.TimeCode.Default()))
        st1 = np.zeros((n_fv, 2), np.float32)
        uv = np.stack([atlas.uvs[sel][..., 0], 1.0 - atlas.uvs[sel][..., 1]], axis=-1)  # (n, 3, 2) in st
        st1[sc.tri_corners[sel].ravel()] = uv.reshape(-1, 2)
        # A polygon whose triangles xatlas put in different charts has one face-vertex with
        # two UVs; face-varying st1 can hold only one, so those faces would sample wrongly.
        split = np.abs(st1[sc.tri_corners[sel]] - uv).max(axis=(1, 2)) > 1e-6
        if split.any():
            _warn(scene, f"{prim}: primvars:st1: {int(split.sum())} triangles of polygons split across "
                         "light-map charts; their light map is sampled from one chart")
        meshes.append(BakedMesh(prim, st1))
    custom = {"version": __version__, "date": time.strftime("%Y-%m-%d"), "source": str(scene.path.name),
              "quantity": "irradiance", "units": "W m^-2 (UsdLux)",
              "shBasis": SH_BASIS if sh_files else "L0 only (irradiance)",
              "directions": result.directions, "bounces": result.bounces,
              "estimatedRelativeRmsError": float(result.error), "texelSize": texel, "bundleResolution": res}
    write_bake_layer(scene.path, output, meshes, f"textures/{irr_path.name}", f"textures/{lit_path.name}", custom,
                     sh_files)
    return [irr_path, lit_path] + [output.parent / f for f in sh_files.values()]


SH_NAMES = ("L00", "L1m1", "L10", "L11")
SH_BASIS = ("real SH, Sloan order l(l+1)+m: Y00 = 0.282095, Y1-1 = 0.488603 y, Y10 = 0.488603 z, "
            "Y11 = 0.488603 x, in the stage's world axes as authored; coefficients of incident radiance "
            "(UsdLux units) on each texel's front side; irradiance for a normal n: "
            "pi L00 Y00 + 2 pi / 3 sum L1m Y1m(n)")
