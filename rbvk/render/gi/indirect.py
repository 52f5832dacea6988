"""One frame of VPL indirect light, the passes in order: what the renderer plugs in.

`IndirectLight(device, commands, geometry, triangles, albedo, width, height)` owns the
passes; `frame(lights, position, normal, albedo)` takes the UsdLux lights
(usd_io.lights.Light, world metres) and the frame's G-buffer images and runs:

1. a reflective shadow map per light that has one (rbvk/passes/rsm.py);
2. VPL sampling over all the maps together, in proportion to flux (host numpy over the
   read-back maps, rbvk/render/gi/vpl.py), so lights share the VPL budget by power;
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
from ...vk.query import TimestampPool
from .points import sample_surface_points
from .rsm_light import KINDS_WITH_RSM, rsm_light
from .vpl import sample_vpls

log = logging.getLogger(__name__)


class IndirectLight:
    """`geometry`: the scene's BundleGeometry (its centre is the G-buffer's origin);
    `triangles` (T, 3, 3) the same triangles in world metres; `albedo` (T, 3)."""

    def __init__(self, device, commands, geometry, triangles: np.ndarray, albedo: np.ndarray, width: int,
                 height: int, *, vpl_count: int = 256, interleave: int = 8, rsm_size: int = 256,
                 ism_size: int = 64, point_count: int = 16384, seed: int = 0):
        self.commands, self.geometry, self.vpl_count = commands, geometry, int(vpl_count)
        self.rng = np.random.default_rng(seed)
        local = np.asarray(triangles, np.float64).reshape(-1, 3, 3) - geometry.center
        points = sample_surface_points(local, point_count, self.rng)
        self.rsm = ReflectiveShadowMap(device, commands, geometry, albedo, rsm_size)
        self.ism = ImperfectShadowMaps(device, commands, points, self.vpl_count, ism_size)
        self.gather = VplGather(device, commands, width, height, interleave)
        self.timer = TimestampPool(device, 64, "indirect/timer")
        self.gpu_ms: dict[str, float] = {}
        self.vpls = None

    def frame(self, lights, position, normal, albedo, image_layout: int = READ_ONLY) -> None:
        maps, ms = [], {}
        for light in lights:
            if light.kind not in KINDS_WITH_RSM:
                log.warning("%s: %s: a %s casts no VPLs (no reflective shadow map)", light.file, light.path,
                            light.type_name)
                continue
            with self.commands.one_shot("indirect/rsm") as cmd:
                self.timer.reset(cmd)
                self.rsm.record(cmd, rsm_light(light, self.geometry.center), self.timer)
                self.timer.mark(cmd, "end")
            _add(ms, self.timer.intervals())
            maps.append(self.rsm.read())
        joined = {k: np.concatenate([m[k].reshape(-1, 4) for m in maps]) if maps else np.zeros((0, 4), np.float32)
                  for k in ("position", "normal", "flux")}
        self.vpls = sample_vpls(joined, self.vpl_count, self.rng)
        self.ism.set_vpls(self.vpls)
        self.gather.set_gbuffer(position, normal, albedo, image_layout)
        with self.commands.one_shot("indirect/gather") as cmd:
            self.timer.reset(cmd)
            self.ism.record(cmd, self.timer)
            self.gather.record(cmd, self.ism, self.timer)
            self.timer.mark(cmd, "end")
        _add(ms, self.timer.intervals())
        self.gpu_ms = ms

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()

    def destroy(self) -> None:
        for r in (self.timer, self.gather, self.ism, self.rsm):
            r.destroy()


def _add(total: dict[str, float], more: dict[str, float]) -> None:
    for k, v in more.items():
        total[k] = total.get(k, 0.0) + v
