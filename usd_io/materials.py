"""UsdPreviewSurface materials bound to prims, with their textures located and checked.

``load_materials(stage, prim_paths)`` resolves each prim's bound material with
``UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial("full")`` (which falls back to
the all-purpose binding, as UsdRender's default ``materialBindingPurposes = ["full", ""]``
does), takes its surface for the ``rbvk`` render context (falling back to the universal
one) and reads the UsdPreviewSurface inputs a light-map baker needs:

* ``diffuseColor``, ``emissiveColor``, ``opacity``, ``roughness``, ``metallic``,
  ``specularColor``, ``normal``, ``displacement``, ``occlusion``, ``clearcoat``,
  ``clearcoatRoughness``: a constant (authored, from a material interface input, or the
  spec's fallback) or a ``UsdUVTexture`` (``file``, ``sourceColorSpace``, ``scale``,
  ``bias``, ``fallback``, ``wrapS``/``wrapT``, the connected output channel) whose ``st``
  comes from a ``UsdPrimvarReader_float2`` (``varname``, default ``st``), optionally
  through a ``UsdTransform2d``;
* ``opacityThreshold``, ``useSpecularWorkflow``, ``ior`` as plain values.

Textures are only located, not loaded: :class:`Texture` holds the resolved absolute path
and the effective colour space (``auto`` is sRGB for 8-bit 3- or 4-channel images, raw
otherwise, as the spec says), with the image header OpenImageIO reads to decide it.
Unbound prims get :data:`DEFAULT_MATERIAL` (UsdPreviewSurface fallbacks: diffuse 0.18
grey) without a warning. Anything read but unsupported (a non-UsdPreviewSurface or
MaterialX surface, an input fed by an unsupported node, a constant displacement, unknown inputs) is
a warning naming the prim and the input. Missing or unreadable texture files and
non-finite constants are errors, all raised together in one :class:`SceneError`
(``missing_textures="warn"`` turns missing/unreadable textures into warnings, and the
input then takes the UsdUVTexture ``fallback``, as a renderer would).

Per-face bindings: a prim's ``materialBind`` GeomSubsets get their own entries (keyed by
the subset's path) and ``MaterialMap.subsets[prim_path]`` lists ``(subset_path,
face_indices)``; faces in no subset use the prim's own entry.

On a stage baked by ``rbvk bake --bind full|variant`` the bound material is the bake's
emit-only light-map material; the production one it replaced (recorded by the bake,
usd_io.lightmap_binding) is read instead.
"""
from __future__ import annotations

import glob
import math
from dataclasses import dataclass, field, replace

import numpy as np

from .common import Problems, SceneError, as_numbers, asset_path, open_stage, resolve_time
from .lightmap_binding import ORIGINAL, is_lightmap_material, original_material

__all__ = ["SceneError", "Material", "MaterialInput", "MaterialMap", "Texture", "UVTransform",
           "DEFAULT_MATERIAL", "load_materials", "PREVIEW_SURFACE_FALLBACKS"]

#: UsdPreviewSurface inputs and their spec fallbacks (docs/spec_usdpreviewsurface.rst v2.5).
PREVIEW_SURFACE_FALLBACKS: dict[str, object] = {
    "diffuseColor": (0.18, 0.18, 0.18),
    "emissiveColor": (0.0, 0.0, 0.0),
    "useSpecularWorkflow": 0,
    "specularColor": (0.0, 0.0, 0.0),
    "metallic": 0.0,
    "roughness": 0.5,
    "clearcoat": 0.0,
    "clearcoatRoughness": 0.01,
    "opacity": 1.0,
    "opacityMode": "transparent",
    "opacityThreshold": 0.0,
    "ior": 1.5,
    "normal": (0.0, 0.0, 1.0),
    "displacement": 0.0,
    "occlusion": 1.0,
}
_TEXTURABLE = ("diffuseColor", "emissiveColor", "specularColor", "metallic", "roughness", "clearcoat",
               "clearcoatRoughness", "opacity", "normal", "displacement", "occlusion")
