"""Eye subpaths of the bidirectional estimator, one frame: what the GI stage plugs in.

`EyePaths(device, commands, triangles, albedo, centre, radius, width, height)` owns:

1. a ray-bundle tracer (its own BundleGeometry, centred where the G-buffer's positions
   are, with a pixel of margin for the jitter) with the connection pass as its consumer
   (rbvk/passes/eye_bundle.py): K directions a frame (spherical Fibonacci under a fresh
   random rotation, so stratified and re-randomised every frame) at R x R, each bundle's
   pixel grid jittered by a fresh sub-pixel offset, traced as one batch; with
   `bundle_geometry="points"` the bundles are filled from point splats instead of the
   triangles (the seed's imperfect ray-bundle tracing, rbvk/passes/bundle_splat.py:
   `splat_points` points, drawn once per scene with their own random stream, so the
   directions are those the triangles would get);
2. the direct light at the bounce points y: the same DirectLightPass as the frame's
   direct light (its own shadow maps, rendered again from the same light samples, since
   the frame's are gone by then) run over the eye atlas as a G-buffer, with the lights
   that cast VPLs (rsm_light.casts_vpls), so the eye and VPL strategies estimate the same
   one-bounce integral;
3. with `bounces` K > 1 (the seed's multi-bounce rendering), every bundle of the frame
   kept (rbvk/passes/eye_bounce.py's BundleArchive, a second tracer consumer) and, per
   further bounce, each path continued in a randomly chosen kept bundle, its new vertex
   lit by the same direct pass (over the path atlas); the light of bounces 2..K joins the
   shade with MIS weight 1 (no VPL strategy reaches those paths). K = 1 builds none of it;
4. the shade (rbvk/passes/eye_shade.py), recorded by `record_shade` into the VPL frame's
   submission between the gather and the filter (IndirectLight.frame's `before_filter`),
   where the frame's VPLs exist.

`trace(lights, position, normal)` runs 1 and 2; `gpu_ms` holds their GPU times
(`eye_trace`: count, raster and walk of the K bundles; `eye_bundle`: the connection;
`eye_direct`: shadow maps and lighting of the atlas; `eye_bounce`: keeping the bundles
and the further bounces' steps; `eye_bounce_direct`: their shadow maps and lighting) and,
after the shade, `eye_shade`.
"""
from __future__ import annotations

import numpy as np
import vulkan as vk

from ...bundle.directions import bundle_directions
from ...bundle.geometry import BundleGeometry
from ...bundle.tracer import RayBundleTracer
from ...layouts import FRAME_BINDINGS
from ...passes.bundle_splat import SplatPoints, splat_raster
from ...passes.direct_light import DirectLightPass
from ...passes.eye_bounce import BundleArchive, EyeBouncePass
from ...passes.eye_bundle import GENERAL, READ_ONLY, EyeAtlas, EyeBundlePass
from ...passes.eye_shade import EyeShadePass
from ...vk import sync
from ...vk.descriptors import DescriptorSet, DescriptorSetLayout
from ...vk.errors import RbvkError
from ...vk.query import TimestampPool
from ..light_samples import light_samples
from ..scene_buffers import SceneBuffers
from .rsm_light import casts_vpls


