"""What a reflective shadow map needs to know of a UsdLux light: projection and power.

Radiometry (usd_io/lights.py gives each light's radiance as the UsdLux spec does):

- DistantLight: orthographic over the scene's bounding sphere; a texel of edge
  2 R / S carries the irradiance E on a surface facing the light times its area
  (`light_field.distant_irradiance_exact`, which spreads a finite angle exactly);
- RectLight, DiskLight: a hemicube at the light's origin; a texel carries the radiant
  intensity I(w) = L A cos(theta) (A the world area, theta from the emitting -z axis)
  times its solid angle;
- SphereLight (and treat-as-point): a full cube; I = L pi r^2 in every direction.

A SphereLight is seen from its centre (its intensity is exact in every direction while
the receiver sees the whole sphere). An area light (Rect, Disk, Cylinder) is seen from
one point of its surface, drawn anew each frame by the bake's sampler
(`bake.light_samples.area_light_source`: uniform over the area, a textured rect by its
texels): a cosine lobe about that point's normal of intensity L A times the sampler's
factor, whose mean over the draws is the light's own emission, so the accumulated frames'
VPLs are the area light's and not a point at its centre (without a generator, the
deterministic point at the unit square's centre).

ShapingAPI's cone, focus and focusTint weigh each texel's intensity by the direction of
its ray from the light's axis (`glsl/include/rsm.glsl`, the formula of usd_io's
`Shaping.factor`), so the VPLs are drawn from the shaped flux and their MIS density
(albedo x the direct pass's shaped irradiance over the map's total) follows it; an IES
profile likewise (`glsl/include/ies.glsl`, the table in the pass's s_rsm_ies). Not
applied, each with a warning once per light: shaping on a DistantLight (UsdLux shapes
local lights) and on a CylinderLight (whose lobes face every way from its axis). Dome
lights, and cylinders treated as lines, have no RSM.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ...layouts import CONSTANTS, RSM_PUSH
from ...passes.area_light import ies_table, shaping_values

log = logging.getLogger(__name__)

KINDS_WITH_RSM = ("distant", "rect", "disk", "sphere", "cylinder")


def casts_vpls(light) -> bool:
    """Whether `light` (usd_io Light) has a reflective shadow map (a line has no area)."""
    return light.kind in KINDS_WITH_RSM and not (light.kind == "cylinder" and light.treat_as_line)


@dataclass(frozen=True)
class RsmLight:
    """A light as its RSM sees it; `frame` rows are the orthonormal x, y, z axes (world)."""

    mode: int  # RSM_DISTANT, RSM_COSINE or RSM_ISOTROPIC
    frame: np.ndarray  # (3, 3)
    origin: np.ndarray  # (3,) centre-relative metres (distant: zeros)
    power: np.ndarray  # (3,) distant: irradiance W/m^2; local: intensity on the axis W/sr, unshaped
    path: str = ""
    shaping: object = None  # usd_io Shaping of a local light (cone, focus, focusTint), or None
    ies: np.ndarray | None = None  # its IES profile's table (rbvk.passes.area_light.ies_table), or None

    @property
    def faces(self) -> tuple[int, ...]:
        """Cube faces drawn (+x, -x, +y, -y, +z, -z); one orthographic image when distant."""
        if self.mode == CONSTANTS["RSM_DISTANT"]:
            return (0,)
        if self.mode == CONSTANTS["RSM_COSINE"]:
            return (0, 1, 2, 3, 5)  # emits towards -z only: the +z face sees nothing lit
        return tuple(range(6))


def orthonormal_frame(z: np.ndarray, x_hint: np.ndarray | None = None) -> np.ndarray:
    """Rows x, y, z: right-handed, z along `z`, x as close to `x_hint` as allowed."""
    z = np.asarray(z, np.float64) / np.linalg.norm(z)
    if x_hint is None or np.linalg.norm(np.cross(z, x_hint)) < 1e-6:
        x_hint = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = x_hint - (x_hint @ z) * z
    x /= np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z])


def rsm_light(light, center: np.ndarray, rng: np.random.Generator | None = None) -> RsmLight | None:
    """The RSM view of a `usd_io.lights.Light`; `center` is the scene centre (metres);
    `rng` draws an area light's point (the module docstring). None for a textured rect
    whose texture is black (it emits nothing)."""
    from ...bake.light_samples import area_light_source
    from ...usd_io.light_field import distant_irradiance_exact

    if not casts_vpls(light):
        raise ValueError(f"{light.file}: {light.path}: a {light.type_name} has no reflective shadow map "
                         f"(supported: DistantLight, RectLight, DiskLight, SphereLight, CylinderLight not treated as "
                         "a line)")
    shaping = light.shaping if light.kind not in ("distant", "cylinder") else None
    if light.shaping is not None and shaping is None:
        warn_once(light, f"inputs:shaping:* on a {light.type_name} is not modelled by the reflective shadow map")
    ies = ies_table(shaping.ies, light.frame) if shaping is not None and shaping.ies is not None else None
    if light.kind == "distant":
        power = distant_irradiance_exact(light, -light.axis) * light.diffuse
        return RsmLight(CONSTANTS["RSM_DISTANT"], orthonormal_frame(light.axis), np.zeros(3), power, light.path)
    frame = orthonormal_frame(light.transform[2, :3], light.transform[0, :3])
    origin = light.position - np.asarray(center, np.float64)
    if light.kind == "sphere":
        # the projected area of a round sphere is the same every way (scaled ones: taken on the axis)
        power = light.point_intensity(light.axis, shaped=False) * light.diffuse
        return RsmLight(CONSTANTS["RSM_ISOTROPIC"], frame, origin, power, light.path, shaping, ies)
    source = area_light_source(light)
    if source is None:
        return None
    uv = rng.uniform(size=(1, 2)) if rng is not None else np.full((1, 2), 0.5)
    [point], [normal], [power] = source.sample(uv)
    # a rect or disk keeps the light's own frame (its shaping axis is the frame's -z); a
    # cylinder's lobe faces away from its axis (unshaped, above)
    lobe_frame = orthonormal_frame(-normal) if light.kind == "cylinder" else frame
    return RsmLight(CONSTANTS["RSM_COSINE"], lobe_frame, point - np.asarray(center, np.float64), power, light.path,
                    shaping, ies)


_WARNED: set = set()  # (file, prim, message) said: a frame calls rsm_light for every light


def warn_once(light, message: str) -> None:
    """Log `message` about `light` (usd_io Light) once per process: the GI passes run per
    frame."""
    key = (light.file, light.path, message)
    if key not in _WARNED:
        _WARNED.add(key)
        log.warning("%s: %s: %s", light.file, light.path, message)


def rsm_push(light: RsmLight, radius: float, size: int) -> np.ndarray:
    """The RsmPush of `light` over a scene of bounding radius `radius` (metres)."""
    push = RSM_PUSH.zeros()
    push["axis_x"][:3], push["axis_y"][:3], push["axis_z"][:3] = light.frame
    push["origin_radius"] = [*light.origin, radius]
    push["power"][:3] = light.power
    # the farthest scene point is |origin| + R from the light; the near plane only has to
    # stay in front of the nearest surface, which the light does not touch
    far = float(np.linalg.norm(light.origin)) + radius
    push["near_far"][:2] = [1e-4 * radius, 1.01 * far]
    push["mode_face_size"][:3] = [light.mode, 0, size]
    values = shaping_values(light.shaping, light.frame[2])
    if values is not None:  # the spare components (RSM_PUSH's docs): focus, focusTint, cone
        (*_, focus), (*tint, _), (cutoff, start, cuts, _) = values
        push["axis_x"][3], push["axis_y"][3], push["axis_z"][3], push["power"][3] = focus, *tint
        push["near_far"][2:] = [cutoff, start]
        push["mode_face_size"][3] = int(cuts) | (2 if light.ies is not None else 0)
    return push
