"""`rbvk render` of a stage lit anew every frame (no bake): the dynamic renderer.

A frame, in order (`DynamicRenderer.render`; the host side is `render_frames` and the
window's loop):

1. **scene** at the frame's time (`dynamic_scene`: meshes, materials, lights re-read
   when the stage is animated) and its vertex streams (`scene_buffers`);
2. **camera** (`camera.usd_view`, or the window's controls);
3. **lights** as shadow-mapped samples (`light_samples`);
4. **G-buffer** (`passes/gbuffer.py`, interface in `render/gbuffer.py`; Phong-tessellated and
   displaced meshes through the tessellation stages, `render/tessellation_buffers.py`);
5. **direct light**: each sample's shadow map and irradiance (`passes/direct_light.py`);
6. **GI** (`gi_stage`): with `--estimator vpl`, the VPL passes' indirect radiance, when
   they are in the build (`available_estimators()`); with `bidir` (the default) also the
   eye subpaths along ray-bundles, MIS-combined with the VPLs (`eye_bounces` of them
   through the frame's kept bundles; by default as many as the albedo needs, `bounces.py`);
   its GPU ms are `gi/<pass>`;
7. **temporal** (`--temporal on`, the default, or `--estimator reference`): the direct
   irradiance and indirect radiance accumulated into a running mean while nothing moves,
   blended with their reprojected history when the camera or geometry moves
   (`passes/temporal.py`; when history is accumulated, reprojected or reset: `history.py`);
   **compose**: albedo / pi x irradiance + emission (+ unoccluded dome ambient), times
   the exposure, and where no surface is the DomeLight along the pixel's ray
   (`passes/compose.py`, rbvk.render.dome_background);
8. **tone map** to the sRGB display image (`passes/tonemap.py`).

GPU milliseconds of each pass come from timestamps around it (`DynamicRenderer.gpu_ms`).
A frame that re-randomises its estimator (temporal filtering and the reference do:
`RenderOptions.resamples`) seeds its area-light points and the GI stage's VPLs with its
frame index (`DynamicRenderer.sample_seed`).
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import vulkan as vk

from ..layouts import FRAME_BINDINGS
from ..passes.compose import ComposePass
from ..passes.direct_light import DirectLightPass
from ..passes.gbuffer import GBufferPass
from ..passes.tonemap import TonemapPass
from ..vk import sync
from ..vk.descriptors import DescriptorSet, DescriptorSetLayout
from ..vk.errors import RbvkError
from ..vk.image import SAMPLED, STORAGE, TRANSFER_DST, TRANSFER_SRC, Image, Sampler
from ..vk.query import TimestampPool
from .gbuffer import GBuffer
from .light_samples import FrameLights
from .scene_buffers import SceneBuffers

log = logging.getLogger("rbvk.render")

#: Estimators of issue 4: direct only; VPLs and bidirectional (VPLs and ray-bundle eye
#: subpaths by MIS) when the GI passes are in the build; the accumulated reference
#: (direct light, plus the VPL GI passes where they are in the build).
ESTIMATORS = ("direct", "vpl", "bidir", "reference")
PASSES = ("gbuffer", "direct", "temporal", "compose", "tonemap")
RADIANCE = vk.VK_FORMAT_R32G32B32A32_SFLOAT
DISPLAY = vk.VK_FORMAT_R8G8B8A8_UNORM


def available_estimators() -> tuple[str, ...]:
    from .gi_stage import gi_available

    return ("direct", "vpl", "bidir", "reference") if gi_available() else ("direct", "reference")


def check_estimator(estimator: str) -> None:
    available = available_estimators()
    if estimator not in available:
        what = ("this estimator is" if "vpl" in available else
                "the GI passes (VPLs from reflective shadow maps, imperfect shadow maps, interleaved sampling, "
                "the bidirectional estimator) are")
        raise RbvkError(f"--estimator {estimator}: {what} not in this build yet; available: {', '.join(available)}")


@dataclass
class RenderOptions:
    width: int = 640
    height: int = 480
    camera: str = "/Camera"
    estimator: str = "bidir"
    light_samples: int = 4  # points a rect, disk or cylinder light is sampled with
    cube_face: int = 256
    ortho_size: int = 1024
    shadows: bool = True
    direct: bool = True
    exposure_scale: float = 1.0  # the user's factor on the camera's exposure
    tonemap: str = "clamp"  # display transform (rbvk.render.tonemap.TONEMAPS)
    eye_directions: int = 16  # bidir: ray-bundle directions a frame (eye subpaths)
    eye_bundle_res: int = 256  # bidir: their resolution R (R x R rays each)
    eye_bounces: int | None = None  # bidir: eye-path bounces through the kept bundles; None: from the albedo
    bundle_geometry: str = "triangles"  # bidir: bundles from the triangles, or from point splats (imperfect)
    splat_points: int = 16384  # bidir with points: scene points (raised until their discs fit; bundle_splat.py)
    temporal: bool = True  # reprojection while something moves, the running mean while still (history.py)
    temporal_alpha: float = 0.15  # the current frame's weight in the temporal blend
    resample: bool | None = None  # re-randomise the estimator every frame; None: with temporal or reference
    tessellation: str = "auto"  # G-buffer tessellation: auto (the scene's), off, phong (every mesh too)
    background: bool = True  # the DomeLight where no surface is (False: black, alpha 0)

    @property
    def resamples(self) -> bool:
        if self.resample is not None:
            return self.resample
        return self.temporal or self.estimator == "reference"


class DynamicRenderer:
    """Owns the frame's images and passes for one size; `render()` runs one frame."""

    def __init__(self, device, commands, scene, options: RenderOptions):
        self.device, self.commands, self.scene, self.options = device, commands, scene, options
        w, h = options.width, options.height
        self._owned: list = []
        try:
            self.gbuffer = self._own(GBuffer(device, w, h, scene.centre))
            self.irradiance = self._own(Image(device, w, h, RADIANCE, STORAGE | TRANSFER_DST | TRANSFER_SRC | SAMPLED,
                                              "frame/irradiance"))
            self.radiance = self._own(Image(device, w, h, RADIANCE, STORAGE | TRANSFER_SRC, "frame/radiance"))
            self.display = self._own(Image(device, w, h, DISPLAY, STORAGE | TRANSFER_SRC | SAMPLED, "frame/display"))
            self.sampler = self._own(Sampler(device, "frame/nearest", linear=False))
            self.dome_image, self.dome_sampler = self._dome_texture()
            self.set_layout = self._own(DescriptorSetLayout(device, FRAME_BINDINGS))
            self.frame_set = self._own(DescriptorSet(self.set_layout, "frame/descriptors"))
            self.scene_buffers = self._own(SceneBuffers(device, commands))
            self.tess_buffers = None  # the tessellated meshes' streams, only when the scene has some
            self.gbuffer_pass = self.direct_pass = None
            self._sync_tessellation()
            self.direct_pass = self._own(DirectLightPass(device, commands, self.set_layout, options.cube_face,
                                                         options.ortho_size))
            self.direct_pass.set_tessellation(self.tess_buffers)
            self.compose_pass = self._own(ComposePass(device, self.set_layout))
            self.tonemap_pass = self._own(TonemapPass(device, self.set_layout, options.tonemap))
            self.timer = self._own(TimestampPool(device, len(PASSES) + 2, "frame/timestamps"))
            self.gi = None  # the GI stage, built when an estimator needs it (set_estimator)
            self.temporal = None  # the temporal pass, built while temporal or reference is on
            self.frame_cmd = commands.allocate("frame/commands")
            self.compose_cmd = commands.allocate("frame/compose_commands")
        except BaseException:
            self.destroy()
            raise
        with commands.one_shot("frame/layouts") as cmd:
            for img in (self.irradiance, self.radiance, self.display):
                img.transition(cmd, vk.VK_IMAGE_LAYOUT_GENERAL)
            for img in self.gbuffer.colors:  # sampled before the first G-buffer pass? never; bound, so valid
                img.transition(cmd, vk.VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL)
        for name in ("position", "normal", "albedo", "emission", "motion"):
            self.frame_set.write(f"u_gb_{name}", self.gbuffer.images[name], self.sampler)
        self.direct_pass.bind_maps(self.frame_set, self.sampler)
        for name, img in (("s_frame_irradiance", self.irradiance), ("s_frame_radiance", self.radiance),
                          ("s_display", self.display)):
            self.frame_set.write(name, img)
        self._bind_indirect()
        self.frame_set.write("u_sky", self.dome_image, self.dome_sampler)
        self.scene_buffers.update(scene.triangles, scene.centre, scene.albedo, scene.emission, scene.objects)
        self._uploaded = scene.triangles  # the geometry the G-buffer shows (the next frame's "previous")
        # Bumped only when a time sample really moves the geometry (update_scene): a stage
        # that authors a time range but nothing in it (the Cornell box's 1..1) re-reads the
        # same triangles every --frames step, and those frames must still accumulate.
        self._geometry_version = 0
        self._moved = False  # the previous-position stream differs from the current one
        self._fresh_motion = False  # update_scene ran since the last frame
        self._history_key = None
        self.frame_index = 0  # frames rendered: the seed of re-randomised estimators
        self.accumulated = 0  # frames in the running mean shown (1 after any change; 0: no temporal pass)
        self._bounces = None  # (triangle count, K, why) of the albedo's default (default_bounces)
        self.gpu_ms: dict[str, float] = {}
        self.set_estimator(options.estimator)

    def _sync_tessellation(self) -> None:
        """(Re)build the G-buffer pass, with the tessellated meshes' buffers when the
        scene has Phong-tessellated or displaced meshes (their count may change with the
        topology at a time sample)."""
        from .tessellation_buffers import TessellationBuffers

        tess = self.scene.tessellation
        if self.gbuffer_pass is not None:
            have = self.tess_buffers.tessellation.mask if self.tess_buffers is not None else None
            if (tess is None and have is None) or (tess is not None and have is not None
                                                   and np.array_equal(tess.mask, have)):
                return
            self.direct_pass.set_tessellation(None)
            for r in (self.gbuffer_pass, self.tess_buffers):
                if r is not None:
                    r.destroy()
                    self._owned.remove(r)
            self.tess_buffers = None
        if tess is not None:
            self.tess_buffers = self._own(TessellationBuffers(self.device, self.commands, tess, self.scene.triangles))
        self.gbuffer_pass = self._own(GBufferPass(self.device, self.gbuffer, self.tess_buffers))
        if self.direct_pass is not None:  # built after the first G-buffer pass
            self.direct_pass.set_tessellation(self.tess_buffers)

    def _dome_texture(self):
        """(image, sampler) of the DomeLight's lat-long texture, u_sky: the stage's at the
        first frame, uploaded once (a 1 x 1 stand-in without one: a bound descriptor must
        be valid); the background's radiance and orientation come with every frame."""
        from .dome_background import stage_dome

        dome = stage_dome(self.scene.lights)
        pixels = dome.texture if dome is not None and dome.texture is not None else np.ones((1, 1, 3))
        rgba = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,))], axis=2).astype(np.float32)
        image = self._own(Image(self.device, rgba.shape[1], rgba.shape[0], vk.VK_FORMAT_R32G32B32A32_SFLOAT,
                                SAMPLED | TRANSFER_DST, "frame/dome"))
        image.upload(self.commands, rgba)
        return image, self._own(Sampler(self.device, "frame/dome_sampler", repeat_u=True))

    def _bind_indirect(self) -> None:
        # Without a GI stage compose never reads u_indirect (flags.x = 0), but a bound
        # descriptor must still be valid: it then names the irradiance image.
        image = self.gi.image if self.gi is not None else self.irradiance
        self.frame_set.write("u_indirect", image, self.sampler, image_layout=vk.VK_IMAGE_LAYOUT_GENERAL)

    @property
    def eye_bounces(self) -> int:
        """The options' eye bounces, or the scene's default from its albedo (logged once a topology)."""
        if self.options.eye_bounces is not None:
            return int(self.options.eye_bounces)
        from .bounces import default_bounces

        if self._bounces is None or self._bounces[0] != len(self.scene.triangles):
            k, why = default_bounces(self.scene.triangles, self.scene.albedo)
            if k > 1 and self.options.eye_directions < 2:  # eye_paths refuses: no other kept bundle to continue in
                k, why = 1, f"one ray-bundle direction a frame: no bundle to bounce on through ({why})"
            self._bounces = (len(self.scene.triangles), k, why)
            if self.options.estimator == "bidir":
                log.info("eye bounces: %d (%s)", k, why)
        return self._bounces[1]

    def set_estimator(self, estimator: str) -> None:
        """Build or drop the GI stage for `estimator` (checked by check_estimator)."""
        from .gi_stage import GiStage, gi_available

        check_estimator(estimator)
        self.options.estimator = estimator
        wants_gi = (estimator in ("vpl", "bidir") or estimator == "reference" and gi_available()) \
            and len(self.scene.triangles) > 0
        gi_kind = "bidir" if estimator == "bidir" else "vpl"  # the reference accumulates VPL frames
        stale = self.gi is not None and (self.gi.estimator != gi_kind or gi_kind == "bidir" and (
            self.gi.bundle_geometry, self.gi.splat_points, self.gi.eye_bounces) != (
            self.options.bundle_geometry, self.options.splat_points, self.eye_bounces))
        if self.gi is not None and (not wants_gi or stale):
            self.gi.destroy()
            self._owned.remove(self.gi)
            self.gi = None
        if wants_gi and self.gi is None:
            o = self.options
            self.gi = self._own(GiStage(self.device, self.commands, self.scene, o.width, o.height, gi_kind,
                                        o.eye_directions, o.eye_bundle_res, o.light_samples, self.eye_bounces,
                                        bundle_geometry=o.bundle_geometry, splat_points=o.splat_points))
        self._bind_indirect()
        self._sync_temporal()

    def _sync_temporal(self) -> None:
        """Build the temporal pass while temporal filtering or the reference is on (with
        an indirect history while there is a GI stage); drop it otherwise."""
        from ..passes.temporal import TemporalPass

        o = self.options
        wanted = o.temporal or o.estimator == "reference"
        indirect = self.gi is not None
        if self.temporal is not None and (not wanted or self.temporal.indirect != indirect):
            self.temporal.destroy()
            self._owned.remove(self.temporal)
            self.temporal, self._history_key = None, None
            self._bind_indirect()  # compose may have read the dropped pass's indirect image
        if wanted and self.temporal is None:
            self.temporal = self._own(TemporalPass(self.device, self.commands, self.set_layout, o.width, o.height,
                                                   indirect))
            self._history_key = None

    def sample_seed(self) -> int | None:
        """The seed of this frame's random choices (its index), None when the options
        keep the estimator fixed."""
        return self.frame_index if self.options.resamples else None

    def _own(self, resource):
        self._owned.append(resource)
        return resource

    def update_scene(self) -> None:
        """Upload the scene's geometry after `scene.set_time` moved it."""
        s = self.scene
        previous = self._uploaded if self._uploaded.shape == s.triangles.shape else None
        if previous is not None and np.array_equal(previous, s.triangles):
            return  # the time step moved nothing: keep the buffers, the GI stage and the running mean
        self.scene_buffers.update(s.triangles, s.centre, s.albedo, s.emission, s.objects, previous)
        before = self.tess_buffers.tessellation if self.tess_buffers is not None and previous is not None else None
        self._sync_tessellation()
        if self.tess_buffers is not None:
            same = before is not None and np.array_equal(before.mask, s.tessellation.mask)
            self.tess_buffers.update(s.tessellation, s.triangles, before if same else None)
        self._geometry_version += 1
        self._uploaded, self._moved, self._fresh_motion = s.triangles, previous is not None, True
        if self.gi is not None:
            self.gi.update_scene()
            self._bind_indirect()

    def render(self, view, lights: FrameLights, after=None) -> dict[str, float]:
        """Stages 4-8 of one frame; `after(cmd)` records more work (a swapchain blit)
        into the same submission. Returns and keeps `gpu_ms` ({pass: ms})."""
        from ..passes.temporal import ACCUMULATE
        from .history import HistoryKey, history_mode

        o, s = self.options, self.scene
        w, h = o.width, o.height
        samples = lights.samples if o.direct else []
        if self._moved and not self._fresh_motion:  # nothing moved since: the previous positions are the current
            self.scene_buffers.update(s.triangles, s.centre, s.albedo, s.emission, s.objects)
            if self.tess_buffers is not None:
                self.tess_buffers.update(s.tessellation, s.triangles)
            self._moved = False
        self._fresh_motion = False
        self._sync_temporal()
        mode = None
        if self.temporal is not None:
            key = HistoryKey(lights.signature.tobytes(), (o.estimator, o.direct, o.shadows, o.light_samples,
                                                          self.gi is not None, self.eye_bounces, o.bundle_geometry),
                             len(s.triangles),
                             view.camera_to_world.tobytes() + view.projection.tobytes(), self._geometry_version)
            mode = history_mode(self._history_key, key, o.estimator == "reference")
            self._history_key = key
            # a still frame joins the running mean; any change starts a new one from this frame
            self.accumulated = self.accumulated + 1 if mode == ACCUMULATE else 1
            if self.gi is not None:  # compose reads the filtered indirect radiance
                self.temporal.bind_current_indirect(self.gi.image, self.sampler)
                self.frame_set.write("u_indirect", self.temporal.next_indirect, self.sampler,
                                     image_layout=vk.VK_IMAGE_LAYOUT_GENERAL)
            else:
                self.temporal.bind_current_indirect(self.irradiance, self.sampler)
        else:
            self.accumulated = 0
        self.direct_pass.set_profiles(lights.ies)  # before the frame set is bound in the recording
        with self.frame_cmd.record() as cmd:
            self.timer.reset(cmd)
            self.timer.mark(cmd, "gbuffer")                                                   # 4. G-buffer
            level = 1.0
            if self.tess_buffers is not None:  # one level for the G-buffer and the shadow maps
                level = self.tess_buffers.level(s.triangles, view.eye, view.world_to_clip(np.zeros(3)), h)
                self.tess_buffers.set_level(level)
            self.gbuffer_pass.record(cmd, self.scene_buffers, view.world_to_clip(s.centre), view.eye - s.centre, level)
            self.timer.mark(cmd, "direct")                                                    # 5. direct light
            sync.memory_barrier(cmd, sync.COMPUTE, sync.TRANSFER, sync.SHADER_RW, sync.TRANSFER_W)
            self.irradiance.clear_float(cmd, 0.0)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
            self.direct_pass.record(cmd, self.scene_buffers, samples, self.frame_set, w, h, s.radius, o.shadows)
            if self.gi is None:
                self._record_compose(cmd, view, lights, after, mode)
            else:
                self.timer.mark(cmd, "_gi")  # GI runs in its own submissions: this interval is dropped
        self.frame_cmd.submit(wait=True)
        gi_ms = {}
        if self.gi is not None:                                                               # 6. GI
            gi_ms = self.gi.run(self.gbuffer, self.sample_seed())
            with self.compose_cmd.record() as cmd:
                self._record_compose(cmd, view, lights, after, mode)
            self.compose_cmd.submit(wait=True)
        self.frame_index += 1
        self.gpu_ms = {k: v for k, v in self.timer.intervals().items() if not k.startswith("_")} | gi_ms
        return self.gpu_ms

    def _record_compose(self, cmd, view, lights: FrameLights, after, mode) -> None:
        o, s = self.options, self.scene
        w, h = o.width, o.height
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        if mode is not None:                                                                  # 7. temporal
            self.timer.mark(cmd, "temporal")
            self.temporal.record(cmd, self.frame_set, mode, view.world_to_clip(s.centre), view.eye - s.centre,
                                 o.temporal_alpha)
            sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        self.timer.mark(cmd, "compose")                                                       # 7. compose
        dome = lights.dome if o.background else None
        sky = None
        if dome is not None and dome.texture is not None:  # the texture uploaded at the start (_dome_texture)
            from .dome_background import ray_basis

            sky = ray_basis(dome, view.world_to_clip(s.centre), view.eye - s.centre, w, h)
        self.compose_pass.record(cmd, self.frame_set, w, h, lights.ambient,
                                 dome.radiance if dome is not None else np.zeros(3),
                                 view.exposure * o.exposure_scale, indirect=self.gi is not None, sky=sky)
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE, sync.SHADER_RW, sync.SHADER_RW)
        self.timer.mark(cmd, "tonemap")                                                       # 8. tone map
        self.tonemap_pass.record(cmd, self.frame_set, w, h)
        self.timer.mark(cmd, "end")
        sync.memory_barrier(cmd, sync.COMPUTE, sync.COMPUTE | sync.TRANSFER, sync.SHADER_RW,
                            sync.SHADER_RW | sync.TRANSFER_RW)
        if after is not None:
            after(cmd)

    def read_radiance(self) -> np.ndarray:
        """(H, W, 4) exposed linear radiance of the last frame."""
        return self.radiance.read(self.commands)

    def read_display(self) -> np.ndarray:
        """(H, W, 4) uint8 sRGB display image of the last frame."""
        return self.display.read(self.commands)

    def destroy(self) -> None:
        for name in ("frame_cmd", "compose_cmd"):
            cmd = getattr(self, name, None)
            if cmd is not None:
                cmd.free()
        for r in reversed(self._owned):
            r.destroy()
        self._owned = []