_PLAIN = ("useSpecularWorkflow", "opacityThreshold", "ior", "opacityMode")
_WRAPS = ("black", "clamp", "repeat", "mirror", "useMetadata")
#: OpenImageIO "wrapmodes" metadata -> UsdUVTexture wrap token.
_OIIO_WRAP = {"black": "black", "clamp": "clamp", "periodic": "repeat", "mirror": "mirror"}


# --------------------------------------------------------------------------- data
@dataclass(frozen=True)
class UVTransform:
    """UsdTransform2d: ``st' = in · scale · rotate + translation`` (rotation in degrees,
    counter-clockwise)."""

    scale: tuple[float, float] = (1.0, 1.0)
    rotation: float = 0.0
    translation: tuple[float, float] = (0.0, 0.0)
    shader: str = ""

    def apply(self, st) -> np.ndarray:
        st = np.asarray(st, dtype=np.float64) * np.asarray(self.scale)
        c, s = math.cos(math.radians(self.rotation)), math.sin(math.radians(self.rotation))
        rotated = np.stack([st[..., 0] * c - st[..., 1] * s, st[..., 0] * s + st[..., 1] * c], axis=-1)
        return rotated + np.asarray(self.translation)


@dataclass(frozen=True)
class Texture:
    """A UsdUVTexture feeding a material input (pixels not loaded).

    ``file`` is the resolved absolute path (for a UDIM set, the absolute pattern with
    ``<UDIM>``, and ``udim_tiles`` the tiles found). ``color_space`` is the effective one,
    ``"sRGB"`` or ``"raw"``; ``source_color_space`` what was authored. ``output`` is the
    connected output (``r g b a rgb``). Lookups: ``value = texel · scale + bias``, image
    row ``(1 - t)·height`` (st (0,0) is the image's lower left).
    """

    file: str
    asset: str
    color_space: str
    source_color_space: str
    output: str
    uv_primvar: str = "st"
    uv_transform: UVTransform | None = None
    scale: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    bias: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fallback: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    wrap_s: str = "black"  # effective (useMetadata resolved)
    wrap_t: str = "black"
    shader: str = ""
    width: int = 0
    height: int = 0
    channels: int = 0
    pixel_format: str = ""
    udim_tiles: tuple[str, ...] = ()


@dataclass(frozen=True)
class MaterialInput:
    """A constant ``value`` (float or RGB/XYZ tuple), or a ``texture`` (then ``value`` is
    the surface's fallback, for reference). ``authored``: not the spec fallback."""

    value: object
    texture: Texture | None = None
    authored: bool = False

    @property
    def is_textured(self) -> bool:
        return self.texture is not None


def _fallback_input(name: str) -> MaterialInput:
    return MaterialInput(PREVIEW_SURFACE_FALLBACKS[name])


@dataclass(frozen=True)
class Material:
    """The parts of a UsdPreviewSurface a baker uses. ``path`` is the Material prim
    (None for :data:`DEFAULT_MATERIAL`), ``shader`` the surface shader prim."""

    path: str | None = None
    shader: str | None = None
    diffuse_color: MaterialInput = field(default_factory=lambda: _fallback_input("diffuseColor"))
    emissive_color: MaterialInput = field(default_factory=lambda: _fallback_input("emissiveColor"))
    opacity: MaterialInput = field(default_factory=lambda: _fallback_input("opacity"))
    opacity_threshold: float = 0.0
    opacity_mode: str = "transparent"
    roughness: MaterialInput = field(default_factory=lambda: _fallback_input("roughness"))
    metallic: MaterialInput = field(default_factory=lambda: _fallback_input("metallic"))
    use_specular_workflow: bool = False
    specular_color: MaterialInput = field(default_factory=lambda: _fallback_input("specularColor"))
    ior: float = 1.5
    clearcoat: MaterialInput = field(default_factory=lambda: _fallback_input("clearcoat"))
    clearcoat_roughness: MaterialInput = field(default_factory=lambda: _fallback_input("clearcoatRoughness"))
    normal: MaterialInput = field(default_factory=lambda: _fallback_input("normal"))
    displacement: MaterialInput = field(default_factory=lambda: _fallback_input("displacement"))
    occlusion: MaterialInput = field(default_factory=lambda: _fallback_input("occlusion"))
    binding: str | None = None  # the binding relationship that chose it

    @property
    def is_default(self) -> bool:
        return self.path is None

    @property
    def cutout(self) -> bool:
        """Binary cut-out: opacity below ``opacity_threshold`` is not rendered."""
        return self.opacity_threshold > 0

    def textures(self) -> dict[str, Texture]:
        """Input name -> Texture, for every textured input."""
        out = {}
        for name in ("diffuse_color", "emissive_color", "opacity", "roughness", "metallic", "specular_color",
                     "clearcoat", "clearcoat_roughness", "normal", "displacement", "occlusion"):
            inp = getattr(self, name)
            if inp.texture is not None:
                out[name] = inp.texture
        return out


