"""One frame of VPL indirect light, the passes in order: what the renderer plugs in.

`IndirectLight(device, commands, geometry, triangles, albedo, width, height)` owns the
passes; `frame(lights, position, normal, albedo)` takes the UsdLux lights
(usd_io.lights.Light, world metres) and the frame's G-buffer images and runs:

1. a reflective shadow map per light that has one (rbvk/passes/rsm.py);
2. VPL sampling in proportion to flux: with one such light on the GPU
   (rbvk/passes/vpl_sample.py, the whole frame is then one submission with no read-back);
   with several, over all their maps together on the host (rbvk/render/gi/vpl.py, the
   maps read back), so lights share the VPL budget by power;
3. imperfect shadow maps of the VPLs (rbvk/passes/ism.py);
4. split, interleaved gather and filter (rbvk/passes/vpl_gather.py).

`self.gather.indirect` then holds one-bounce indirect radiance per pixel (RGBA32F,
GENERAL layout), `self.gather.gathered` the unfiltered irradiance; `gpu_ms` the last
frame's per-pass GPU times.
"""
from __future__ import annotations

import logging

import numpy as np

from ...passes.ism import ImperfectShadowMaps
from ...passes.rsm import ReflectiveShadowMap
from ...passes.vpl_gather import READ_ONLY, VplGather
from ...passes.vpl_sample import VplSampler
from ...vk.query import TimestampPool
from .points import sample_surface_points
from .rsm_light import casts_vpls, rsm_light, warn_once
from .vpl import sample_vpls

log = logging.getLogger(__name__)


class IndirectLight:
    """`geometry`: the scene's BundleGeometry (its centre is the G-buffer's origin);
    `triangles` (T, 3, 3) the same triangles in world metres; `albedo` (T, 3)."""

    def __init__(self, device, commands, geometry, triangles: np.ndarray, albedo: np.ndarray, width: int,
                 height: int, *, vpl_count: int = 256, interleave: int = 8, rsm_size: int = 256,
                 ism_size: int = 64, point_count: int = 16384, seed: int = 0, gpu_sampling: bool = True,
                 footprint: float = 1.0, mis_eye_density: float = 0.0):
        """`gpu_sampling=False` samples VPLs on the host even for a single light;
        `footprint` scales the ISM splats' size (1: the disc each point stands for);
        `mis_eye_density` > 0 MIS-weights the gather against that many eye directions x
        their density (VplGather): only with an eye-path estimator adding the rest."""
        self.commands, self.geometry, self.vpl_count = commands, geometry, int(vpl_count)
        self.rng = np.random.default_rng(seed)
        local = np.asarray(triangles, np.float64).reshape(-1, 3, 3) - geometry.center
        points = sample_surface_points(local, point_count, self.rng)
        area = 0.5 * float(np.linalg.norm(np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0]), axis=1).sum())
        point_radius = float(np.sqrt(area / (np.pi * max(point_count, 1))))
        self.rsm = ReflectiveShadowMap(device, commands, geometry, albedo, rsm_size)
        self.ism = ImperfectShadowMaps(device, commands, points, self.vpl_count, ism_size, point_radius=point_radius,
                                       footprint=footprint)
        self.gather = VplGather(device, commands, width, height, interleave, mis_eye_density=mis_eye_density)
        self.sampler = VplSampler(device, commands, self.rsm, self.ism.vpls) if gpu_sampling else None
        self.timer = TimestampPool(device, 64, "indirect/timer")
        self.gpu_ms: dict[str, float] = {}
        self._vpls = None

    @property
    def vpls(self) -> np.ndarray:
        """The last frame's VPLs (a layouts.VPL array; read back when the GPU drew them)."""
        if self._vpls is None:
            self._vpls = self.ism.read_vpls()
        return self._vpls

    def frame(self, lights, position, normal, albedo, image_layout: int = READ_ONLY, before_filter=None) -> None:
        """`before_filter(cmd, ism, timer)`: more irradiance recorded into the gather's
        before its filter, once the frame's VPLs exist (VplGather.record)."""
        casting = []
        for light in lights:
            if casts_vpls(light):
                casting.append(light)
            else:
                warn_once(light, f"a {light.type_name} casts no VPLs (no reflective shadow map)")
        self.gather.set_gbuffer(position, normal, albedo, image_layout)
        if len(casting) == 1 and self.sampler is not None:
            self._gpu_frame(casting[0], before_filter)
        else:
            self._host_frame(casting, before_filter)

    def _gpu_frame(self, light, before_filter=None) -> None:
        """RSM, GPU VPL sampling, ISMs and gather in one submission."""
        view = rsm_light(light, self.geometry.center, self.rng)
        if view is None:  # emits nothing: no VPLs
            return self._host_frame([], before_filter)
        with self.commands.one_shot("indirect/frame") as cmd:
            self.timer.reset(cmd)
            self.rsm.record(cmd, view, self.timer)
            self.sampler.record(cmd, self.vpl_count, int(self.rng.integers(2 ** 32)), timer=self.timer)
            self.ism.vpl_count = self.vpl_count  # drawn straight into the ISMs' VPL buffer
            self.ism.record(cmd, self.timer)
            self.gather.record(cmd, self.ism, self.timer, before_filter)
            self.timer.mark(cmd, "end")
        self.gpu_ms = self.timer.intervals()
        self._vpls = None

    def _host_frame(self, lights, before_filter=None) -> None:
        maps, ms = [], {}
        for light in lights:
            view = rsm_light(light, self.geometry.center, self.rng)
            if view is None:
                continue
            with self.commands.one_shot("indirect/rsm") as cmd:
                self.timer.reset(cmd)
                self.rsm.record(cmd, view, self.timer)
                self.timer.mark(cmd, "end")
            _add(ms, self.timer.intervals())
            maps.append(self.rsm.read())
        joined = {k: np.concatenate([m[k].reshape(-1, 4) for m in maps]) if maps else np.zeros((0, 4), np.float32)
                  for k in ("position", "normal", "flux")}
        self._vpls = sample_vpls(joined, self.vpl_count, self.rng)
        self.ism.set_vpls(self._vpls)
        with self.commands.one_shot("indirect/gather") as cmd:
            self.timer.reset(cmd)
            self.ism.record(cmd, self.timer)
            self.gather.record(cmd, self.ism, self.timer, before_filter)
            self.timer.mark(cmd, "end")
        _add(ms, self.timer.intervals())
        self.gpu_ms = ms

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.timer, self.sampler, self.gather, self.ism, self.rsm):
            if r is not None:
                r.destroy()


def _add(total: dict[str, float], more: dict[str, float]) -> None:
    for k, v in more.items():
        total[k] = total.get(k, 0.0) + v
