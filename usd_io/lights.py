"""UsdLux lights of a stage, with their emitted radiance as the clarified UsdLux spec defines it.

``load_lights(stage_or_path, time)`` walks the stage (instance proxies included, invisible
subtrees, inactive prims and ``guide``/``proxy`` purposes left out) and returns one
:class:`Light` for every ``RectLight``, ``DiskLight``, ``SphereLight``, ``CylinderLight``,
``DistantLight``, ``DomeLight`` and ``DomeLight_1``. Other light kinds (PortalLight,
GeometryLight, PluginLight, MeshLightAPI, VolumeLightAPI), light filters, light linking
and everything else that is read but not honoured become ``warnings`` naming
the prim and the attribute; nothing is ignored silently. Bad values (negative or
non-finite intensity, colour or exposure, zero or negative sizes, singular transforms,
unreadable light textures, ...) are collected over the whole stage and raised together as
one :class:`SceneError`, one ``file: prim: attribute: problem`` line each.

Emitted radiance (docs/usd-conventions.md §3.2, the UsdLux clarification proposal)::

    L_scalar = intensity · 2^exposure
    L_scalar = L_scalar / sizeFactor          if normalize   (§3.3, per light type)
    L_color  = L_scalar · color
    L_color *= blackbody(colorTemperature)    if enableColorTemperature
    L_color *= shaping(ω)                     ShapingAPI cone, focus, IES: Light.shaping_factor
    L_color *= texture(x)                     RectLight / DomeLight texture:file

:attr:`Light.radiance` is ``L_color`` (every factor but the last two, which depend on the
direction and the point). **Units chain.** ``intensity`` is a luminance in nits (cd·m⁻²) for
a white light; ``2^exposure``, ``color`` and the blackbody factor are dimensionless; with
``normalize`` the division by the light's world-space area (scene units², or m² with
``normalize_area="meters"``; see below) makes ``intensity`` a power-like quantity, and for
a DistantLight by a dimensionless solid-angle factor that makes ``intensity`` the
illuminance in lux on a surface facing the light. rbvk transports RGB "integrated
radiance" (tristimulus weight) and reads 1 nit of a white light as 1 W·m⁻²·sr⁻¹ per RGB
channel (photometric = radiometric, no 683 lm/W factor). Irradiance computed from it by
integrating over solid angle (``light_field.irradiance``) is in W·m⁻² ("lux-equivalent"):
radiance is per unit projected area *and* per steradian, so it integrates the same in any
length unit. The only place the length unit enters is the normalisation area.

**Units of the normalisation area.** The current spec divides by the world-space area in
*scene units²*; OpenUSD PR 3587 (open) proposes m². ``normalize_area="scene"`` (the
default) follows the spec; ``"meters"`` follows the PR. For a stage with
``metersPerUnit = 0.01`` the two differ by 10⁴. The choice is recorded in
``Light.size_factor_units``.

**Geometry in metres.** ``Light.transform`` is the prim's local-to-world matrix (row
vectors, ``p_world = p_local @ M``) with its translation row multiplied by
``metersPerUnit``; the shape parameters (``width``, ``height``, ``radius``, ``length``) are
the authored local values times ``metersPerUnit``. A local point in metres therefore maps
to world metres by ``transform``; rotation and scale are unchanged.

Conventions taken here (see the docstrings for detail): area lights emit from one side
(Rect/Disk: local -Z side; Sphere/Cylinder: outward); the ShapingAPI axis is the light's
local -Z for every type (as hdEmbree, the spec's reference renderer, does); the
blackbody colour is ``UsdLux.BlackbodyTemperatureAsRgb(T) / BlackbodyTemperatureAsRgb(6500)``
so that 6500 K is exactly white (``blackbody="luma"`` gives Storm's luma-1 normalisation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .common import (Problems, SceneError, as_numbers, asset_path, gf_matrix, open_stage, resolve_time, stage_units,
                     tf_message)

__all__ = ["SceneError", "Light", "LightList", "Shaping", "IesShaping", "load_lights", "blackbody_rgb", "size_factor",
           "distant_size_factor", "distant_irradiance", "rect_texture_pixel", "dome_direction_to_pixel", "KINDS"]

KINDS = ("rect", "disk", "sphere", "cylinder", "distant", "dome")

#: Colour temperatures outside this range are clamped (UsdLux's documented valid range).
TEMPERATURE_RANGE = (1000.0, 10000.0)

#: Unprefixed (pre-21.05 UsdLux) attribute names: authored ones are ignored with a warning.
_OLD_NAMES = ("intensity", "exposure", "color", "normalize", "enableColorTemperature",
              "colorTemperature", "width", "height", "radius", "length", "angle", "diffuse",
              "specular", "texture:file", "texture:format")


# --------------------------------------------------------------------------- data
@dataclass(frozen=True, eq=False)
class IesShaping:
    """ShapingAPI's IES profile (``inputs:shaping:ies:*``), in the light's frame.

    **Angles.** An emission direction at ``θ_light`` from the light's axis (local -Z) and
    azimuth ``φ`` samples the profile at vertical angle ``θ_ies`` (0 = nadir = the axis)
    and horizontal angle ``φ``. ``φ`` is hdEmbree's (the spec's reference renderer):
    the polar angle of the *reversed* emission direction in the light's local XY plane,
    ``atan2(-e·Y, -e·X)``, so horizontal 0 degrees points along local -X and 90 along
    local -Y, counterclockwise seen from +Z (from behind the light, "from above" for a
    downlight), as LM-63 type C turns. (The schema's ``toPolarCoordinates(emission
    direction)`` read literally would put vertical 0 behind the light, along +Z; the
    reference renderer instead uses the direction towards the light for both angles,
    which is what aims a downlight's beam down the emission axis.)

    **angleScale** (the UsdLux 26.x schema text, pmolodo's bimodal "option A"):
    ``θ_ies = θ_light / s`` for s > 0, ``θ_light`` for s = 0,
    ``(θ_light − π) / (−s) + π`` for s < 0, then clamped to [0, π] as hdEmbree clamps it.

    **normalize** divides by the profile's mean intensity (``IesProfile.mean_intensity``,
    the file's, whatever the angleScale), so a light with a uniform unshaped intensity
    keeps its total power; an all-black profile then gives 0.
    """

    profile: object  # usd_io.ies.IesProfile
    angle_scale: float = 0.0
    normalize: bool = False
    file: str = ""

    @property
    def scale(self) -> float:
        """The factor the candela values are multiplied by (1 / mean intensity when
        normalized, else 1)."""
        if not self.normalize:
            return 1.0
        mean = self.profile.mean_intensity()
        return 1.0 / mean if mean > 0 else 0.0

    def profile_angle(self, theta_light) -> np.ndarray:
        """θ_ies (radians) of θ_light (radians) by the schema's angleScale formula."""
        t = np.asarray(theta_light, dtype=np.float64)
        s = self.angle_scale
        if s > 0:
            t = t / s
        elif s < 0:
            t = (t - math.pi) / -s + math.pi
        return np.clip(t, 0.0, math.pi)

    def factor(self, theta_light, azimuth) -> np.ndarray:
        """Candela (times :attr:`scale`) towards θ_light and azimuth φ (radians)."""
        theta = np.degrees(self.profile_angle(theta_light))
        return self.profile.candela_at(theta, np.degrees(azimuth)) * self.scale


@dataclass(frozen=True, eq=False)
class Shaping:
    """UsdLux ShapingAPI cone, focus and IES profile (the proposal's formulas).

    ``factor(cos_off_axis, azimuth)`` multiplies the emitted radiance for an emission
    direction at ``acos(cos_off_axis)`` from the light's axis (its local -Z):

    * focus: ``ff = |cos|^focus``; ``tint = lerp(ff, focusTint, 1) = focusTint + ff·(1 - focusTint)``
      (applied only when focus > 0);
    * cone: ``θ_soft = θ_cutoff·(1 - softness)``; ``× (1 - smoothstep(θ_soft, θ_cutoff, θ_off))``
      (a hard cut at θ_cutoff when softness = 0);
    * IES (``ies``, see :class:`IesShaping`): × the profile's candela towards the
      direction, which also needs its azimuth in the light's frame
      (:meth:`Light.shaping_factor` computes both from a world direction).
    """

    cone_angle: float = 180.0  # degrees
    cone_softness: float = 0.0  # in [0, 1]
    focus: float = 0.0
    focus_tint: tuple[float, float, float] = (0.0, 0.0, 0.0)
    ies: IesShaping | None = None

    def cone_radians(self) -> tuple[float, float] | None:
        """(θ_cutoff, θ_soft) in radians, None when the cone cuts nothing (180 degrees);
        the parameters of :meth:`factor`'s cone, shared with the bake's GPU evaluation."""
        cutoff = math.radians(min(max(self.cone_angle, 0.0), 180.0))
        return (cutoff, cutoff * (1.0 - self.cone_softness)) if cutoff < math.pi else None

    def factor(self, cos_off_axis, azimuth=None) -> np.ndarray:
        """RGB factor, shape ``cos_off_axis.shape + (3,)``; ``azimuth`` (radians, the
        :class:`IesShaping` convention) is needed only with an IES profile."""
        c = np.clip(np.asarray(cos_off_axis, dtype=np.float64), -1.0, 1.0)
        out = np.ones(c.shape + (3,))
        if self.focus > 0:
            ff = np.abs(c) ** self.focus
            tint = np.asarray(self.focus_tint, dtype=np.float64)
            out = out * (tint + ff[..., None] * (1.0 - tint))
        cone = self.cone_radians()
        if cone is not None:
            cutoff, start = cone
            theta = np.arccos(c)
            if cutoff > start:
                t = np.clip((theta - start) / (cutoff - start), 0.0, 1.0)
                cone = 1.0 - t * t * (3.0 - 2.0 * t)
            else:  # hard cut; exactly at the cutoff counts as inside (hdEmbree's choice)
                cone = (theta <= cutoff).astype(np.float64)
            out = out * cone[..., None]
        if self.ies is not None:
            if azimuth is None:
                raise ValueError("an IES profile needs the emission direction's azimuth (Light.shaping_factor)")
            out = out * self.ies.factor(np.arccos(c), azimuth)[..., None]
        return out


@dataclass(frozen=True, eq=False)
class Light:
    """One UsdLux light, in world space and metres.

    ``kind`` is one of :data:`KINDS`. ``radiance`` is the spec's ``L_color`` (RGB,
    W·m⁻²·sr⁻¹ ≙ nits; see the module docstring) before shaping and texture. For a
    DistantLight of ``angle`` 0 it is the irradiance (W·m⁻²) on a surface facing the light
    (the spec's sizeFactor is 1 there); a DomeLight's is the radiance of every direction,
    times ``texture_file`` when there is one.

    Shapes (metres, local, before the transform's scale): Rect ``width`` × ``height`` in
    the local XY plane, emitting towards local -Z; Disk ``radius`` in XY, emitting towards
    -Z; Sphere ``radius``, emitting outward; Cylinder ``radius`` and ``length`` along local
    X, emitting outward from its side (no end caps); Distant ``angle`` = angular diameter
    in degrees, light travelling along local -Z.
    """

    kind: str
    path: str
    type_name: str
    transform: np.ndarray  # (4, 4) float64, row vectors, translation in metres
    radiance: np.ndarray  # (3,) float64
    width: float = 0.0
    height: float = 0.0
    radius: float = 0.0
    length: float = 0.0
    angle: float = 0.0  # degrees (DistantLight)
    treat_as_point: bool = False
    treat_as_line: bool = False
    normalize: bool = False
    size_factor: float = 1.0  # the divisor used when normalize is on (1 otherwise)
    size_factor_units: str = ""  # "scene units^2", "m^2", "1" (dimensionless) or "" (not normalized)
    world_area: float = 0.0  # m², the emitting surface (area lights)
    intensity: float = 1.0
    exposure: float = 0.0
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    color_temperature: float | None = None  # Kelvin when enabled (after clamping)
    diffuse: float = 1.0  # UsdLux non-physical multiplier of the diffuse response
    specular: float = 1.0
    texture_file: str | None = None  # absolute path (RectLight, DomeLight)
    texture_format: str = ""  # DomeLight: "latlong" (the only one honoured)
    dome_pole: str = "Y"  # DomeLight: texture +Y pole maps to local +Y, or local +Z (DomeLight_1)
    shaping: Shaping | None = None
    file: str = ""

    # ---------------------------------------------------------------- geometry
    @property
    def position(self) -> np.ndarray:
        """World position of the light's origin (metres)."""
        return self.transform[3, :3].copy()

    @property
    def linear(self) -> np.ndarray:
        """The (3, 3) linear part of ``transform`` (row vectors)."""
        return self.transform[:3, :3].copy()

    @property
    def axis(self) -> np.ndarray:
        """World direction of the light's local -Z axis, unit length: the emission
        direction of Rect/Disk lights, the travel direction of a DistantLight's light and
        the ShapingAPI axis."""
        z = -self.transform[2, :3]
        return z / np.linalg.norm(z)

    @property
    def frame(self) -> np.ndarray:
        """(3, 3) orthonormal world frame of the light, rows: its local X and Y (made
        orthogonal to the axis, Gram-Schmidt) and :attr:`axis` (local -Z): the frame the
        ShapingAPI's angles are measured in (exact for rotations and uniform scales; a
        mirrored transform mirrors the azimuth, as its local frame does)."""
        axis = self.axis
        x = self.transform[0, :3] - (self.transform[0, :3] @ axis) * axis
        x = x / np.linalg.norm(x)
        y = self.transform[1, :3] - (self.transform[1, :3] @ axis) * axis - (self.transform[1, :3] @ x) * x
        return np.stack([x, y / np.linalg.norm(y), axis])

    def shaping_factor(self, direction) -> np.ndarray:
        """RGB ShapingAPI factor (...,3) towards unit world emission directions (...,3);
        1 without shaping."""
        w = np.asarray(direction, dtype=np.float64)
        if self.shaping is None:
            return np.ones(w.shape)
        f = self.frame
        if self.shaping.ies is None:
            return self.shaping.factor(w @ f[2])
        return self.shaping.factor(w @ f[2], np.arctan2(-(w @ f[1]), -(w @ f[0])))

    def point_intensity(self, direction, shaped: bool = True) -> np.ndarray:
        """RGB radiant intensity (W·sr⁻¹) of a ``treat_as_point`` SphereLight towards the
        unit world ``direction`` (...,3): ``radiance × projected area × shaping`` (without
        the shaping factor where ``shaped`` is False: a caller that applies it per
        receiver). The
        projected area of the (possibly scaled) sphere is exact: ``π |det A| ‖A⁻¹ω‖``,
        which is ``π r²`` for a round one, so a point facing the light receives exactly
        what the finite sphere gives it while the sphere is above its horizon."""
        w = np.asarray(direction, dtype=np.float64)
        a = self.linear.T * self.radius  # column-vector form: x = A u
        proj = math.pi * abs(np.linalg.det(a)) * np.linalg.norm(np.linalg.solve(a, w.reshape(-1, 3).T).T, axis=1)
        out = proj.reshape(w.shape[:-1])[..., None] * self.radiance
        return out * self.shaping_factor(w) if shaped else out


class LightList(list):
    """``list[Light]`` with the loader's ``warnings``, ``meters_per_unit`` and ``file``."""

    def __init__(self, lights=(), warnings=(), meters_per_unit: float = 1.0, file: str = "",
                 normalize_area: str = "scene"):
        super().__init__(lights)
        self.warnings = list(warnings)
        self.meters_per_unit = meters_per_unit
        self.file = file
        self.normalize_area = normalize_area


# --------------------------------------------------------------------------- formulas
def blackbody_rgb(kelvin: float, normalization: str = "spec") -> np.ndarray:
    """Linear Rec.709 RGB of a blackbody at ``kelvin`` (clamped to 1000–10000 K).

    ``"spec"``: ``UsdLux.BlackbodyTemperatureAsRgb(T) / BlackbodyTemperatureAsRgb(6500)``
    component-wise, so 6500 K is exactly (1, 1, 1), as the clarified spec requires
    ("normalized such that the default value of 6500 will always result in white").
    ``"luma"``: ``UsdLux.BlackbodyTemperatureAsRgb(T)`` as is (Rec.709 luma 1; what Storm
    uses: 6500 K gives (1.043, 0.984, 1.035)).
    """
    from pxr import UsdLux

    t = float(min(max(kelvin, TEMPERATURE_RANGE[0]), TEMPERATURE_RANGE[1]))
    rgb = np.array(UsdLux.BlackbodyTemperatureAsRgb(t), dtype=np.float64)
    if normalization == "luma":
        return rgb
    if normalization != "spec":
        raise ValueError(f"blackbody normalization must be 'spec' or 'luma', not {normalization!r}")
    return rgb / np.array(UsdLux.BlackbodyTemperatureAsRgb(6500.0), dtype=np.float64)


def distant_size_factor(angle_degrees: float) -> float:
    """The spec's DistantLight sizeFactor: θmax = clamp(radians(angle)/2, 0, π); 1 when
    θmax = 0, π·sin²θmax up to π/2, (2 − sin²θmax)·π beyond."""
    theta = min(max(math.radians(angle_degrees) / 2.0, 0.0), math.pi)
    if theta == 0.0:
        return 1.0
    s2 = math.sin(theta) ** 2
    return math.pi * s2 if theta <= math.pi / 2 else (2.0 - s2) * math.pi


def distant_irradiance(light) -> np.ndarray:
    """RGB irradiance a DistantLight gives a surface facing it that sees its whole cone:
    its radiance (diffuse multiplier included) times the spec's sizeFactor, pi sin^2(theta)
    for a cone of half-angle theta (the illuminance itself when `normalize` is on)."""
    return light.radiance * light.diffuse * distant_size_factor(light.angle)


def size_factor(kind: str, linear: np.ndarray, *, width: float = 1.0, height: float = 1.0,
                radius: float = 0.5, length: float = 1.0, angle: float = 0.53) -> float:
    """World-space area of an area light (in the units of its sizes, squared), with the
    (3, 3) row-vector ``linear`` part of its local-to-world transform; the distant factor
    for ``"distant"``; 1 for ``"dome"``.

    Rect: ``|w·X × h·Y|`` (exact for any linear map); Disk: ``π r² |X × Y|`` (exact);
    Sphere: ``4π r²·s²`` for a uniform scale s, an ellipsoid otherwise (Knud Thomsen's
    approximation, p = 1.6075, within 1.1 %); Cylinder: side area ``2π r L·…``, the
    perimeter of an elliptical cross section by Ramanujan's approximation (exact for a
    circle) times the scaled length. X, Y, Z are the transformed local axes.
    """
    m = np.asarray(linear, dtype=np.float64)
    x, y, z = m[0], m[1], m[2]
    if kind == "rect":
        return float(np.linalg.norm(np.cross(width * x, height * y)))
    if kind == "disk":
        return float(math.pi * radius * radius * np.linalg.norm(np.cross(x, y)))
    if kind == "sphere":
        a, b, c = (radius * float(np.linalg.norm(v)) for v in (x, y, z))
        if np.isclose(a, b, rtol=1e-12) and np.isclose(b, c, rtol=1e-12):
            return 4.0 * math.pi * a * a
        p = 1.6075
        return 4.0 * math.pi * (((a * b) ** p + (a * c) ** p + (b * c) ** p) / 3.0) ** (1.0 / p)
    if kind == "cylinder":
        ln = length * float(np.linalg.norm(x))
        a, b = radius * float(np.linalg.norm(y)), radius * float(np.linalg.norm(z))
        perimeter = math.pi * (3.0 * (a + b) - math.sqrt((3.0 * a + b) * (a + 3.0 * b)))
        return perimeter * ln
    if kind == "distant":
        return distant_size_factor(angle)
    if kind == "dome":
        return 1.0
    raise ValueError(f"unknown light kind {kind!r}")


def rect_texture_pixel(x, y, width: float, height: float):
    """Image position (column, row fractions in [0, 1], row 0 = top) of the local point
    (x, y) of a RectLight: the schema's "a texture file's min coordinates should be at
    (+X, +Y) and max coordinates at (-X, -Y)", read as image coordinates. Seen from the
    lit side (looking along +Z, +X on the viewer's left) the image is therefore upright and
    not mirrored. (hdEmbree puts column 0 at -X instead, i.e. mirrored.)"""
    return 0.5 - np.asarray(x) / width, 0.5 - np.asarray(y) / height


def dome_direction_to_pixel(direction_local):
    """Lat-long image position (column, row fractions, row 0 = top) of a unit direction in
    the dome's texture frame (+Y pole): the OpenEXR / hdEmbree layout,
    ``u = 0.5 - atan2(x, z)/2π`` (+Z at the centre column, +X at u = 0.25),
    ``v = acos(y)/π`` (+Y at the top row)."""
    d = np.asarray(direction_local, dtype=np.float64)
    u = np.mod(0.5 - np.arctan2(d[..., 0], d[..., 2]) / (2.0 * math.pi), 1.0)
    v = np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / math.pi
    return u, v


# --------------------------------------------------------------------------- loading
def load_lights(stage_or_path, time=None, *, normalize_area: str = "scene",
                blackbody: str = "spec") -> LightList:
    """Every supported, visible UsdLux light of a stage (a path or an open ``Usd.Stage``).

    ``time``: a ``Usd.TimeCode`` or a frame number; ``None`` means
    ``Usd.TimeCode.Default()``. At the Default time, time-sampled attributes give their
    default (or schema fallback) value, not a sample; a warning names them (luxtest's
    lights are all time-sampled: pass a frame).
    ``normalize_area``: ``"scene"`` (spec: sizeFactor in scene units²) or ``"meters"``
    (OpenUSD PR 3587: m²). ``blackbody``: ``"spec"`` or ``"luma"`` (see :func:`blackbody_rgb`).
    Raises :class:`SceneError` listing every bad value found.
    """
    if normalize_area not in ("scene", "meters"):
        raise ValueError(f"normalize_area must be 'scene' or 'meters', not {normalize_area!r}")
    if blackbody not in ("spec", "luma"):
        raise ValueError(f"blackbody must be 'spec' or 'luma', not {blackbody!r}")
    stage, file = open_stage(stage_or_path)
    loader = _LightLoader(stage, file, resolve_time(time), normalize_area, blackbody)
    return loader.run()


class _LightLoader:
    def __init__(self, stage, file, time, normalize_area, blackbody):
        self.stage, self.file, self.time = stage, file, time
        self.p = Problems(file)
        self.mpu, self.up = stage_units(stage, file, self.p.warnings)
        self.normalize_area, self.blackbody = normalize_area, blackbody
        self.lights: list[Light] = []

    def run(self) -> LightList:
        from pxr import Usd, UsdGeom, UsdLux

        self.xf = UsdGeom.XformCache(self.time)
        it = iter(Usd.PrimRange.Stage(self.stage, Usd.TraverseInstanceProxies(Usd.PrimDefaultPredicate)))
        for prim in it:
            if prim.IsA(UsdGeom.Imageable):
                img = UsdGeom.Imageable(prim)
                if img.GetVisibilityAttr().Get(self.time) == UsdGeom.Tokens.invisible:
                    it.PruneChildren()
                    continue
                if prim.IsA(UsdGeom.PointInstancer):
                    it.PruneChildren()
                    self._instanced_lights(prim)
                    continue
            if not prim.HasAPI(UsdLux.LightAPI):
                continue
            if prim.IsA(UsdGeom.Imageable) and UsdGeom.Imageable(prim).ComputePurpose() in (
                    UsdGeom.Tokens.guide, UsdGeom.Tokens.proxy):
                continue
            self._light(prim)
        self.p.raise_if_errors("the lights")
        return LightList(self.lights, self.p.warnings, self.mpu, self.file, self.normalize_area)

    def _instanced_lights(self, instancer) -> None:
        from pxr import Usd, UsdLux

        for prim in Usd.PrimRange(instancer, Usd.TraverseInstanceProxies()):
            if prim != instancer and prim.HasAPI(UsdLux.LightAPI):
                self.p.warn(prim, "lights inside PointInstancer prototypes are not supported; ignored")

    # ------------------------------------------------------------------ one light
    def _light(self, prim) -> None:
        from pxr import Tf, UsdLux

        kind = None
        for schema, k in ((UsdLux.RectLight, "rect"), (UsdLux.DiskLight, "disk"),
                          (UsdLux.SphereLight, "sphere"), (UsdLux.CylinderLight, "cylinder"),
                          (UsdLux.DistantLight, "distant"), (UsdLux.DomeLight, "dome"),
                          (UsdLux.DomeLight_1, "dome")):
            if prim.IsA(schema):
                kind = k
                break
        type_name = str(prim.GetTypeName())
        if kind is None:
            if prim.HasAPI(UsdLux.MeshLightAPI):
                what = "MeshLightAPI (emissive mesh light)"
            elif prim.HasAPI(UsdLux.VolumeLightAPI):
                what = "VolumeLightAPI"
            elif prim.IsA(UsdLux.PortalLight):
                what = "PortalLight (portals only guide a dome light)"
            else:
                what = f"light type {type_name or '(typeless)'}"
            self.p.warn(prim, f"{what} is not supported; the light is ignored")
            return

        ok = True
        self._time_sample_note(prim)
        self._old_names(prim)
        api = UsdLux.LightAPI(prim)
        intensity = self._scalar(prim, api.GetIntensityAttr(), minimum=0.0)
        exposure = self._scalar(prim, api.GetExposureAttr(), minimum=None)
        color = self._color(prim, api.GetColorAttr())
        normalize = bool(self._get(prim, api.GetNormalizeAttr(), False))
        diffuse = self._scalar(prim, api.GetDiffuseAttr(), minimum=0.0)
        specular = self._scalar(prim, api.GetSpecularAttr(), minimum=0.0)
        if any(v is None for v in (intensity, exposure, color, diffuse, specular)):
            ok = False
        if specular is not None and specular != 1.0:
            self.p.warn(prim, f"{specular:g}: the specular multiplier has no effect on diffuse light maps",
                        "inputs:specular")
        temperature = None
        if bool(self._get(prim, api.GetEnableColorTemperatureAttr(), False)):
            temperature = self._scalar(prim, api.GetColorTemperatureAttr(), minimum=0.0, positive=True)
            if temperature is None:
                ok = False
            elif not TEMPERATURE_RANGE[0] <= temperature <= TEMPERATURE_RANGE[1]:
                clamped = min(max(temperature, TEMPERATURE_RANGE[0]), TEMPERATURE_RANGE[1])
                self.p.warn(prim, f"{temperature:g} K is outside UsdLux's valid range "
                            f"{TEMPERATURE_RANGE[0]:g}-{TEMPERATURE_RANGE[1]:g} K; clamped to {clamped:g} K",
                            "inputs:colorTemperature")
                temperature = clamped
        self._linking(prim, api)

        # Transform: translation into metres.
        try:
            m = gf_matrix(self.xf.GetLocalToWorldTransform(prim))
        except Tf.ErrorException as exc:  # an xformOp holding a value of the wrong type
            self.p.error(prim, "xformOpOrder", f"the transform cannot be computed: {tf_message(exc)}")
            return
        if not np.isfinite(m).all():
            self.p.error(prim, "xformOp", "the local-to-world transform is not finite")
            return
        lin = m[:3, :3]
        shape = dict(width=0.0, height=0.0, radius=0.0, length=0.0, angle=0.0)
        extra: dict = {}
        if kind == "rect":
            r = UsdLux.RectLight(prim)
            shape["width"] = self._scalar(prim, r.GetWidthAttr(), minimum=0.0, positive=True)
            shape["height"] = self._scalar(prim, r.GetHeightAttr(), minimum=0.0, positive=True)
            extra["texture_file"] = self._texture(prim, r.GetTextureFileAttr())
        elif kind == "disk":
            shape["radius"] = self._scalar(prim, UsdLux.DiskLight(prim).GetRadiusAttr(), minimum=0.0, positive=True)
        elif kind == "sphere":
            s = UsdLux.SphereLight(prim)
            shape["radius"] = self._scalar(prim, s.GetRadiusAttr(), minimum=0.0, positive=True)
            extra["treat_as_point"] = bool(self._get(prim, s.GetTreatAsPointAttr(), False))
        elif kind == "cylinder":
            c = UsdLux.CylinderLight(prim)
            shape["radius"] = self._scalar(prim, c.GetRadiusAttr(), minimum=0.0, positive=True)
            shape["length"] = self._scalar(prim, c.GetLengthAttr(), minimum=0.0, positive=True)
            extra["treat_as_line"] = bool(self._get(prim, c.GetTreatAsLineAttr(), False))
        elif kind == "distant":
            angle = self._scalar(prim, UsdLux.DistantLight(prim).GetAngleAttr(), minimum=0.0)
            if angle is not None and angle >= 360.0:
                self.p.warn(prim, f"{angle:g} degrees is outside [0, 360); clipped to 360", "inputs:angle")
                angle = 360.0
            shape["angle"] = angle
        else:  # dome
            extra.update(self._dome(prim))
        if any(v is None for v in shape.values()):
            ok = False
        if kind != "rect" and kind != "dome" and prim.GetAttribute("inputs:texture:file").HasAuthoredValue():
            self.p.warn(prim, f"textures on {type_name} are not supported; ignored", "inputs:texture:file")
        shaping = self._shaping(prim, kind)
        if extra.pop("_bad", False) or (kind == "rect" and extra["texture_file"] is None):
            ok = False
        if kind == "rect":
            extra["texture_file"] = extra["texture_file"] or None
        if not ok:
            return

        # Size factor (in the authored units), world area in m².
        sizes = {k: v for k, v in shape.items() if k in ("width", "height", "radius", "length")}
        area_su = size_factor(kind, lin, **sizes, angle=shape["angle"]) if kind != "dome" else 1.0
        area_lights = ("rect", "disk", "sphere", "cylinder")
        if kind in area_lights and not (area_su > 0 and math.isfinite(area_su)):
            self.p.error(prim, "xformOp", f"the transform collapses the light to zero area ({area_su:g})")
            return
        world_area = area_su * self.mpu ** 2 if kind in area_lights else 0.0
        factor, units = 1.0, ""
        if normalize:
            if kind in area_lights:
                factor = area_su if self.normalize_area == "scene" else world_area
                units = "scene units^2" if self.normalize_area == "scene" else "m^2"
            elif kind == "distant":
                factor, units = distant_size_factor(shape["angle"]), "1"
            else:
                units = "1"  # the dome ignores normalize
        try:
            scalar = intensity * 2.0 ** exposure / factor
        except OverflowError:
            scalar = math.inf
        if not math.isfinite(scalar):
            self.p.error(prim, "inputs:exposure", f"intensity·2^exposure overflows ({intensity:g}·2^{exposure:g})")
            return
        radiance = scalar * color
        if temperature is not None:
            radiance = radiance * blackbody_rgb(temperature, self.blackbody)

        mm = m.copy()
        mm[3, :3] *= self.mpu
        for key in ("width", "height", "radius", "length"):
            shape[key] = float(shape[key]) * self.mpu
        self.lights.append(Light(
            kind=kind, path=str(prim.GetPath()), type_name=type_name, transform=mm, radiance=radiance,
            **shape, normalize=normalize, size_factor=factor, size_factor_units=units,
            world_area=world_area, intensity=intensity, exposure=exposure, color=color,
            color_temperature=temperature, diffuse=diffuse, specular=specular, shaping=shaping,
            file=self.file, **extra))

    # ------------------------------------------------------------------ attributes
    def _get(self, prim, attr, fallback):
        if not attr:
            return fallback
        if attr.HasAuthoredConnections():
            self.p.warn(prim, "input connections are not followed; the attribute's own value is used",
                        attr.GetName())
        value = attr.Get(self.time)
        return fallback if value is None else value

    def _scalar(self, prim, attr, *, minimum: float | None, positive: bool = False):
        value = self._get(prim, attr, None)
        name = attr.GetName() if attr else "?"
        if value is None:
            self.p.error(prim, name, "no value (and no schema fallback)")
            return None
        numbers = as_numbers(value, 1)
        if numbers is None:
            self.p.error(prim, name, f"{value!r} is not a number")
            return None
        v = numbers[0]
        if not math.isfinite(v):
            self.p.error(prim, name, f"{v} is not finite")
            return None
        if positive and v <= 0:
            self.p.error(prim, name, f"{v:g}: must be > 0" + (" (a zero-size light emits nothing)" if v == 0 else ""))
            return None
        if minimum is not None and v < minimum:
            self.p.error(prim, name, f"{v:g} is negative")
            return None
        return v

    def _color(self, prim, attr):
        value = self._get(prim, attr, (1.0, 1.0, 1.0))
        numbers = as_numbers(value, 3)
        c = np.array(numbers if numbers is not None else (), dtype=np.float64)
        if c.shape != (3,) or not np.isfinite(c).all():
            self.p.error(prim, attr.GetName(), f"{value!r} is not a finite RGB colour")
            return None
        if (c < 0).any():
            self.p.error(prim, attr.GetName(), f"{tuple(c.tolist())} has negative components")
            return None
        return c

    def _time_sample_note(self, prim) -> None:
        if not self.time.IsDefault():
            return
        sampled = [a.GetName() for a in prim.GetAuthoredAttributes()
                   if a.GetNumTimeSamples() > 0 and (a.GetName().startswith("inputs:") or a.GetName().startswith("xformOp")
                                                     or a.GetName() in ("visibility", "treatAsPoint", "treatAsLine"))]
        if sampled:
            shown = ", ".join(sampled[:6]) + (f", ... {len(sampled) - 6} more" if len(sampled) > 6 else "")
            self.p.warn(prim, f"{len(sampled)} attributes are time-sampled ({shown}) but the time is Default: "
                        "their default or schema fallback values are used; pass a frame")

    def _old_names(self, prim) -> None:
        for name in _OLD_NAMES:
            a = prim.GetAttribute(name)
            if a and a.HasAuthoredValue():
                self.p.warn(prim, f"unprefixed (pre-21.05 UsdLux) attribute ignored; author inputs:{name}", name)

    def _linking(self, prim, api) -> None:
        for coll, label in ((api.GetLightLinkCollectionAPI(), "collection:lightLink"),
                            (api.GetShadowLinkCollectionAPI(), "collection:shadowLink")):
            if not coll:
                continue
            restricted = []
            inc_root = coll.GetIncludeRootAttr()
            if inc_root and inc_root.HasAuthoredValue() and not inc_root.Get():
                restricted.append("includeRoot = false")
            if coll.GetIncludesRel().GetTargets():
                restricted.append("includes")
            if coll.GetExcludesRel().GetTargets():
                restricted.append("excludes")
            expr_attr = coll.GetMembershipExpressionAttr()
            if expr_attr and expr_attr.HasAuthoredValue():
                expr = expr_attr.Get()
                if expr is not None and not expr.IsEmpty():
                    restricted.append("membershipExpression")
            if restricted:
                what = "light linking" if label.endswith("lightLink") else "shadow linking"
                self.p.warn(prim, f"{what} ({', '.join(restricted)}) is not supported; the light "
                            + ("illuminates every prim" if what == "light linking" else "shadows every prim"), label)
        filters = prim.GetRelationship("light:filters")
        if filters and filters.GetTargets():
            self.p.warn(prim, f"light filters are not supported; {len(filters.GetTargets())} ignored", "light:filters")

    def _texture(self, prim, attr):
        """Absolute path of a light texture, '' when none; None (with an error) when it
        cannot be found or read."""
        if not attr:
            return ""
        authored, resolved, expected = asset_path(attr, self.time)
        if not authored:
            return ""
        if not resolved:
            self.p.error(prim, attr.GetName(), f"@{authored}@ cannot be resolved (no file at {expected})")
            return None
        problem = _oiio_problem(resolved)
        if problem:
            self.p.error(prim, attr.GetName(), f"{resolved}: {problem}")
            return None
        return resolved

    def _dome(self, prim) -> dict:
        from pxr import UsdLux

        dome = UsdLux.DomeLight(prim) if prim.IsA(UsdLux.DomeLight) else UsdLux.DomeLight_1(prim)
        out: dict = {"texture_format": "", "dome_pole": "Y"}
        tex = self._texture(prim, dome.GetTextureFileAttr())
        if tex is None:
            out["_bad"] = True
            tex = ""
        fmt = str(self._get(prim, dome.GetTextureFormatAttr(), "automatic"))
        if tex:
            if fmt in ("latlong",):
                out["texture_format"] = "latlong"
            elif fmt == "automatic":
                out["texture_format"] = "latlong"
                w, h = _oiio_size(tex)
                if w != 2 * h:
                    self.p.warn(prim, f"'automatic' is read as latlong, but the image is {w}x{h} (not 2:1)",
                                "inputs:texture:format")
            else:
                self.p.warn(prim, f"{fmt!r} dome textures are not supported (only latlong); the texture is "
                            "ignored and the dome emits its constant colour", "inputs:texture:format")
                tex = ""
        out["texture_file"] = tex or None
        portals = dome.GetPortalsRel() if hasattr(dome, "GetPortalsRel") else prim.GetRelationship("portals")
        if portals and portals.GetTargets():
            self.p.warn(prim, f"portals are not supported; {len(portals.GetTargets())} ignored (the dome lights "
                        "every direction)", "portals")
        if prim.IsA(UsdLux.DomeLight_1):
            pole = str(self._get(prim, UsdLux.DomeLight_1(prim).GetPoleAxisAttr(), "scene"))
            if pole == "scene":
                pole = self.up
            out["dome_pole"] = "Z" if pole == "Z" else "Y"
        return out

    def _shaping(self, prim, kind):
        from pxr import UsdLux

        names = [a.GetName() for a in prim.GetAuthoredAttributes() if a.GetName().startswith("inputs:shaping:")]
        applied = prim.HasAPI(UsdLux.ShapingAPI)
        if not applied and not names:
            return None
        sh = UsdLux.ShapingAPI(prim)

        def val(attr, name, fallback):
            if not attr:
                attr = prim.GetAttribute(name)
            v = self._get(prim, attr, None) if attr else None
            return fallback if v is None else v

        angle = float(val(sh.GetShapingConeAngleAttr(), "inputs:shaping:cone:angle", 90.0 if applied else 180.0))
        soft = float(val(sh.GetShapingConeSoftnessAttr(), "inputs:shaping:cone:softness", 0.0))
        focus = float(val(sh.GetShapingFocusAttr(), "inputs:shaping:focus", 0.0))
        tint = tuple(float(x) for x in val(sh.GetShapingFocusTintAttr(), "inputs:shaping:focusTint", (0.0, 0.0, 0.0)))
        ies_attr = sh.GetShapingIesFileAttr() or prim.GetAttribute("inputs:shaping:ies:file")
        ies = self._ies(prim, ies_attr, val(sh.GetShapingIesAngleScaleAttr(), "inputs:shaping:ies:angleScale", 0.0),
                        bool(val(sh.GetShapingIesNormalizeAttr(), "inputs:shaping:ies:normalize", False)))
        bad = False
        for name, v in (("cone:angle", angle), ("cone:softness", soft), ("focus", focus)):
            if not math.isfinite(v):
                self.p.error(prim, f"inputs:shaping:{name}", f"{v} is not finite")
                bad = True
        if not all(math.isfinite(x) for x in tint) or len(tint) != 3:
            self.p.error(prim, "inputs:shaping:focusTint", f"{tint} is not a finite RGB colour")
            bad = True
        if bad or ies is False:
            return None
        if angle < 0:
            self.p.error(prim, "inputs:shaping:cone:angle", f"{angle:g} is negative")
            return None
        if not 0.0 <= soft <= 1.0:
            self.p.warn(prim, f"{soft:g} is outside [0, 1]; clamped", "inputs:shaping:cone:softness")
            soft = min(max(soft, 0.0), 1.0)
        if focus < 0:
            self.p.warn(prim, f"{focus:g}: negative focus is ignored (as the spec says)", "inputs:shaping:focus")
            focus = 0.0
        if not applied:
            self.p.warn(prim, "inputs:shaping:* authored without ShapingAPI applied; honoured anyway",
                        names[0])
        active_focus = focus > 0 and tint != (1.0, 1.0, 1.0)
        # The cone starts to attenuate at angle·(1 - softness). Rect and Disk lights emit
        # into their -Z hemisphere only, so nothing from 90 degrees on changes them.
        active_cone = min(angle, 180.0) * (1.0 - soft) < (90.0 if kind in ("rect", "disk") else 180.0)
        if kind in ("distant", "dome"):
            if active_focus or active_cone or ies:
                self.p.warn(prim, f"ShapingAPI has no effect on a {prim.GetTypeName()}; ignored", "inputs:shaping")
            return None
        if not (active_focus or active_cone or ies):
            return None
        if applied and kind in ("sphere", "cylinder") and not sh.GetShapingConeAngleAttr().HasAuthoredValue():
            self.p.warn(prim, "not authored: ShapingAPI's fallback of 90 degrees limits emission to the local "
                        "-Z hemisphere", "inputs:shaping:cone:angle")
        return Shaping(min(angle, 180.0), soft, focus if active_focus else 0.0, tint, ies or None)

    def _ies(self, prim, attr, angle_scale, normalize):
        """The light's IES profile: None when no file is authored, False (with an error
        naming the prim, the attribute and the file) when it cannot be used."""
        from .ies import IesError, load_ies

        authored, resolved, expected = asset_path(attr, self.time) if attr else ("", "", "")
        if not authored:
            return None
        name = "inputs:shaping:ies:file"
        if not resolved:
            self.p.error(prim, name, f"@{authored}@ cannot be resolved (no file at {expected})")
            return False
        scale = float(angle_scale)
        if not math.isfinite(scale):
            self.p.error(prim, "inputs:shaping:ies:angleScale", f"{scale} is not finite")
            return False
        try:
            profile = load_ies(resolved)
        except IesError as exc:
            self.p.error(prim, name, f"{resolved}: {exc}")
            return False
        return IesShaping(profile, scale, normalize, resolved)


# --------------------------------------------------------------------------- textures
def _oiio_problem(path: str) -> str:
    """'' when OpenImageIO can open the image's header, else the reason."""
    try:
        import OpenImageIO as oiio
    except ImportError as exc:  # pragma: no cover - a dependency of rbvk
        return f"OpenImageIO is not available ({exc})"
    inp = oiio.ImageInput.open(path)
    if inp is None:
        return f"not a readable image ({' '.join(oiio.geterror().split()) or 'unknown format'})"
    inp.close()
    return ""


def _oiio_size(path: str) -> tuple[int, int]:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(path)
    spec = inp.spec()
    inp.close()
    return spec.width, spec.height