#: What an unbound prim gets: every UsdPreviewSurface fallback (diffuse 0.18 grey).
DEFAULT_MATERIAL = Material()


class MaterialMap(dict):
    """``dict[prim_path, Material]`` with the loader's ``warnings``, ``subsets``
    (prim path -> [(GeomSubset path, face indices)]) and ``file``."""

    def __init__(self, items=(), warnings=(), subsets=None, file: str = ""):
        super().__init__(items)
        self.warnings = list(warnings)
        self.subsets: dict[str, list[tuple[str, np.ndarray]]] = dict(subsets or {})
        self.file = file


# --------------------------------------------------------------------------- loading
def load_materials(stage, prim_paths, time=None, *, render_context: str = "rbvk",
                   missing_textures: str = "error") -> MaterialMap:
    """``{prim path: Material}`` for each of ``prim_paths`` (strings or Sdf.Paths; mesh
    prims, instance proxies and GeomSubsets all work), plus entries for their
    ``materialBind`` GeomSubsets. ``stage``: an open ``Usd.Stage`` or a path.
    Raises :class:`SceneError` listing missing/unreadable textures and bad values."""
    if missing_textures not in ("error", "warn"):
        raise ValueError(f"missing_textures must be 'error' or 'warn', not {missing_textures!r}")
    stage, file = open_stage(stage)
    return _MaterialLoader(stage, file, resolve_time(time), render_context, missing_textures).run(prim_paths)