def device_features(scene) -> tuple[str, ...]:
    """Device features the scene needs: the tessellation stages only for Phong-tessellated
    or displaced meshes."""
    return ("tessellationShader",) if scene.tessellation is not None else ()


def frame_times(scene, frames: int, start: float | None, step: float) -> list[float | None]:
    """Time codes of `frames` frames: from `start` (default: the stage's start time
    code) by `step`; a stage without time samples renders its default time."""
    if start is None and not scene.animated:
        return [None] * frames
    t0 = float(scene.stage.GetStartTimeCode()) if start is None else float(start)
    return [t0 + i * step for i in range(frames)]


def frame_view(scene, options: RenderOptions, time, warned: set):
    from .camera import framing_view, usd_view

    prim = scene.stage.GetPrimAtPath(options.camera)
    if not prim:
        if options.camera not in warned:
            warned.add(options.camera)
            log.warning("%s: %s: no such camera prim: framing the whole scene instead", scene.path, options.camera)
        return framing_view(scene.centre, scene.radius, scene.up_axis, options.width, options.height)
    return usd_view(scene.stage, options.camera, options.width, options.height, time)


def frame_lights(scene, options: RenderOptions, renderer: DynamicRenderer, light_offset=None) -> FrameLights:
    """Stage 3: the lights as samples for the renderer's next frame (re-randomised with its
    `sample_seed` when the options ask for it)."""
    from .light_samples import light_samples

    return light_samples(scene.lights, scene.centre, scene.radius, options.light_samples, light_offset,
                         renderer.sample_seed())