class EyePaths:
    def __init__(self, device, commands, triangles: np.ndarray, albedo: np.ndarray, centre, radius: float,
                 width: int, height: int, *, directions: int = 16, resolution: int = 256, light_samples: int = 4,
                 cube_face: int = 256, ortho_size: int = 1024, mis_beta: float = 2.0, seed: int = 0,
                 bounces: int = 1, bundle_geometry: str = "triangles", splat_points: int = 16384,
                 splat_coverage: float = 3.0):
        self.device, self.commands = device, commands
        self.bounces = int(bounces)
        if self.bounces < 1 or self.bounces > 1 and directions < 2:
            raise RbvkError(f"eye subpaths of {bounces} bounces need at least one bounce, and more than one "
                            f"need at least 2 directions a frame (got {directions})")
        self.centre, self.radius = np.asarray(centre, np.float64), float(radius)
        self.light_sample_count = int(light_samples)
        self.rng = np.random.default_rng(seed)
        tris = np.asarray(triangles, np.float64).reshape(-1, 3, 3)
        self._owned = []
        try:
            own = self._owned.append
            self.geometry = BundleGeometry(device, commands, tris, bounds=(self.centre, self.radius),
                                           margin=2.0 / resolution)
            own(self.geometry)
            self.splats = None
            if bundle_geometry == "points":
                self.splats = SplatPoints.sample(tris - self.geometry.center, splat_points,
                                                 2.0 * self.geometry.radius / resolution,
                                                 np.random.default_rng([seed, 2]), splat_coverage)
            elif bundle_geometry != "triangles":
                raise ValueError(f"bundle geometry must be triangles or points, got {bundle_geometry!r}")
            self.tracer = RayBundleTracer(device, self.geometry, resolution,
                                          raster=None if self.splats is None else splat_raster(self.splats))
            own(self.tracer)
            self.atlas = EyeAtlas(device, commands, width, height, directions, albedo)
            own(self.atlas)
            self.connect = EyeBundlePass(device, self.tracer, self.atlas)
            own(self.connect)
            self.shade = EyeShadePass(device, self.atlas, mis_beta)
            own(self.shade)
            self.scene_buffers = SceneBuffers(device, commands)
            own(self.scene_buffers)
            self.scene_buffers.update(tris, self.centre, np.asarray(albedo, np.float64).reshape(-1, 3),
                                      np.zeros((len(tris), 3)))
            self.frame_layout = DescriptorSetLayout(device, FRAME_BINDINGS, "eye/frame_set_layout")
            own(self.frame_layout)
            self.frame_set = DescriptorSet(self.frame_layout, "eye/frame_set")
            own(self.frame_set)
            self.direct = DirectLightPass(device, commands, self.frame_layout, cube_face, ortho_size)
            own(self.direct)
            self.timer = TimestampPool(device, 8, "eye/timer")
            own(self.timer)
            self.archive = self.bounce = self.bounce_set = None
            if self.bounces > 1:
                def rebind(archive):  # the kept lists grew: point the bounce step at them
                    if self.bounce is not None:
                        self.bounce.bind_archive(archive)
                self.archive = BundleArchive(device, self.tracer, directions, on_resize=rebind)
                own(self.archive)
                self.bounce = EyeBouncePass(device, self.tracer, self.atlas, self.archive, tris - self.centre)
                own(self.bounce)
                self.bounce_set = DescriptorSet(self.frame_layout, "eye/bounce_frame_set")
                own(self.bounce_set)
                self.bounce_timer = TimestampPool(device, 2 * self.bounces + 1, "eye/bounce_timer")
                own(self.bounce_timer)
        except BaseException:
            self.destroy()
            raise
        a = self.atlas
        # The atlas as the direct pass's G-buffer; bindings it never reads name atlas images.
        for name, image in (("u_gb_position", a.position), ("u_gb_normal", a.normal), ("u_gb_albedo", a.albedo),
                            ("u_gb_emission", a.albedo), ("u_indirect", a.direct),
                            ("u_gb_motion", a.position), ("u_sky", a.position)):
            self.frame_set.write(name, image, a.sampler, image_layout=GENERAL)
        for name in ("s_frame_irradiance", "s_frame_radiance", "s_display"):
            self.frame_set.write(name, a.direct)
        self.direct.bind_maps(self.frame_set, a.sampler)
        if self.bounce is not None:  # the path atlas as the direct pass's G-buffer, likewise
            b = self.bounce.images
            for name, image in (("u_gb_position", b["position"]), ("u_gb_normal", b["normal"]),
                                ("u_gb_albedo", b["albedo"]), ("u_gb_emission", b["albedo"]),
                                ("u_indirect", b["direct"]), ("u_gb_motion", b["position"]),
                                ("u_sky", b["position"])):
                self.bounce_set.write(name, image, a.sampler, image_layout=GENERAL)
            for name in ("s_frame_irradiance", "s_frame_radiance", "s_display"):
                self.bounce_set.write(name, b["direct"])
            self.direct.bind_maps(self.bounce_set, a.sampler)
        self.consumers = [self.connect] + ([self.archive] if self.archive is not None else [])
        self.tracer.set_consumers(self.consumers)
        self.gpu_ms: dict[str, float] = {}
        self.directions: np.ndarray | None = None

    @property
    def eye_density(self) -> float:
        return self.shade.eye_density

    def trace(self, lights, position, normal, image_layout: int = READ_ONLY) -> None:
        """Bundles and their connection, then the direct light at every bounce point."""
        if self.atlas.set_gbuffer(position, normal, image_layout):
            self.tracer.set_consumers(self.consumers)  # the set changed: record again
        k = self.atlas.directions
        self.directions = bundle_directions(k, int(self.rng.integers(2 ** 31)))
        jitter = self.rng.uniform(-0.5, 0.5, (k, 2))
        ms = {"eye_trace": 0.0, "eye_bundle": 0.0}
        if self.geometry.triangle_count:
            for stat in self.tracer.trace_batch(self.directions, jitter):
                if stat.tiles > 1:
                    # tiles are traced one direction at a time, all in parameter slot 0,
                    # so every direction would land in the atlas' first tile
                    raise RbvkError(f"eye subpaths: bundles of {self.tracer.resolution}^2 need "
                                    f"{stat.tiles} tiles on this device; use a smaller --eye-bundle-res")
                for name, v in stat.gpu_ms.items():
                    key = {self.connect.name: "eye_bundle", BundleArchive.name: "eye_bounce"}.get(name, "eye_trace")
                    ms[key] = ms.get(key, 0.0) + v
        else:
            with self.commands.one_shot("eye/no_geometry") as cmd:
                self.atlas.position.clear_float(cmd, 0.0)
        casting = [light for light in lights if casts_vpls(light)]
        # area-light points jittered anew each frame, like the renderer's when it resamples
        frame = light_samples(casting, self.centre, self.radius, self.light_sample_count,
                              seed=int(self.rng.integers(2 ** 31)))
        samples = frame.samples
        self.direct.set_profiles(frame.ies)
        aw, ah = self.atlas.atlas_size
        with self.commands.one_shot("eye/direct") as cmd:
            self.timer.reset(cmd)
            self.timer.mark(cmd, "eye_direct")
            sync.memory_barrier(cmd, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.TRANSFER,
                                vk.VK_ACCESS_MEMORY_WRITE_BIT | vk.VK_ACCESS_MEMORY_READ_BIT, sync.TRANSFER_RW)
            self.atlas.direct.clear_float(cmd, 0.0)
            sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
            self.direct.record(cmd, self.scene_buffers, samples, self.frame_set, aw, ah, self.radius)
            self.timer.mark(cmd, "end")
        self.gpu_ms = ms | self.timer.intervals()
        if self.bounce is not None:
            self._trace_bounces(samples, int(self.rng.integers(2 ** 32)))

    def _trace_bounces(self, samples, seed: int) -> None:
        """Eye vertices 2..K: each a step through a kept bundle, then the direct light at it."""
        aw, ah = self.atlas.atlas_size
        direct = self.bounce.images["direct"]
        timer = self.bounce_timer
        with self.commands.one_shot("eye/bounces") as cmd:
            timer.reset(cmd)
            for b in range(2, self.bounces + 1):
                timer.mark(cmd, "eye_bounce")
                self.bounce.record_step(cmd, b, seed)
                timer.mark(cmd, "eye_bounce_direct")
                direct.clear_float(cmd, 0.0)
                sync.memory_barrier(cmd, sync.TRANSFER, sync.COMPUTE, sync.TRANSFER_W, sync.SHADER_RW)
                self.direct.record(cmd, self.scene_buffers, samples, self.bounce_set, aw, ah, self.radius)
            timer.mark(cmd, "eye_bounce")
            self.bounce.record_step(cmd, self.bounces, seed, accumulate_only=True)
            timer.mark(cmd, "end")
        ms = timer.intervals()
        self.gpu_ms["eye_bounce"] = self.gpu_ms.get("eye_bounce", 0.0) + ms["eye_bounce"]
        self.gpu_ms["eye_bounce_direct"] = ms["eye_bounce_direct"]

    def add_into(self, gathered) -> None:
        """The VPL gather's irradiance image (VplGather.gathered) the shade adds into, when
        `record_shade(add_to_gathered=True)`. Set once: the connection pass binds the same
        set, so its recorded command buffers are recorded again."""
        self.atlas.set_gathered(gathered)
        self.tracer.set_consumers(self.consumers)

    def record_shade(self, cmd, ism, interleave: int, mis: bool = True, add_to_gathered: bool = True,
                     timer=None) -> None:
        if add_to_gathered and not self.atlas.adds_into_gather:
            raise RuntimeError("EyePaths.record_shade(add_to_gathered=True) before add_into(gathered)")
        self.shade.record(cmd, ism, interleave, mis, add_to_gathered, timer)

    def read(self) -> dict[str, np.ndarray]:
        return self.atlas.read()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in reversed(self._owned):
            r.destroy()
        self._owned = []
