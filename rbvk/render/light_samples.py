"""The dynamic renderer's lights as shadow-mapped samples, per frame.

Radiometry is UsdLux's as `usd_io.lights` computes it (radiance `L`, times the light's
`diffuse` multiplier); geometry is centre-relative (positions minus the scene centre),
as in the G-buffer. What each light becomes:

- **DistantLight**: one orthographic shadow map along the light over the scene's
  bounding sphere; irradiance `E_facing (n . s)` with `E_facing` the exact irradiance on a
  surface facing the light (`light_field.distant_irradiance_exact`, which accounts for
  `angle`); the shadow is hard (no penumbra from `angle`).
- **SphereLight** (finite or `treatAsPoint`): a representative point at its centre with
  the spec's intensity `L x projected area` (`Light.point_intensity`, `L pi r^2` for a
  round sphere), which gives the finite sphere's exact irradiance wherever it is above
  the receiver's horizon; one cube shadow map from the centre (hard shadow).
- **RectLight, DiskLight, CylinderLight** (and `treatAsLine`): `samples` stratified
  points from the bake's sampler (`bake.light_samples.area_light_source`: a textured
  rect importance-samples its texels, a line draws its points on the axis), each
  `L A / N` times the sampler's factor with its `cos` at the light, each with a cube
  shadow map of which only the faces in front of the light are drawn: the soft shadow
  is the average of N hard ones. The points are the strata's centres, or with a `seed`
  (a frame re-randomising its estimator: temporal filtering, the reference) one uniform
  point in each stratum, which makes the frame an unbiased estimate.
- **ShapingAPI** of sphere and area lights: cone, focus and focusTint weigh each point
  sample towards each receiver (`glsl/include/shaping.glsl`, the bake's formula), and so
  does an IES profile (`glsl/include/ies.glsl`; the frame's profiles in `FrameLights.ies`,
  rbvk.passes.ies_tables).
- **DomeLight**: NOT shadowed: its radiance (a texture's mean times it) is added as
  unoccluded ambient (`albedo x L`), with a warning, until the GI passes light the scene
  from it; the camera sees it where no surface is, texture and all
  (rbvk.render.dome_background, `FrameLights.dome`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..passes.ies_tables import pack_tables

KIND_POINT, KIND_DISTANT = 0, 1  # layouts.CONSTANTS DIRECT_KIND_*


@dataclass
class LightSample:
    """One shadow map and one direct-light dispatch."""

    kind: int
    origin: np.ndarray  # point: centre-relative position; distant: unit direction towards the light
    normal: np.ndarray  # point: emitting normal, zero for samples that emit all ways
    power: np.ndarray  # point: intensity weight (W sr^-1); distant: irradiance facing the light (W m^-2)
    light: str  # prim path, for messages and `move_light`
    ortho_rows: np.ndarray | None = None  # distant: (4, 4) centre-relative world-to-clip
    # point: ShapingAPI cone and focus (rbvk.passes.area_light.shaping_values, its IES flag
    # off), applied per receiver; None: unshaped
    shaping: tuple | None = None


@dataclass
class FrameLights:
    samples: list[LightSample] = field(default_factory=list)
    ambient: np.ndarray = field(default_factory=lambda: np.zeros(3))  # unoccluded dome radiance
    dome: object = None  # rbvk.render.dome_background.DomeBackground of the first DomeLight: the background
    warnings: list[str] = field(default_factory=list)
    #: every light's parameters (not its per-frame sample points): equal from frame to
    #: frame exactly when no light changed
    signature: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the frame's IES profiles (rbvk.passes.ies_tables.pack_tables: float32), each point
    #: sample with one naming its base + 1 in its shaping's cone row (w)
    ies: np.ndarray = field(default_factory=lambda: pack_tables([]))


def light_samples(lights, centre: np.ndarray, radius: float, samples: int = 4,
                  light_offset: np.ndarray | None = None, seed: int | None = None) -> FrameLights:
    """`lights`: a usd_io LightList (world metres); `centre`, `radius`: the scene's bounding
    sphere; `light_offset` (metres) moves the first non-dome light (the window's "main
    light"): a translation for local lights, a rotation of a DistantLight's direction
    by the offset seen as a displacement of a point one radius away; `seed`: jitter the
    area lights' points within their strata (None: strata centres)."""
    from ..bake.light_samples import area_light_source
    from ..usd_io.light_field import distant_irradiance_exact

    out = FrameLights()
    radius = max(float(radius), 1e-6)
    rng = None if seed is None else np.random.default_rng(seed)
    moved = False
    signature, profiles = [], []
    for light in lights:
        shaping = _shaping(light, profiles)
        diffuse = float(light.diffuse)
        offset = None
        if light.kind != "dome" and light_offset is not None and not moved:
            offset, moved = np.asarray(light_offset, float), True
        signature += [light.transform.ravel(), light.radiance, [light.width, light.height, light.radius,
                      light.length, light.angle, diffuse], offset if offset is not None else np.zeros(3)]
        if light.kind == "dome":
            scale = np.ones(3)
            if light.texture_file:
                scale = _texture_mean(light, out.warnings)
            out.ambient = out.ambient + light.radiance * diffuse * scale
            if out.dome is None:
                from .dome_background import background_of

                out.dome = background_of(light)
            out.warnings.append(f"{light.path}: DomeLight lit as unoccluded ambient (no shadow) by the direct-only "
                                "renderer")
        elif light.kind == "distant":
            s = -light.axis
            if offset is not None:
                s = s * radius + offset
                s = s / np.linalg.norm(s)
            facing = distant_irradiance_exact(light, -light.axis) * diffuse  # moving it does not change it
            out.samples.append(LightSample(KIND_DISTANT, s, np.zeros(3), facing, light.path,
                                           ortho_shadow_rows(-s, radius)))
        elif light.kind == "sphere":
            towards = -centre + light.position
            w = -towards / max(np.linalg.norm(towards), 1e-12) if np.any(towards) else np.array([0.0, 0.0, 1.0])
            # the shaping factor is the pass's, per receiver, not this one direction's
            intensity = light.point_intensity(w, shaped=shaping is None).reshape(3) * diffuse
            origin = light.position - centre + (offset if offset is not None else 0.0)
            out.samples.append(LightSample(KIND_POINT, origin, np.zeros(3), intensity, light.path, shaping=shaping))
        else:
            source = area_light_source(light)
            if source is None:  # a textured rect whose texture is black emits nothing
                continue
            points, normals, weights = source.sample(stratified_unit_square(samples, rng))
            weights = weights / len(points)  # the source's power L A already holds `diffuse`
            for p, n, w in zip(points, normals, weights):
                origin = p - centre + (offset if offset is not None else 0.0)
                out.samples.append(LightSample(KIND_POINT, origin, np.asarray(n, float), w, light.path,
                                               shaping=shaping))
    out.signature = np.concatenate([np.asarray(x, float).ravel() for x in signature]) if signature else np.zeros(0)
    out.ies = pack_tables(profiles)
    return out


def _shaping(light, profiles: list) -> tuple | None:
    """The direct pass's ShapingAPI parameters of a sphere or area light (cone, focus and
    focusTint: `rbvk.passes.area_light.shaping_values`), None for the others and for
    unshaped lights. A light's IES profile table joins `profiles` (the frame's, in
    order), and the cone row's w names its base + 1 in them (0: none)."""
    from ..passes.area_light import ies_table, shaping_values

    if light.shaping is None or light.kind in ("dome", "distant"):
        return None
    values = shaping_values(light.shaping, light.axis)
    values[2][3] = 0.0
    if light.shaping.ies is not None:
        values[2][3] = float(sum(len(t) for t in profiles) + 1)
        profiles.append(ies_table(light.shaping.ies, light.frame))
    return values


def stratified_unit_square(n: int, rng: np.random.Generator | None = None) -> np.ndarray:
    """(k*k, 2) points of a k x k grid, k = ceil(sqrt(n)): the cell centres (deterministic,
    so a static scene gives the same frame every time), or with `rng` one uniform point
    per cell (jittered stratification: unbiased, and independent from frame to frame)."""
    k = max(1, int(np.ceil(np.sqrt(n))))
    i, j = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")
    cells = np.stack([i.ravel(), j.ravel()], axis=1).astype(float)
    offset = 0.5 if rng is None else rng.random(cells.shape)
    return (cells + offset) / k


def ortho_shadow_rows(direction: np.ndarray, radius: float) -> np.ndarray:
    """Centre-relative world-to-clip of an orthographic map looking along `direction`
    (the light's travel) over the sphere of `radius` around the centre: clip x, y in
    [-1, 1] across it, depth (dot(p, d) + r) / (2 r) in [0, 1]."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(helper, d)
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    r = 1.01 * radius  # a margin so the sphere's rim is inside the map
    return np.array([[*(u / r), 0.0], [*(v / r), 0.0], [*(d / (2 * r)), 0.5], [0.0, 0.0, 0.0, 1.0]])


def cube_faces_in_front(normal: np.ndarray) -> list[int]:
    """Cube-map faces (cube_shadow.glsl order) any of whose directions leave the front of
    an emitter with `normal`; all six for emitters without one."""
    n = np.asarray(normal, float)
    if not np.any(n):
        return list(range(6))
    faces = []
    for face in range(6):
        axis, sign = face >> 1, 1.0 if face % 2 == 0 else -1.0
        forward, right = np.zeros(3), np.zeros(3)
        forward[axis], right[(axis + 1) % 3] = sign, 1.0
        up = np.cross(forward, right)
        if forward @ n + abs(right @ n) + abs(up @ n) > 1e-9:
            faces.append(face)
    return faces


def _texture_mean(light, warnings: list[str]) -> np.ndarray:
    from ..usd_io.light_field import load_light_texture

    try:
        pixels = load_light_texture(light.texture_file)
    except Exception as exc:  # an unreadable texture is the loader's error; here it only dims
        warnings.append(f"{light.path}: texture:file unreadable ({exc}): its constant radiance is used")
        return np.ones(3)
    warnings.append(f"{light.path}: DomeLight texture reduced to its mean colour")
    rgb = np.asarray(pixels[..., :3], float)
    rows = np.cos((np.arange(rgb.shape[0]) + 0.5) / rgb.shape[0] * np.pi - np.pi / 2)  # lat-long solid angle
    return (rgb * rows[:, None, None]).sum(axis=(0, 1)) / (rows.sum() * rgb.shape[1])