class _MaterialLoader:
    def __init__(self, stage, file, time, render_context, missing_textures):
        self.stage, self.file, self.time = stage, file, time
        self.context = render_context
        self.missing = missing_textures
        self.p = Problems(file)
        self._cache: dict[str, Material] = {}
        self._header: dict[str, tuple] = {}

    def run(self, prim_paths) -> MaterialMap:
        from pxr import UsdGeom, UsdShade

        out: dict[str, Material] = {}
        subsets: dict[str, list[tuple[str, np.ndarray]]] = {}
        for raw in prim_paths:
            path = str(raw)
            prim = self.stage.GetPrimAtPath(path)
            if not prim or not prim.IsValid():
                self.p.error(path, "(prim)", "no such prim on the stage")
                continue
            out[path] = self._bound(prim)
            if prim.IsA(UsdGeom.Imageable):
                found = []
                for subset in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets():
                    sp = str(subset.GetPath())
                    indices = np.asarray(subset.GetIndicesAttr().Get(self.time) or [], dtype=np.int64)
                    out[sp] = self._bound(subset.GetPrim())
                    found.append((sp, indices))
                if found:
                    subsets[path] = found
        self.p.raise_if_errors("the materials")
        return MaterialMap(out, self.p.warnings, subsets, self.file)

    def _bound(self, prim) -> Material:
        from pxr import UsdShade

        rel = prim.GetRelationship("material:binding")
        if rel and rel.HasAuthoredTargets() and not prim.HasAPI(UsdShade.MaterialBindingAPI):
            self.p.warn(prim, "a material binding is authored but MaterialBindingAPI is not applied "
                        "(USD still honours it for now)", "material:binding")
        mat, binding = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial(UsdShade.Tokens.full)
        if is_lightmap_material(mat):
            # a stage baked with --bind full or variant: the light map is not the surface
            mat, binding = original_material(prim), prim.GetRelationship(ORIGINAL)
        if not mat:
            return DEFAULT_MATERIAL
        key = str(mat.GetPath())
        if key not in self._cache:
            self._cache[key] = self._material(mat)
        found = self._cache[key]
        return replace(found, binding=str(binding.GetPath()) if binding else None)

    # ------------------------------------------------------------------ one material
    def _material(self, mat) -> Material:
        from pxr import UsdShade

        shader, _, _ = mat.ComputeSurfaceSource(self.context)
        mprim = mat.GetPrim()
        if not shader:
            others = [o.GetBaseName() for o in mat.GetSurfaceOutputs()
                      if o.GetBaseName() != "surface" and o.HasConnectedSource()]
            if others:
                self.p.warn(mprim, f"only {', '.join(others)} surface outputs (e.g. MaterialX) and no universal "
                            "UsdPreviewSurface; the default material (diffuse 0.18) is used", "outputs:surface")
            else:
                self.p.warn(mprim, "no surface shader is connected; the default material (diffuse 0.18) is used",
                            "outputs:surface")
            return replace(DEFAULT_MATERIAL, path=str(mat.GetPath()))
        sid = shader.GetShaderId()
        if sid != "UsdPreviewSurface":
            what = sid or f"implementationSource {shader.GetImplementationSource()}"
            kind = " (MaterialX)" if (sid or "").startswith("ND_") else ""
            self.p.warn(shader.GetPrim(), f"surface shader {what}{kind} is not a UsdPreviewSurface; the default "
                        "material (diffuse 0.18) is used", "info:id")
            return replace(DEFAULT_MATERIAL, path=str(mat.GetPath()), shader=str(shader.GetPath()))

        sprim = shader.GetPrim()
        known = set(PREVIEW_SURFACE_FALLBACKS)
        for inp in shader.GetInputs():
            name = inp.GetBaseName()
            if name not in known:
                self.p.warn(sprim, "not a UsdPreviewSurface input; ignored", f"inputs:{name}")
        values: dict[str, object] = {}
        for name in _TEXTURABLE:
            values[name] = self._input(shader, name)
        plain = {name: self._plain(shader, name) for name in _PLAIN}
        disp = values["displacement"]
        if disp.texture is None and disp.authored and disp.value != 0.0:
            self.p.warn(sprim, "a constant displacement is not applied (only a UsdUVTexture height map displaces "
                        "geometry, through the tessellation stages)", "inputs:displacement")
        threshold = float(plain["opacityThreshold"])
        if not 0.0 <= threshold <= 1.0:
            self.p.warn(sprim, f"{threshold:g} is outside [0, 1]", "inputs:opacityThreshold")
        nrm = values["normal"].texture
        if nrm is not None and nrm.pixel_format == "uint8" and not unit_normal_map(nrm):
            self.p.warn(sprim, "an 8-bit normal map needs sourceColorSpace raw and a scale and bias that map "
                        "[0, 1] onto [-1, 1] in x, y and z (scale +-2, bias -scale / 2: (2,2,2,1) and (-1,-1,-1,0), "
                        "or with green flipped (2,-2,2,1) and (-1,1,-1,0)); it has "
                        f"{nrm.color_space}, scale {nrm.scale}, bias {nrm.bias}", "inputs:normal")
        return Material(
            path=str(mat.GetPath()), shader=str(shader.GetPath()),
            diffuse_color=values["diffuseColor"], emissive_color=values["emissiveColor"],
            opacity=values["opacity"], opacity_threshold=threshold, opacity_mode=str(plain["opacityMode"]),
            roughness=values["roughness"], metallic=values["metallic"],
            use_specular_workflow=bool(int(plain["useSpecularWorkflow"])), specular_color=values["specularColor"],
            ior=float(plain["ior"]), clearcoat=values["clearcoat"], clearcoat_roughness=values["clearcoatRoughness"],
            normal=values["normal"], displacement=values["displacement"], occlusion=values["occlusion"])

    # ------------------------------------------------------------------ inputs
    def _source(self, shader, name):
        """``(kind, attr)``: ("none", None), ("value", attr) or ("output", attr)."""
        from pxr import UsdShade

        inp = shader.GetInput(name)
        if not inp:
            return "none", None
        attrs = inp.GetValueProducingAttributes()
        if not attrs:
            return "none", None
        if len(attrs) > 1:
            self.p.warn(shader.GetPrim(), f"{len(attrs)} connected sources; the first is used", f"inputs:{name}")
        attr = attrs[0]
        _, kind = UsdShade.Utils.GetBaseNameAndType(attr.GetName())
        return ("output", attr) if kind == UsdShade.AttributeType.Output else ("value", attr)

    def _plain(self, shader, name):
        kind, attr = self._source(shader, name)
        fallback = PREVIEW_SURFACE_FALLBACKS[name]
        if kind == "output":
            self.p.warn(shader.GetPrim(), f"connected to {attr.GetPrim().GetPath()}; only a value is supported "
                        "here, the fallback is used", f"inputs:{name}")
            return fallback
        if kind == "none":
            return fallback
        value = attr.Get(self.time)
        if value is None:
            return fallback
        if isinstance(fallback, float):
            v = as_numbers(value, 1)
            if v is None or not math.isfinite(v[0]):
                self.p.error(shader.GetPrim(), f"inputs:{name}",
                             f"{value!r} is not a number" if v is None else f"{value} is not finite")
                return fallback
        return value

    def _input(self, shader, name) -> MaterialInput:
        from pxr import UsdShade

        fallback = PREVIEW_SURFACE_FALLBACKS[name]
        kind, attr = self._source(shader, name)
        if kind == "none":
            return MaterialInput(fallback)
        if kind == "value":
            value = attr.Get(self.time)
            if value is None:
                return MaterialInput(fallback)
            return MaterialInput(self._constant(shader.GetPrim(), name, value, fallback), authored=True)
        node = UsdShade.Shader(attr.GetPrim())
        sid = node.GetShaderId() if node else None
        output = UsdShade.Utils.GetBaseNameAndType(attr.GetName())[0]
        if sid != "UsdUVTexture":
            self.p.warn(shader.GetPrim(), f"fed by {attr.GetPrim().GetPath()} ({sid or 'not a shader'}), which is not "
                        "supported (only UsdUVTexture); the fallback value is used", f"inputs:{name}")
            return MaterialInput(fallback)
        tex = self._texture(node, output, shader.GetPrim(), name)
        if isinstance(tex, Texture):
            return MaterialInput(fallback, tex, authored=True)
        return MaterialInput(tex if tex is not None else fallback, authored=True)

    def _constant(self, prim, name, value, fallback):
        if isinstance(fallback, tuple):
            v = as_numbers(value, len(fallback))
            if v is None or not all(math.isfinite(x) for x in v):
                self.p.error(prim, f"inputs:{name}", f"{value} is not a finite {len(fallback)}-vector")
                return fallback
            if name.endswith("Color") and min(v) < 0:
                self.p.warn(prim, f"{v} has negative components", f"inputs:{name}")
            return v
        v = as_numbers(value, 1)
        if v is None or not math.isfinite(v[0]):
            self.p.error(prim, f"inputs:{name}", f"{value!r} is not a number" if v is None else f"{value} is not finite")
            return fallback
        return v[0]

    # ------------------------------------------------------------------ textures
    def _texture(self, node, output, surface_prim, input_name):
        """A Texture, or (missing_textures="warn") the value the UsdUVTexture's fallback
        gives for ``output``, or None after an error."""
        nprim = node.GetPrim()
        where = f"inputs:{input_name}"
        if output not in ("r", "g", "b", "a", "rgb"):
            self.p.warn(nprim, f"output {output!r} is not a UsdUVTexture output (r g b a rgb); the fallback is used",
                        f"outputs:{output}")
            return None
        scale = self._vec4(node, "scale", (1.0, 1.0, 1.0, 1.0))
        bias = self._vec4(node, "bias", (0.0, 0.0, 0.0, 0.0))
        fallback = self._vec4(node, "fallback", (0.0, 0.0, 0.0, 1.0))
        kind, attr = self._source(node, "file")
        if kind != "value":
            self.p.warn(nprim, "no texture file; the UsdUVTexture fallback is used", "inputs:file")
            return _channel(fallback, output)
        authored, resolved, expected = asset_path(attr, self.time)
        if not authored:
            self.p.warn(nprim, "empty texture file; the UsdUVTexture fallback is used", "inputs:file")
            return _channel(fallback, output)
        tiles: tuple[str, ...] = ()
        if "<UDIM>" in authored:
            pattern = expected or authored
            head, _, tail = pattern.partition("<UDIM>")
            tiles = tuple(sorted(t for t in glob.glob(glob.escape(head) + "[0-9]" * 4 + glob.escape(tail))
                                 if 1001 <= int(t[len(head):len(head) + 4]) <= 1100))
            if not tiles:
                return self._missing(nprim, surface_prim, where, f"@{authored}@: no UDIM tiles match {pattern}",
                                     fallback, output)
            resolved, check = pattern, tiles
        else:
            if not resolved:
                return self._missing(nprim, surface_prim, where,
                                     f"@{authored}@ cannot be resolved (no file at {expected})", fallback, output)
            check = (resolved,)
        header = None
        for f in check:
            header = self._read_header(f)
            if isinstance(header, str):
                return self._missing(nprim, surface_prim, where, f"{f}: {header}", fallback, output)
        width, height, channels, fmt, wrapmodes = header
        source_cs = str(self._value(node, "sourceColorSpace", "auto"))
        if source_cs not in ("auto", "sRGB", "raw"):
            self.p.warn(nprim, f"{source_cs!r} is not auto, sRGB or raw; read as auto", "inputs:sourceColorSpace")
            source_cs = "auto"
        if source_cs == "auto":
            cs = "sRGB" if fmt == "uint8" and channels in (3, 4) else "raw"
        else:
            cs = source_cs
        if output in ("g", "b") and channels < 3:
            self.p.warn(nprim, f"output {output!r} of a {channels}-channel image", f"outputs:{output}")
        wraps = []
        for axis, meta in (("wrapS", wrapmodes[0]), ("wrapT", wrapmodes[1])):
            w = str(self._value(node, axis, "useMetadata"))
            if w not in _WRAPS:
                self.p.warn(nprim, f"{w!r} is not a wrap mode ({', '.join(_WRAPS)}); black is used", f"inputs:{axis}")
                w = "black"
            if w == "useMetadata":
                w = _OIIO_WRAP.get(meta, "black")
            wraps.append(w)
        uv, xform = self._st(node)
        return Texture(file=resolved, asset=authored, color_space=cs, source_color_space=source_cs, output=output,
                       uv_primvar=uv, uv_transform=xform, scale=scale, bias=bias, fallback=fallback,
                       wrap_s=wraps[0], wrap_t=wraps[1], shader=str(nprim.GetPath()), width=width, height=height,
                       channels=channels, pixel_format=fmt, udim_tiles=tiles)

    def _missing(self, nprim, surface_prim, where, what, fallback, output):
        if self.missing == "error":
            self.p.error(nprim, "inputs:file", f"{what} (feeds {surface_prim.GetPath()}.{where})")
            return None
        self.p.warn(nprim, f"{what}; the UsdUVTexture fallback is used for {surface_prim.GetPath()}.{where}",
                    "inputs:file")
        return _channel(fallback, output)

    def _read_header(self, path):
        if path in self._header:
            return self._header[path]
        try:
            import OpenImageIO as oiio
        except ImportError as exc:  # pragma: no cover - a dependency of rbvk
            return f"OpenImageIO is not available ({exc})"
        inp = oiio.ImageInput.open(path)
        if inp is None:
            result = f"not a readable image ({' '.join(oiio.geterror().split()) or 'unknown format'})"
        else:
            spec = inp.spec()
            modes = spec.get_string_attribute("wrapmodes", "")
            parts = (modes.split(",") + ["", ""])[:2] if modes else ["", ""]
            result = (spec.width, spec.height, spec.nchannels, str(spec.format), tuple(parts))
            inp.close()
        self._header[path] = result
        return result

    def _value(self, node, name, fallback):
        kind, attr = self._source(node, name)
        if kind == "output":
            self.p.warn(node.GetPrim(), f"connected to {attr.GetPrim().GetPath()}; only a value is supported, "
                        f"{fallback!r} is used", f"inputs:{name}")
            return fallback
        if kind == "none":
            return fallback
        v = attr.Get(self.time)
        return fallback if v is None else v

    def _vec4(self, node, name, fallback):
        v = self._value(node, name, fallback)
        try:
            t = tuple(float(x) for x in v)
        except TypeError:
            t = ()
        if len(t) != 4 or not all(math.isfinite(x) for x in t):
            self.p.error(node.GetPrim(), f"inputs:{name}", f"{v} is not a finite float4")
            return fallback
        return t

    def _st(self, node):
        """(primvar name, UVTransform or None) of a UsdUVTexture's ``st``."""
        from pxr import UsdShade

        nprim = node.GetPrim()
        kind, attr = self._source(node, "st")
        if kind == "none":
            self.p.warn(nprim, "st is not connected; the 'st' primvar is assumed", "inputs:st")
            return "st", None
        if kind == "value":
            self.p.warn(nprim, f"st is a constant {attr.Get(self.time)}; the 'st' primvar is assumed instead",
                        "inputs:st")
            return "st", None
        src = UsdShade.Shader(attr.GetPrim())
        sid = src.GetShaderId() if src else None
        xform = None
        if sid == "UsdTransform2d":
            scale = tuple(float(x) for x in self._value(src, "scale", (1.0, 1.0)))
            rot = float(self._value(src, "rotation", 0.0))
            trans = tuple(float(x) for x in self._value(src, "translation", (0.0, 0.0)))
            xform = UVTransform(scale, rot, trans, str(src.GetPath()))
            kind, attr = self._source(src, "in")
            if kind != "output":
                self.p.warn(src.GetPrim(), "in is not connected to a primvar reader; the 'st' primvar is assumed",
                            "inputs:in")
                return "st", xform
            src = UsdShade.Shader(attr.GetPrim())
            sid = src.GetShaderId() if src else None
        if sid != "UsdPrimvarReader_float2":
            self.p.warn(nprim, f"st comes from {attr.GetPrim().GetPath()} ({sid or 'not a shader'}), not a "
                        "UsdPrimvarReader_float2; the 'st' primvar is assumed", "inputs:st")
            return "st", xform
        name = str(self._value(src, "varname", "") or "")
        if not name:
            self.p.warn(src.GetPrim(), "varname is empty; 'st' is assumed", "inputs:varname")
            name = "st"
        return name, xform


def _channel(fallback, output):
    """The value a UsdUVTexture output gives for a constant RGBA."""
    if output == "rgb":
        return tuple(fallback[:3])
    return float(fallback["rgba".index(output)])


def unit_normal_map(texture) -> bool:
    """Whether an 8-bit normal map's UsdUVTexture decodes to unit vectors as the spec asks:
    raw colour space, and per x, y, z channel a scale of +-2 with bias -scale / 2 (a sign
    flips that axis: usd-wg's assets flip green with (2, -2, 2, 2) and (-1, 1, -1, -1))."""
    scale, bias = (np.asarray(v, float)[:3] for v in (texture.scale, texture.bias))
    return texture.color_space == "raw" and bool(np.all(np.abs(scale) == 2.0) and np.all(bias == -scale / 2))