def log_new_warnings(scene, extra=(), seen: set | None = None) -> None:
    seen = set() if seen is None else seen
    for w in list(scene.new_warnings()) + list(extra):
        if w not in seen:
            seen.add(w)
            log.warning("%s", w)


def render_frames(stage: Path, output_dir: Path, frames: int, options: RenderOptions, fmt: str = "exr",
                  start: float | None = None, step: float = 1.0, device_name: str | None = None,
                  progress=None) -> list[Path]:
    """Headless: `frames` frames written as `output_dir/frame_NNNN.exr` (linear, exposed
    radiance) or `.png` (the tone-mapped display image); with temporal on (the default) a
    still stage's frame i is the running mean of frames 0..i, so the last is the best.
    `progress(i, time, path, gpu_ms, accumulated)` after each. Returns the paths."""
    from ..vk.commands import CommandPool
    from ..vk.device import Device
    from .dynamic_scene import load_dynamic_scene
    from .offline import check_image_size, write_image, write_png

    check_estimator(options.estimator)
    scene = load_dynamic_scene(stage, start, options.tessellation)                            # 1. scene
    times = frame_times(scene, frames, start, step)
    seen: set = set()
    written = []
    with Device(device_name, features=device_features(scene)) as device, \
            CommandPool(device, "render/commands") as commands:
        check_image_size(device, options.width, options.height)
        renderer = DynamicRenderer(device, commands, scene, options)
        try:
            for i, t in enumerate(times):
                if scene.set_time(t):                                                         # 1. at time t
                    renderer.update_scene()
                view = frame_view(scene, options, t, seen)                                    # 2. camera
                lights = frame_lights(scene, options, renderer)                                  # 3. lights
                log_new_warnings(scene, lights.warnings, seen)
                gpu_ms = renderer.render(view, lights)                                        # 4-8
                path = Path(output_dir) / f"frame_{i:04d}.{fmt}"
                if fmt == "png":
                    write_png(path, renderer.read_display())
                else:
                    write_image(path, renderer.read_radiance())
                written.append(path)
                if progress is not None:
                    progress(i, t, path, gpu_ms, renderer.accumulated)
        finally:
            renderer.destroy()
    return written
