"""`rbvk bake`: a USD stage in, light maps and a USD layer out.

The stages, in order:

1. **scene**: triangles, materials and lights from the stage (rbvk.usd_io);
2. **layout**: the light-map atlas at the texel size (xatlas charts, texel areas);
3. **transport**: direct light (DistantLights as bundles, area lights by explicit
   sampling with shadow maps), then bounces of radiance exchange on ray-bundles until
   the target error (rbvk.bake.solver); with `--denoise`, then OIDN's RTLightmap filter
   on each chart (rbvk.bake.denoise);
4. **output**: irradiance and lit-albedo EXRs in `textures/`, and a layer that
   sublayers the input with overs only (rbvk.usd_io.bake_layer).
"""
from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import numpy as np

from ..vk.errors import RbvkError
from .light_probes import probe_grid
from .sh_maps import SH_BASIS, SH_NAMES, SH_UNITS, layer_data, mesh_sh_orders, triangle_sh_orders
from .stage_times import stage, timed_bake

log = logging.getLogger("rbvk.bake")


@dataclass
class BakeOptions:
    output: Path | None = None
    directions: int | None = None  # most directions: in all (iteration) or per bounce (jacobi); None: the solver's
    bundle_res: int | None = None
    texel_size: float | None = None
    bounces: int | None = None
    target_error: float | None = 0.01  # DEFAULT_TARGET_ERROR
    time_limit: float | None = None
    seed: int = 0
    device: str | None = None
    frame: float | None = None
    sh: str = "auto"  # "0", "1", "2" or "auto" (per material: rbvk.bake.sh_maps.SH_ORDER_RULE)
    max_texels: int | None = None  # atlas texels baked in one piece; beyond, sectors (default MAX_TEXELS)
    solver: str | None = None  # "iteration" or "jacobi" (rbvk.bake.plan.Schedule); None: jacobi only with --bounces
    chain_step: str = "fused"  # "fused" or "separate" (rbvk.bake.plan.Schedule): the latter only to measure against
    # whose view the error estimate weighs texels by (rbvk.bake.view_weights): "all" the
    # stage's cameras (area where it has none), "none" surface area, or one camera's path
    error_camera: str = "all"
    bind: str = "variant"  # how the light-map material is bound: rbvk.usd_io.lightmap_binding.BIND_MODES
    texture_format: str = "exr"  # rbvk.bake.textures.TEXTURE_FORMATS: "tx" for tiled MIP-mapped EXRs
    package: bool = False  # also a self-contained .usdz beside the layer (rbvk.usd_io.package)
    resume: bool = False  # continue from the checkpoint beside the output (rbvk.bake.checkpoint)
    denoise: bool = False  # OIDN's RTLightmap filter on the finished maps (rbvk.bake.denoise; optional pyoidn)
    probes: str | float | None = None  # light probes: "auto" or a grid spacing in metres (rbvk.bake.light_probes)
    stitch_seams: bool = True  # the maps agree where charts meet on one surface (rbvk.bake.seams)
    memory_budget: int | None = None  # bytes of device memory the bake may hold (None: device_budget's default)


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
    sectors: int = 1
    solver: str = "jacobi"
    burn_in: int = 0  # stochastic iteration: rounds of the burn-in (in `bounces`, the rounds)
    error_cameras: list[str] = field(default_factory=list)  # whose view `error` is of (none: surface area)
    package: Path | None = None  # the .usdz, with BakeOptions.package
    denoised: str = ""  # what denoised the maps (BakeOptions.denoise); `error` is of the bake before it
    probes: object = None  # rbvk.bake.light_probes.LightProbes, with BakeOptions.probes
    memory_budget: int = 0  # the device memory the bake was allowed (bytes; peak_gpu_bytes stays under it)
    stage_seconds: dict = field(default_factory=dict)  # wall seconds per stage (rbvk.bake.stage_times)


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
    materials: object = None  # usd_io MaterialMap: bound material per mesh prim
    displacement: object = None  # rbvk.bundle.geometry.Displacement of displaced meshes, or None
    presence: np.ndarray | None = None  # (T,) opacity as ray-hit probability; None: all opaque
    per_atlas: dict = field(default_factory=dict)  # (what, id(atlas)) -> (atlas, value): `once_per_atlas`
    opacity_textures: list = field(default_factory=list)  # rbvk.bake.opacity.TexturedOpacity, per point
    cameras: list[str] = field(default_factory=list)  # whose view the error estimate takes (error_cameras)
    checkpoint: object = None  # rbvk.bake.checkpoint.Checkpoint of this bake (None: nothing saved)
    shrunk_views: set = field(default_factory=set)  # camera views drawn smaller for memory, said once (view_weights)


def load_scene(path: Path, frame: float | None) -> Scene:
    from ..usd_io.lights import load_lights
    from ..usd_io.materials import load_materials
    from ..usd_io.mesh import load_triangles
    from ..usd_io.light_field import distant_irradiance_exact
    from .light_samples import area_light_source
    from .solver import DistantSource

    from ..usd_io.common import SceneError, open_stage

    stage, file = open_stage(path)  # composed once, read by all three loaders
    meshes = load_triangles(stage, frame)
    if len(meshes) == 0:  # a light map needs a surface; say so before anything sizes itself on none
        raise SceneError(f"{file}: nothing to bake: no visible Mesh (purpose default or render) has a face of "
                         "non-zero area", meshes.warnings)
    warnings = list(meshes.warnings)
    materials = load_materials(stage, meshes.prim_paths, frame)
    warnings += materials.warnings
    lights = load_lights(stage, frame)
    warnings += lights.warnings
    albedo, emission, needs_direction = surface_constants(meshes, materials, warnings)
    from .displacement import load_displacement

    displacement = load_displacement(stage, meshes, materials, frame, warnings)
    from .opacity import surface_presence

    presence, opacity_textures = surface_presence(meshes, materials, stage, warnings, frame)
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
    if displacement is not None and area:
        warnings.append("area lights' shadow maps are cast by the undisplaced meshes (displaced shadows come only "
                        "from DistantLights and the bounces yet)")
    return Scene(Path(path), meshes.triangles, meshes.tri_prim, albedo, emission, meshes, dome, distant, area,
                 warnings, dome_texture, dome_rows, needs_direction, stage, materials=materials,
                 displacement=displacement, presence=presence, opacity_textures=opacity_textures)


def surface_constants(meshes, materials, warnings: list[str]):
    """Per-triangle albedo and emission (T, 3) from each mesh's bound material (the
    spec's 0.18 grey where none is bound; GeomSubset bindings per face), and whether any
    material has a normal map. A textured input gets its texture's mean here; the bake
    and the render then evaluate it per texel / pixel (rbvk.bake.texel_materials)."""
    from .texel_materials import triangle_materials

    n = len(meshes.triangles)
    albedo, emission = np.full((n, 3), 0.18), np.zeros((n, 3))
    needs_direction = False
    for prim, mat, sel in triangle_materials(meshes, materials):
        albedo[sel] = _constant(mat.diffuse_color, prim, "diffuseColor", warnings)
        emission[sel] = _constant(mat.emissive_color, prim, "emissiveColor", warnings)
        needs_direction = needs_direction or mat.normal.is_textured
    return albedo, emission, needs_direction


def surface_opacity(meshes, materials, warnings: list[str], stage=None, time=None) -> np.ndarray | None:
    """(T,) probability that a ray meets each triangle (stochastic transparency;
    rbvk.bake.opacity.surface_presence): the opacity, or for a cutout 1 where opacity >=
    threshold and 0 below; an opacity texture's mean presence (the bake evaluates it per
    fragment and texel); None when every surface is opaque."""
    from .opacity import surface_presence

    return surface_presence(meshes, materials, stage, warnings, time)[0]


def _constant(inp, prim: str, name: str, warnings: list[str]) -> np.ndarray:
    """A material input as a constant colour; a texture gives its mean (decoded, scaled)."""
    if inp.is_textured:
        from .texel_materials import mean_texture_value

        try:
            return mean_texture_value(inp.texture)
        except OSError:
            warnings.append(f"{prim}: {name}: {inp.texture.file} cannot be read; the fallback is used")
            return np.broadcast_to(np.asarray(inp.value, float), (3,))
    return np.broadcast_to(np.asarray(inp.value, float), (3,))


def texel_materials(scene: Scene, atlas, frame=None):
    """Per-texel albedo and emission (H, W, 3) of the atlas: textured inputs evaluated
    through each mesh's st over every texel's footprint (rbvk.bake.texel_materials);
    computed once per atlas (transport and output both use them)."""
    from .texel_materials import texel_material_maps

    def maps():
        albedo, emission, _ = texel_material_maps(atlas, scene.meshes, scene.materials, scene.stage, scene.albedo,
                                                  scene.emission, scene.warnings, frame)
        return albedo, emission

    return once_per_atlas(scene, atlas, "materials", maps)


def once_per_atlas(scene: Scene, atlas, what: str, compute):
    """`compute()` for `atlas` the first time `what` is asked of it, the same value after
    (the atlas kept beside it, so a new atlas at a reused id is computed afresh)."""
    cached = scene.per_atlas.get((what, id(atlas)))
    if cached is None or cached[0] is not atlas:
        cached = scene.per_atlas[(what, id(atlas))] = (atlas, compute())
    return cached[1]


def scene_defaults(scene: Scene, options: BakeOptions, max_resolution: int) -> tuple[float, int]:
    """Texel size from the scene's extent (1/128 of its bounding sphere's diameter)
    unless given; bundle resolution so a bundle pixel is half a texel (no larger than a
    texel, and about 4 hits a texel per direction, which keeps per-texel noise down)."""
    from ..bundle.frame import bounding_sphere
    from ..usd_io.common import SceneError

    centre, radius = bounding_sphere(scene.triangles.reshape(-1, 3))
    if not np.isfinite(radius):
        raise SceneError(f"{scene.path}: the scene's extent overflows (placed points beyond the float range)")
    texel = options.texel_size or float(2 * radius / 128)
    _check_texel_size(scene, texel, options.texel_size is not None)
    res = options.bundle_res or int(np.ceil(half_texel_pixels(radius, texel)))
    return texel, int(min(max(res, 16), max_resolution))


#: The most texels one mesh's light map may need: 16384^2, the largest 2D image lavapipe
#: (and most devices) allow. A mesh is never split across sectors, so one beyond it could
#: not be baked or written at all; the layout would grind on instead of failing.
MAX_MESH_TEXELS = 16384 ** 2


def _check_texel_size(scene: Scene, texel: float, given: bool) -> None:
    from ..usd_io.common import SceneError
    from .sectors import estimated_texels

    group, most = max(estimated_texels(scene.triangles, scene.groups, texel).items(), key=lambda kv: kv[1])
    if not most <= MAX_MESH_TEXELS:  # `not <=`: NaN fails too
        what = f"--texel-size {texel:g} m" if given else f"the default texel size {texel:g} m"
        raise SceneError(f"{scene.path}: {scene.meshes.prim_paths[group]}: {what} gives this mesh ~{most:.3g} "
                         f"texels, more than one light map holds (16384^2); use a larger --texel-size")


#: The largest bundle resolution (R x R rays a direction): the defaults stop here and
#: `--bundle-res` may not go past it (one direction at 4096^2 already takes seconds on
#: lavapipe; larger values used to be clamped to it without a word).
MAX_BUNDLE_RES = 4096

# The largest atlas baked in one piece: 2048^2 texels keep every per-texel buffer (two
# half accumulators of 16 B a texel, radiance, sample points) well inside the 128 MiB a
# storage binding may span on lavapipe; larger scenes are baked in sectors.
MAX_TEXELS = 2048 * 2048


@dataclass
class BakedPart:
    """Light maps of some meshes: the whole scene, or one sector of a vast scene."""
    atlas: object  # rbvk.bake.atlas.Atlas over the scene's triangles
    result: object  # rbvk.bake.solver.BakeResult on that atlas
    groups: np.ndarray | None = None  # the meshes (chart groups) it holds; None: all
    name: str = ""  # texture file infix: "" for a whole-scene bake, "s0", "s1", ... for sectors


def bake_stage(path: Path, options: BakeOptions, progress=None) -> BakeSummary:
    """Bake `path` (module docstring). One bake at a time per output (rbvk.bake.output_lock);
    SIGINT and SIGTERM end it with rbvk.bake.interrupt.Interrupted, old outputs intact
    (rbvk.bake.staging), and `options.resume` continues from the checkpoint the bake
    keeps beside the output (rbvk.bake.checkpoint), which a finished bake removes."""
    from .checkpoint import folder_for
    from .interrupt import handled_signals
    from .output_lock import OutputLock
    from .staging import remove_stale_temps

    path = Path(path)
    output = Path(options.output) if options.output else path.with_name(path.stem + ".baked.usda")
    folder = folder_for(output)

    def hint() -> str:
        return (f"`rbvk bake --resume` continues from {folder.name}" if (folder / "key.json").is_file() else
                "it stopped before its first checkpoint: bake again")

    with handled_signals(hint), OutputLock(output), timed_bake() as times:
        remove_stale_temps([output.parent, output.parent / "textures"])
        summary = _bake_locked(path, output, options, progress)
    summary.stage_seconds = dict(times.seconds)
    log.info("where the time went: %s", times.summary(summary.seconds))
    return summary


def _bake_locked(path: Path, output: Path, options: BakeOptions, progress) -> BakeSummary:
    from ..vk.commands import CommandPool
    from ..vk.device import Device
    from ..vk.memory import Allocation, memory_budget
    from .checkpoint import Checkpoint, bake_key
    from .interrupt import reached
    from .progress import announce

    start = time.perf_counter()
    if options.denoise:  # a missing optional package fails before any work
        from .denoise import load_denoiser

        load_denoiser()
    announce(progress, "loading the scene")
    with stage("scene"):
        scene = load_scene(path, options.frame)                               # 1. scene
    reached("loading")
    scene.checkpoint = Checkpoint(output, bake_key(path, options), options.resume)
    for w in scene.warnings:
        log.warning("%s", w)
    scene.cameras = error_cameras(scene, options)  # once; a wrong --error-camera fails before any GPU work
    # Model only what the scene needs: direction (SH) only where a material uses it; the
    # atlas holds the highest order any mesh needs.
    sh_order = max(mesh_sh_orders(scene.meshes.prim_paths, scene.materials, options.sh).values(), default=0)
    log.info("light maps: %s", f"SH L{sh_order}" if sh_order else "L0 (irradiance)")
    # Tessellation only where a mesh is displaced (model only what the scene needs).
    features = ("shaderBufferFloat32AtomicAdd",) + (("tessellationShader",) if scene.displacement else ())
    with stage("device"):
        device = Device(options.device, features=features)
    with device:
        texel, res = scene_defaults(scene, options, MAX_BUNDLE_RES)
        budget = options.max_texels or MAX_TEXELS
        allowed = device_budget(device, options)
        with memory_budget(allowed), CommandPool(device, "bake/commands") as commands:
            parts = _bake_in_memory(device, commands, scene, texel, res, budget, options, sh_order, progress)
        peak = Allocation.peak_bytes
        device_name = device.record.name
    if options.denoise:
        announce(progress, "denoising", part="")
        parts = _denoised(parts)
    announce(progress, "output", part="")
    with stage("output"):
        textures = write_outputs(scene, parts, output, options, texel, res)   # 4. output
    scene.checkpoint.remove()
    worst = max(parts, key=lambda p: p.result.error).result
    return BakeSummary(output, textures, time.perf_counter() - start, worst.directions, worst.bounces,
                       worst.error, peak, sum(int(p.atlas.covered.sum()) for p in parts),
                       max(((p.atlas.width, p.atlas.height) for p in parts), key=lambda wh: wh[0] * wh[1]), res,
                       texel, device_name, scene.warnings,
                       len(parts) if parts[0].name else 1, worst.solver, worst.burn_in,
                       viewed_from(scene, parts), package_path(output) if options.package else None, worst.denoised,
                       parts[0].result.probes, allowed)


def device_budget(device, options: BakeOptions) -> int:
    """The device memory this bake may hold: `options.memory_budget`, or by default
    rbvk.vk.memory.DEFAULT_SHARE of the device's largest device-local heap. What does not
    fit in it falls back as a smaller device would (rbvk.vk.memory), and the log says so."""
    from ..vk.memory import DEFAULT_SHARE, device_memory

    heap = device_memory(device)
    if options.memory_budget is not None:
        log.info("device memory budget %.1f MiB (--memory-budget; the device's heap %.1f MiB)",
                 options.memory_budget / 2 ** 20, heap / 2 ** 20)
        return int(options.memory_budget)
    allowed = int(DEFAULT_SHARE * heap)
    log.info("device memory budget %.1f MiB (%.0f%% of the device's %.1f MiB heap; --memory-budget sets another)",
             allowed / 2 ** 20, 100 * DEFAULT_SHARE, heap / 2 ** 20)
    return allowed


def viewed_from(scene: Scene, parts: list) -> list[str]:
    """The cameras whose view the estimate weighed texels by: the stage's error cameras,
    or none where the weights fell back to surface area (no camera sees a baked texel)."""
    return scene.cameras if any(p.result.details.get("view_weighted") for p in parts) else []


def _denoised(parts: list[BakedPart]) -> list[BakedPart]:
    """Each part's maps denoised chart by chart (rbvk.bake.denoise). The error estimate
    stays the bake's: what the denoiser changes is not estimated (BENCHMARKS.md section 26
    measures it), and the log says so."""
    from dataclasses import replace

    from .denoise import denoise_result

    start = time.perf_counter()
    parts = [replace(p, result=denoise_result(p.result, p.atlas.covered)) for p in parts]
    worst = max(parts, key=lambda p: p.result.error).result
    log.info("denoised the light maps with %s in %.1f s; the estimated error %.2f%% is of the bake before "
             "denoising (the denoised maps' error is not estimated)", worst.denoised, time.perf_counter() - start,
             100 * worst.error)
    return parts


#: The fewest texels a sector may hold when device memory sends a bake to smaller sectors:
#: below it the bake stops with an error (the coarse solution and the bundles' lists,
#: not the atlas, are then what does not fit).
MIN_SECTOR_TEXELS = 32 * 32


def _bake_in_memory(device, commands, scene: Scene, texel: float, res: int, budget: int, options: BakeOptions,
                    sh_order: int, progress) -> list[BakedPart]:
    """The light maps in one piece when the atlas fits `budget` texels, else sector by
    sector. When device memory refuses the atlas's buffers (OutOfDeviceMemory, the
    driver's or RBVK_MEMORY_LIMIT's), everything the attempt allocated is freed and the
    bake starts again in sectors of a quarter of the texels (at least MIN_SECTOR_TEXELS),
    with a warning; when even sectors of MIN_SECTOR_TEXELS fail it is an error (exit 1;
    a mesh is never split, so one mesh's texels, and a sector's full-resolution bundles,
    must fit). The
    bundles' lists, which tile themselves, rarely get here (rbvk.bundle.tracer). A
    resumed bake goes straight to the sectors it fell back to (rbvk.bake.checkpoint)."""
    from ..vk.errors import OutOfDeviceMemory
    from .sectors import estimated_texels

    texels = int(sum(estimated_texels(scene.triangles, scene.groups, texel).values()))
    budget = min(budget, scene.checkpoint.fallback_texels() or budget)
    while True:
        try:
            with device.released_on_error():
                return _bake_parts(device, commands, scene, texel, res, budget, texels, options, sh_order, progress)
        except OutOfDeviceMemory as exc:
            current = min(budget, texels)
            if current <= MIN_SECTOR_TEXELS:
                raise RbvkError(f"{scene.path}: out of device memory ({exc}) even in sectors of {current} texels: use "
                                "a larger --texel-size or a smaller --bundle-res, or a device with more memory") from None
            smaller = max(current // 4, MIN_SECTOR_TEXELS)
            _warn(scene, f"out of device memory ({exc}) for ~{current} texels at once: baking again in sectors of "
                         f"at most {smaller} texels (as --max-texels {smaller})")
            scene.checkpoint.restart(fallback_texels=smaller)
            budget = smaller


def _bake_parts(device, commands, scene: Scene, texel: float, res: int, budget: int, texels: int,
                options: BakeOptions, sh_order: int, progress) -> list[BakedPart]:
    from .atlas import build_atlas
    from .interrupt import reached
    from .progress import announce

    if texels <= budget:
        announce(progress, "layout")
        with stage("layout"):
            atlas = build_atlas(scene.triangles, scene.groups, texel,              # 2. layout
                                displacement=scene.displacement, **_instancing(scene.meshes))
        log.info("atlas %dx%d at %.3g m a texel, bundles %d^2", atlas.width, atlas.height, texel, res)
        reached("atlas")
        refine = _refinement(scene, atlas, options, budget, sh_order, texel, res)
        result = _transport(device, commands, scene, atlas, res, options, sh_order, progress,  # 3. bake
                            displacement=scene.displacement, refine=refine, probes=_probe_grid(scene, options))
        if result.refine is not None:                            # 2'-3'. finer texels where the light varies
            baked_probes = result.probes  # of the default texels' solution
            atlas, result = _refined(device, commands, scene, atlas, result, texel, res, options, progress, refine)
            result.probes = baked_probes
        return [BakedPart(atlas, result)]
    if scene.displacement is not None:                                         # 2.-3. sector by sector
        _warn(scene, "displacement and Phong tessellation are not applied in a sector-by-sector bake yet "
                     "(meshes baked flat)")
    return _bake_sectors(device, commands, scene, texel, budget, options, sh_order, progress)


DEFAULT_TARGET_ERROR = 0.01  # BakeOptions' and the CLI's; the refinement's basis without a target
# The share of the target error the light map's resolution may take (rbvk.bake.refinement).
RESOLUTION_SHARE = 0.5
REFINED_TEXELS = 4  # a refined atlas holds at most this many times the default's texels


def _refinement(scene: Scene, atlas, options: BakeOptions, budget: int, sh_order: int, texel: float, res: int):
    """The bake's Refinement when the texel size is the scene's default (a given
    --texel-size is kept as given) and the maps are irradiance only (SH maps are not
    refined yet), else None. Its scales are per patch of a mesh (rbvk.bake.patches)."""
    from .patches import mesh_patches
    from .refinement import Refinement

    if options.texel_size is not None or sh_order or options.bounces == 0:
        return None
    target = options.target_error if options.target_error is not None else DEFAULT_TARGET_ERROR
    instanced = _instancing(scene.meshes).get("instancers")
    patches = mesh_patches(scene.triangles, scene.groups, scene.meshes.tri_face, texel,
                           None if instanced is None else instanced >= 0)
    texel_group = np.where(atlas.covered, patches.of_triangle[np.maximum(atlas.texel_triangle, 0)], -1)
    limit = min(budget // 2, REFINED_TEXELS * int(atlas.covered.sum()))
    return Refinement(texel_group, RESOLUTION_SHARE * target, limit, partial(_focus_limit, scene, texel, res, patches),
                      steps_per_octave=2, patches=patches)


def _focus_limit(scene: Scene, texel: float, res: int, patches, chosen: np.ndarray) -> float:
    """The finest texel scale on the patches `chosen` (P,) bool whose bundles, aimed at
    their bounding sphere at no more than `res`^2, still have a pixel half a finer texel
    across (_bundle_resolution's rule)."""
    from ..bundle.frame import bounding_sphere

    _, radius = bounding_sphere(scene.triangles[chosen[patches.of_triangle]].reshape(-1, 3))
    return float(res / half_texel_pixels(radius, texel)) if radius > 0 else 1.0


def _refined(device, commands, scene: Scene, atlas, result, texel: float, res: int, options: BakeOptions, progress,
             refine):
    """The direct light baked again on an atlas with the meshes' texel scales of
    `result.refine`, the gathered light of `result` carried over (rbvk.bake.refinement),
    then the exchange again on the meshes of `result.exchange_again`."""
    import dataclasses

    from .atlas import build_atlas
    from .refinement import compose
    from .progress import announce
    from .solver import direct_share, per_texel

    from .patches import atlas_groups

    announce(progress, "layout", part="refined texels")
    groups, group_scale = atlas_groups(refine.patches, result.refine, len(scene.meshes.prim_paths))
    fine = build_atlas(scene.triangles, groups, texel, displacement=scene.displacement,
                       group_scale=group_scale, **_instancing(scene.meshes))
    _log_refinement(scene, result, fine, refine)
    direct = _transport(device, commands, scene, fine, res, dataclasses.replace(options, bounces=0), 0, progress,
                        displacement=scene.displacement)
    albedo, emission = (per_texel(m, fine) for m in texel_materials(scene, fine, options.frame))
    composed = compose(result, atlas, direct, fine, albedo,
                       lambda whole: direct_share(direct.irradiance, whole, albedo, emission,
                                                  _error_weight(device, commands, scene, fine, options), fine.covered))
    if result.exchange_again is not None:
        composed = _exchange_again(device, commands, scene, fine, composed, result, refine.patches, texel, res,
                                   options, progress)
    return fine, composed


def _exchange_again(device, commands, scene: Scene, fine, composed, coarse, patches, texel: float, res: int,
                    options: BakeOptions, progress):
    """The exchange again on the patches whose gathered light varies within the default
    texels (`coarse.exchange_again`, over `patches`), on their finer texels of `fine`: as one sector of a
    vast scene (rbvk.bake.sectors), bundles aimed at those meshes and every other texel
    held at `composed`'s radiance. Their light replaces `composed`'s; the estimate adds
    theirs, weighed by their share of the image, to the rest's."""
    import dataclasses

    from ..bundle.frame import bounding_sphere
    from .progress import announce
    from .plan import Sector
    from .refinement import summed_gpu_ms
    from .solver import mean_outgoing, per_texel

    chosen = np.flatnonzero(coarse.exchange_again)
    in_focus = coarse.exchange_again[patches.of_triangle]
    texels = fine.covered & in_focus[np.maximum(fine.texel_triangle, 0)]
    centre, radius = bounding_sphere(scene.triangles[in_focus].reshape(-1, 3))
    # a bundle pixel half their finest texel, at no more cost a direction than the default bundles
    focus_res = min(_bundle_resolution(radius, texel / float(coarse.refine[chosen].max())), res)
    names = scene.meshes.prim_paths
    meshes = np.unique(patches.mesh[chosen])
    log.info("the gathered light again on finer texels on %d patches of %s: bundles %d^2 over %.3g m", len(chosen),
             ", ".join(names[g] for g in meshes[:4]) + (", ..." if len(meshes) > 4 else ""), focus_res, 2 * radius)
    announce(progress, "layout", part="gathered light on finer texels")
    part = _transport(device, commands, scene, fine, focus_res, options, 0, progress, displacement=scene.displacement,
                      sector=Sector((centre, radius * (1 + 2.0 / focus_res)), fine.covered & ~texels,
                                    composed.radiance))
    irradiance = np.where(texels[..., None], part.irradiance, composed.irradiance)
    radiance = np.where(texels[..., None], part.radiance, composed.radiance)
    # The two estimates are relative RMS errors over their own texels: rescaled to the whole
    # image by those texels' share of its weights and of its mean outgoing radiance.
    albedo, emission = (per_texel(m, fine) for m in texel_materials(scene, fine, options.frame))
    weight = _error_weight(device, commands, scene, fine, options)
    mean_all = mean_outgoing(irradiance, albedo, emission, weight, fine.covered)
    mean_part = mean_outgoing(irradiance, albedo, emission, weight, texels)
    share = float(weight[texels].sum() / max(weight.sum(), 1e-300))
    scaled = part.error * np.sqrt(share) * mean_part / mean_all if mean_all > 0 else part.error
    error = float(np.hypot(composed.error, scaled))
    details = {**composed.details, "exchanged_again": [names[g] for g in meshes], "exchanged_again_error": scaled}
    return dataclasses.replace(composed, irradiance=irradiance, radiance=radiance, error=error, details=details,
                               seconds=composed.seconds + part.seconds, gpu_ms=summed_gpu_ms(composed, part),
                               directions=composed.directions + part.directions)


def _error_weight(device, commands, scene: Scene, atlas, options: BakeOptions) -> np.ndarray:
    """(H, W) the weights the estimate of a bake on `atlas` gives its texels: what the error
    cameras see of each, or their areas."""
    weight = _view_weight(device, commands, scene, atlas, options)
    return np.where(atlas.covered, atlas.texel_area if weight is None else weight, 0.0)


def _log_refinement(scene: Scene, result, atlas, refine) -> None:
    from .patches import mesh_scales

    names = scene.meshes.prim_paths
    finer_patches = int((result.refine > 1.0).sum())
    scales, d = mesh_scales(refine.patches, result.refine, len(names)), result.details
    finer = np.flatnonzero(scales > 1.0)
    most = finer[np.argsort(-scales[finer])][:4]
    listed = ", ".join(f"{names[g]} {scales[g]:.2g}x" for g in most)
    log.info("light-map resolution: the direct light's estimated lookup error %.3g at the default texels (goal "
             "%.3g); the direct light again on finer texels on %d of %d patches of %d of %d meshes (finest: %s%s): "
             "predicted %.3g; atlas %dx%d", d["coarse_resolution"], refine.goal, finer_patches, refine.patches.count,
             len(finer), len(scales), listed, ", ..." if len(finer) > 4 else "", d["predicted"], atlas.width,
             atlas.height)


def _probe_grid(scene: Scene, options: BakeOptions):
    """The light probes' grid (rbvk.bake.light_probes.probe_grid) of --probes, or None."""
    return None if options.probes is None else probe_grid(scene.triangles, options.probes)


def _instancing(meshes) -> dict:
    """build_atlas's arguments laying point instances out as copies of their prototype."""
    if meshes.tri_instance is None or not meshes.prim_instancer:
        return {}
    names = sorted(set(meshes.prim_instancer.values()))
    of_prim = np.array([names.index(meshes.prim_instancer[i]) if i in meshes.prim_instancer else -1
                        for i in range(len(meshes.prim_paths))], np.int64)
    instancers = np.where(meshes.tri_instance >= 0, of_prim[meshes.tri_prim], -1)
    return {"instancers": instancers, "instances": meshes.tri_instance, "names": dict(enumerate(names))}


def _transport(device, commands, scene: Scene, atlas, res: int, options: BakeOptions, sh_order: int, progress,
               displacement=None, refine=None, sector=None, probes=None):
    """One atlas's bake (rbvk.bake.loop.bake) of the plan `_plan` builds."""
    from .loop import bake

    return bake(device, commands, _plan(device, commands, scene, atlas, res, options, sh_order, progress, displacement,
                                        refine, sector, probes), progress)


def _plan(device, commands, scene: Scene, atlas, res: int, options: BakeOptions, sh_order: int, progress,
          displacement=None, refine=None, sector=None, probes=None):
    """The BakePlan (rbvk.bake.plan) of `atlas`: the scene's surfaces with their texel
    materials, its lights, the options' schedule, the SH orders, the error view, and
    `sector` (rbvk.bake.plan.Sector) for a part of the scene."""
    from .opacity import pack_opacity, texel_presence
    from .plan import BakePlan, Lights, Schedule, Sector, Surfaces
    from .progress import announce

    announce(progress, "texel materials")
    with stage("texel materials"):
        albedo, emission = texel_materials(scene, atlas, options.frame)
    textured = scene.opacity_textures
    announce(progress, "error view")
    with stage("camera view"):
        view = _camera_view(device, commands, scene, atlas, options)
    return BakePlan(
        Surfaces(scene.triangles, albedo, emission, scene.presence, pack_opacity(textured, len(scene.triangles)),
                 texel_presence(atlas, scene.presence, textured), displacement),
        atlas, res,
        Lights(scene.dome, scene.dome_texture, scene.dome_world_to_texture, tuple(scene.distant), tuple(scene.area)),
        Schedule(options.directions, options.bounces, options.target_error, options.time_limit, seed=options.seed,
                 solver=options.solver, chain_step=options.chain_step),
        sh_order, np.minimum(triangle_sh_orders(scene, options.sh), sh_order), sector or Sector(),
        view, None if view is None else view.weight, refine, scene.checkpoint, probes)


def error_cameras(scene: Scene, options: BakeOptions) -> list[str]:
    """The cameras whose view the error estimate takes (BakeOptions.error_camera)."""
    from .view_weights import stage_cameras

    if options.error_camera == "none":
        return []
    cameras = stage_cameras(scene.stage)
    if options.error_camera == "all":
        return cameras
    if options.error_camera not in cameras:
        raise RbvkError(f"{scene.path}: {options.error_camera}: --error-camera: not a perspective UsdGeom.Camera of "
                        f"the stage (cameras: {', '.join(cameras) or 'none'})")
    return [options.error_camera]


def _view_weight(device, commands, scene: Scene, atlas, options: BakeOptions):
    """(H, W) the texels' share of what the error cameras see, or None (area weights)."""
    view = _camera_view(device, commands, scene, atlas, options)
    return None if view is None else view.weight


def _camera_view(device, commands, scene: Scene, atlas, options: BakeOptions):
    """What the error cameras see (rbvk.bake.view_weights.View), or None; drawn once per
    atlas (a refined atlas's passes and their estimate share it)."""
    from .view_weights import camera_view

    cameras = scene.cameras
    if not cameras:
        return None

    def draw():
        view = camera_view(device, commands, scene.stage, cameras, scene.triangles, atlas.uvs,
                           (atlas.height, atlas.width), np.any(scene.emission > 0, axis=-1), scene.presence,
                           scene.displacement, scene.area, options.frame, scene.shrunk_views)
        if view is not None:
            log.info("error estimate: the image seen from %s", ", ".join(cameras))
        return view

    return once_per_atlas(scene, atlas, "view", draw)


def _bundle_resolution(radius: float, texel: float) -> int:
    """A bundle pixel half a texel across the sphere's diameter (see scene_defaults)."""
    return int(min(max(int(np.ceil(half_texel_pixels(radius, texel))), 16), MAX_BUNDLE_RES))


def half_texel_pixels(radius: float, texel: float) -> float:
    """Bundle pixels across a sphere of `radius` (2% margin) for a pixel half a texel wide."""
    return 2 * (2 * radius * 1.02) / texel


def _bake_sectors(device, commands, scene: Scene, texel: float, budget: int, options: BakeOptions, sh_order: int,
                  progress) -> list[BakedPart]:
    """The seed's adaptive solution for vast scenes (rbvk.bake.sectors): a coarse
    whole-scene solution, then each sector at full resolution against it."""
    from ..bundle.frame import bounding_sphere
    from .atlas import build_atlas
    from .progress import announce
    from .plan import Sector
    from .sectors import beside, coarse_texel_size, crop, far_field, plan_sectors, subset_atlas

    tris, groups = scene.triangles, scene.groups
    announce(progress, "layout", part="coarse whole-scene solution")
    coarse_texel = coarse_texel_size(tris, groups, texel, budget)
    coarse_atlas = build_atlas(tris, groups, coarse_texel)
    _, radius = bounding_sphere(tris.reshape(-1, 3))
    sectors = plan_sectors(tris, groups, texel, budget)
    log.info("vast scene: %d sectors; coarse atlas %dx%d at %.3g m a texel", len(sectors), coarse_atlas.width,
             coarse_atlas.height, coarse_texel)
    # the light probes from the coarse solution, whose bundles cover the whole scene: their
    # SH L2 is smoother than its texels
    coarse = _transport(device, commands, scene, coarse_atlas, _bundle_resolution(radius, coarse_texel), options, 0,
                        progress, probes=_probe_grid(scene, options))
    parts = []
    for k, sector in enumerate(sectors):
        if len(sector.groups) == 1 and len(sectors) > 1:
            _warn(scene, f"sector {k}: one mesh ({scene.meshes.prim_paths[int(sector.groups[0])]}) needs more "
                         f"texels than --max-texels {budget}; it is baked as one sector anyway")
        announce(progress, "layout", part=f"sector {k + 1}/{len(sectors)}")
        fine = subset_atlas(build_atlas(tris[sector.triangles], groups[sector.triangles], texel), sector.triangles,
                            len(tris))
        in_sector = np.zeros(len(tris), bool)
        in_sector[sector.triangles] = True
        atlas, held = beside(fine, coarse_atlas, in_sector)
        res = _bundle_resolution(sector.radius, texel)
        log.info("sector %d/%d: %d meshes, atlas %dx%d, bundles %d^2 over %.3g m", k + 1, len(sectors),
                 len(sector.groups), fine.width, fine.height, res, 2 * sector.radius)
        result = _transport(device, commands, scene, atlas, res, options, sh_order, progress,
                            sector=Sector((sector.center, sector.radius * (1 + 2.0 / res)), held,
                                          far_field(coarse.radiance, fine, coarse_atlas, held.shape)))
        parts.append(BakedPart(fine, crop(result, fine), sector.groups, f"s{k}"))
    parts[0].result.probes = coarse.probes
    return parts


def _warn(scene: Scene, text: str) -> None:
    scene.warnings.append(text)
    log.warning("%s", text)


def write_outputs(scene: Scene, parts: list[BakedPart], output: Path, options: BakeOptions, texel: float,
                  res: int) -> list[Path]:
    """The light maps and the layer, renamed into place together once all are written
    (rbvk.bake.staging), then the package (whole in itself) from them."""
    from .generations import present_layer, superseded
    from .interrupt import Interrupted, reached
    from .staging import staged

    present = present_layer(output)  # its textures stay untouched until the new layer is in place
    with staged() as files:
        written = _write_staged(scene, parts, output, options, texel, res, present.next)
        reached("output")
        try:
            files.commit(then_remove=superseded(output, present, [os.path.relpath(f, output.parent)
                                                                  for f in written]))
            if options.package:
                from ..usd_io.package import write_usdz

                write_usdz(output, package_path(output))
        except Interrupted as exc:  # a signal held back through the renames, or one in the packaging
            note = "the layer and light maps are whole and new"
            if options.package:
                note += f"; {package_path(output).name} may be an earlier bake's: bake again with --package"
            raise exc.after_output(note) from None
    if not options.package:
        _warn_if_outside(scene, output)
    return written


def _write_staged(scene: Scene, parts: list[BakedPart], output: Path, options: BakeOptions, texel: float,
                  res: int, generation: int = 0) -> list[Path]:
    """The textures under `generation`'s names (rbvk.bake.generations), then the layer."""
    from pxr import Vt

    from .. import __version__
    from ..usd_io.bake_layer import write_bake_layer
    from .generations import prefix

    stem = prefix(output.name.split(".")[0], generation)
    tex_dir = output.parent / "textures"
    meshes, names, first = [], [], None
    for part in parts:
        textures = _write_textures(scene, part, tex_dir, stem + (f".{part.name}" if part.name else ""),
                                   options.texture_format, options.stitch_seams)
        first = first or textures
        names += textures.files()
        meshes += _baked_meshes(scene, part, textures, options)
    from ..usd_io.bake_layer import instance_roots

    roots = instance_roots(scene.stage, [m.prim_path for m in meshes])
    if roots:
        _warn(scene, f"{len(roots)} instanceable prims (first {roots[0]}) are made instanceable = false in the bake "
                     "layer: each instance gets its own light map")
    worst = max(parts, key=lambda p: p.result.error).result
    custom = {"version": __version__, "date": time.strftime("%Y-%m-%d"), "source": str(scene.path.name),
              "quantity": "irradiance", "units": "W m^-2 (UsdLux)",
              **layer_data(int(np.sqrt(len(first.sh))) - 1 if first.sh else 0, options.sh),
              "directions": worst.directions, "bounces": worst.bounces, "solver": worst.solver,
              "estimatedRelativeRmsError": float(worst.error),
              "errorView": ", ".join(viewed_from(scene, parts)) or "surface area",
              # the estimate is of the maps before denoising (rbvk.bake.denoise)
              "denoised": worst.denoised or "no",
              "texelSize": texel, "bundleResolution": res, "textureGeneration": generation,
              "textures": Vt.StringArray(names)}  # a Python list would write an unreadable layer
    if parts[0].name:
        custom["sectors"] = len(parts)
    instancers = _instance_scale_offsets(scene, parts, options.frame)
    if instancers and options.bind != "preview":
        _warn(scene, f"{len(instancers)} PointInstancers (first {next(iter(instancers))}): their prototypes keep their "
                     "own material (one light-map material cannot apply each instance's scale and offset)")
    probes = parts[0].result.probes
    if probes is not None:
        custom["lightProbes"] = len(probes.positions)
    write_bake_layer(scene.path, output, meshes, first.irradiance, first.lit, custom, first.sh, instancers,
                     options.bind, probes)
    return [output.parent / f for f in names]


def package_path(output: Path) -> Path:
    """The .usdz that --package writes beside the layer: its name with .usdz."""
    return Path(output).with_suffix(".usdz")


def _warn_if_outside(scene: Scene, output: Path) -> None:
    from ..usd_io.bake_layer import sublayer_path

    sub = sublayer_path(scene.path, output)
    if sub.split(os.sep)[0] == os.pardir:
        _warn(scene, f"{output.name} sublayers its input as {sub}, outside {output.parent}: copying that folder alone "
                     "breaks the bake; --package writes a self-contained .usdz")


def _instance_scale_offsets(scene: Scene, parts, frame) -> dict[str, np.ndarray]:
    """{PointInstancer path: (instances, 4) st scale and offset of each instance's light
    map: st = st1 * (sx, sy) + (ox, oy)}; zeros for instances not drawn."""
    from pxr import Usd, UsdGeom

    out = {}
    for part in parts:
        for path, layout in part.atlas.instanced.items():
            n = len(UsdGeom.PointInstancer(scene.stage.GetPrimAtPath(path)).GetProtoIndicesAttr().Get(
                Usd.TimeCode.Default() if frame is None else frame) or [])
            so = np.zeros((max(n, int(layout.instances.max()) + 1), 4))
            sx, sy, ox, oy = layout.scale_offset.T  # atlas uv (v down) -> st (v up)
            so[layout.instances] = np.stack([sx, sy, ox, 1.0 - sy - oy], axis=1)
            out[path] = so
    return out


@dataclass
class _Textures:
    irradiance: str  # paths relative to the layer's folder
    lit: str
    sh: dict[str, str]
    preview: str = ""  # the lit map's PNG, which the layer does not name

    def files(self) -> list[str]:
        return [self.irradiance, self.lit] + list(self.sh.values()) + [self.preview] * bool(self.preview)


def _write_textures(scene: Scene, part: BakedPart, tex_dir: Path, prefix: str, fmt: str = "exr",
                    stitch_seams: bool = True) -> _Textures:
    """The part's light maps in `fmt` (rbvk.bake.textures.TEXTURE_FORMATS), and the lit
    map's PNG preview (`PREFIX.lit.preview.png`, which the layer does not name). With
    `stitch_seams`, the maps agree across the seams where charts meet on one surface
    (rbvk.bake.seams); the lit map only where both sides have the same material."""
    from .textures import with_gutter, write_preview_png, write_texture

    write = partial(write_texture, fmt=fmt)
    atlas, result = part.atlas, part.result
    covered = atlas.covered
    albedo, emission = texel_materials(scene, atlas)
    lit = albedo * result.irradiance / np.pi + emission
    lighting, lit_map = _seam_stitching(scene, part, albedo, emission, stitch_seams)
    meta = {"rbvk:quantity": "irradiance W m^-2 (UsdLux units), front side", "rbvk:uvSet": "st1",
            "rbvk:directions": result.directions, "rbvk:bounces": result.bounces,
            "rbvk:estimatedRelativeRmsError": f"{result.error:.4g}", "rbvk:denoised": result.denoised or "no"}
    irr_path, lit_path = tex_dir / f"{prefix}.irradiance.exr", tex_dir / f"{prefix}.lit.exr"
    alpha = covered[..., None].astype(np.float32)
    # the lighting maps (irradiance, SH) share one seam solve: their channels side by side
    sh_names = SH_NAMES[:result.sh.shape[2]] if result.sh is not None else []
    maps = [with_gutter(result.irradiance, covered)] + [with_gutter(result.sh[..., k, :], covered, lowest=None)
                                                        for k in range(len(sh_names))]
    maps = np.split(lighting(np.concatenate(maps, axis=2)), len(maps), axis=2)
    write(irr_path, np.concatenate([maps[0], alpha], axis=2), meta)
    write(lit_path, lit_map(with_gutter(lit, covered)), {**meta, "rbvk:quantity": "albedo * irradiance / pi + emission"})
    preview_path = tex_dir / f"{prefix}.lit.preview.png"
    write_preview_png(preview_path, lit, covered)
    sh_files = {}
    for name, sh_map in zip(sh_names, maps[1:]):
        sh_path = tex_dir / f"{prefix}.sh.{name}.exr"
        write(sh_path, sh_map,
              {**meta, "rbvk:quantity": f"SH {name} of incident radiance ({SH_UNITS})", "rbvk:shBasis": SH_BASIS})
        sh_files[name] = f"textures/{sh_path.name}"
    return _Textures(f"textures/{irr_path.name}", f"textures/{lit_path.name}", sh_files,
                     f"textures/{preview_path.name}")


def _seam_stitching(scene: Scene, part: BakedPart, albedo: np.ndarray, emission: np.ndarray, stitch_seams: bool):
    """(lighting, lit): what stitches the part's lighting maps (irradiance, SH) and its
    lit map across their seams (rbvk.bake.seams), or leaves them as they are."""
    from .seams import find_seams, stitch

    if not stitch_seams:
        return (lambda image: image), (lambda image: image)
    atlas = part.atlas
    held = None if part.groups is None else np.flatnonzero(np.isin(scene.groups, part.groups))
    seams = find_seams(scene.triangles, atlas.uvs, atlas.width, atlas.height, held)
    same_material = seams.where(seams.agreeing(np.concatenate([albedo, emission], axis=2), atlas.covered))
    if seams.edges:
        log.info("seams: %d shared edges where charts meet on one surface, stitched at %d samples "
                 "(the lit map at the %d where both sides have the same material)",
                 seams.edges, seams.samples, same_material.samples)
    return (partial(stitch, seams=seams, covered=atlas.covered),
            partial(stitch, seams=same_material, covered=atlas.covered))


def _baked_meshes(scene: Scene, part: BakedPart, textures: _Textures, options: BakeOptions) -> list:
    """The layer's overs for the meshes of `part`: light-map UVs (st1) and textures."""
    from pxr import Usd, UsdGeom

    from ..usd_io.bake_layer import BakedMesh

    atlas, meshes, sc, source = part.atlas, [], scene.meshes, scene.stage
    orders = mesh_sh_orders(sc.prim_paths, scene.materials, options.sh) if textures.sh else {}
    for i, prim in enumerate(sc.prim_paths):
        if part.groups is not None and i not in part.groups:
            continue
        sel = np.flatnonzero(sc.tri_prim == i)
        uvs = atlas.uvs[sel]
        layout = None
        if sc.tri_instance is not None and (sc.tri_instance[sel] >= 0).any():
            layout = atlas.instanced.get(sc.prim_instancer.get(i))
            if layout is None or i not in layout.proto_uvs:
                _warn(scene, f"{prim}: point-instanced: its light map is not written back (nested instancers or "
                             "a sector bake)")
                continue
            # one instance's triangles: the prototype's st1; each instance scales it
            sel = sel[sc.tri_instance[sel] == sc.tri_instance[sel][0]]
            uvs = layout.proto_uvs[i]
        n_fv = len(UsdGeom.Mesh(source.GetPrimAtPath(prim)).GetFaceVertexIndicesAttr().Get(options.frame or
                                                                                        Usd.TimeCode.Default()))
        st1 = np.zeros((n_fv, 2), np.float32)
        uv = np.stack([uvs[..., 0], 1.0 - uvs[..., 1]], axis=-1)  # (n, 3, 2) in st
        st1[sc.tri_corners[sel].ravel()] = uv.reshape(-1, 2)
        # A polygon whose triangles xatlas put in different charts has one face-vertex with
        # two UVs; face-varying st1 can hold only one, so those faces would sample wrongly.
        split = np.abs(st1[sc.tri_corners[sel]] - uv).max(axis=(1, 2)) > 1e-6
        if split.any():
            _warn(scene, f"{prim}: primvars:st1: {int(split.sum())} triangles of polygons split across "
                         "light-map charts; their light map is sampled from one chart")
        meshes.append(BakedMesh(prim, st1, textures.irradiance, textures.lit, textures.sh, orders.get(prim, 0),
                                point_instanced=layout is not None))
    return meshes
