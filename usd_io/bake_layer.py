"""Write a bake back into USD as a new layer that sublayers the untouched input.

The layer holds only overs (after shared/docs/usd-conventions.md section 4.2):
`primvars:st1` (face-varying light-map UVs) and `rbvk:lightmap:*` asset attributes on
each baked mesh, plus one light-map material per lit texture whose UsdPreviewSurface
only emits the baked "lit albedo" texture through st1, bound as `bind` says
(usd_io.lightmap_binding: a `lighting` variant set, every purpose, or the `preview`
purpose only). Prims the input has are `over`s; only the looks scope is new. Stage
metadata is copied (only the root layer's metadata counts), provenance goes to
`customLayerData`, and the file is written to a temporary name and renamed.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rbvk.bake.staging import place  # the bake's outputs switch together (rbvk.bake.staging)


@dataclass
class BakedMesh:
    prim_path: str
    st1: np.ndarray  # (face-vertex count, 2) light-map UVs in USD st convention (0,0 lower-left)
    # Its own textures (a sector of a vast scene), relative to the layer's folder; empty:
    # the layer's shared ones.
    irradiance: str = ""
    lit: str = ""
    sh: dict[str, str] | None = None
    sh_order: int | None = None  # SH order of this mesh's light maps (None: every map in sh_textures)
    point_instanced: bool = False  # a PointInstancer's prototype: st1 is scaled and offset per instance


def write_bake_layer(source: Path, output: Path, meshes: list[BakedMesh], irradiance_texture: str,
                     lit_texture: str, custom: dict, sh_textures: dict[str, str] | None = None,
                     instancers: dict[str, np.ndarray] | None = None, bind: str = "variant",
                     probes=None) -> None:
    """`irradiance_texture`, `lit_texture` and the `sh_textures` ({coefficient name:
    path}, in coefficient order) are paths relative to `output`'s folder; a mesh names the
    first (sh_order + 1)^2 of them (`rbvk:lightmap:sh:NAME`) and its `rbvk:lightmap:shOrder`.
    `instancers` {PointInstancer path: (instances, 4)}: each instance's light-map st =
    prototype st1 * (sx, sy) + (ox, oy), written as the per-instance primvar
    `primvars:rbvk:lightmapScaleOffset`; with `bind` other than "preview" the
    prototypes (`point_instanced` meshes) keep their own material (one material cannot
    apply each instance's scale and offset). `probes` (rbvk.bake.light_probes.LightProbes):
    the Points prim of `write_light_probes`."""
    from pxr import Sdf, Usd, UsdGeom, Vt

    from .lightmap_binding import bind_lightmaps, lightmap_material

    source, output = Path(source).resolve(), Path(output).resolve()
    src = Usd.Stage.Open(str(source))
    layer = Sdf.Layer.CreateAnonymous("rbvk_bake.usda")
    # Overs need no composition: the sublayer is added once they are authored (an
    # anonymous layer cannot resolve a relative sublayer path).
    stage = Usd.Stage.Open(layer)
    stage.SetEditTarget(Usd.EditTarget(layer))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.GetStageUpAxis(src))
    UsdGeom.SetStageMetersPerUnit(stage, UsdGeom.GetStageMetersPerUnit(src))
    root = src.GetRootLayer()
    if root.HasDefaultPrim():
        layer.defaultPrim = root.defaultPrim
    for key in ("startTimeCode", "endTimeCode", "timeCodesPerSecond", "framesPerSecond"):
        if getattr(root, "Has" + key[0].upper() + key[1:])():
            setattr(layer, key, getattr(root, key))

    looks = "/" + (root.defaultPrim if root.HasDefaultPrim() else "rbvk") + "/rbvk_looks"
    materials = {}  # one light-map material per lit texture

    def lightmap(lit: str):
        if lit not in materials:
            name = "lightmap" + (f"_{len(materials)}" if materials else "")
            materials[lit] = lightmap_material(stage, f"{looks}/{name}", "./" + lit)
        return materials[lit]

    for root_path in instance_roots(src, [m.prim_path for m in meshes]):
        # Each instance needs its own light-map UVs, but overs under an instance are
        # ignored by composition: the bake layer makes those instances real prims.
        stage.OverridePrim(root_path).SetInstanceable(False)
    assignments = {}
    for mesh in meshes:
        irradiance = mesh.irradiance or irradiance_texture
        if bind == "preview" or not mesh.point_instanced:
            assignments[mesh.prim_path] = lightmap(mesh.lit or lit_texture)
        prim = stage.OverridePrim(mesh.prim_path)
        primvar = UsdGeom.PrimvarsAPI(prim).CreatePrimvar("st1", Sdf.ValueTypeNames.TexCoord2fArray,
                                                          UsdGeom.Tokens.faceVarying)
        primvar.Set(Vt.Vec2fArray.FromNumpy(np.ascontiguousarray(mesh.st1, dtype=np.float32)))
        prim.CreateAttribute("rbvk:lightmap:file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("./" + irradiance))
        prim.CreateAttribute("rbvk:lightmap:uvSet", Sdf.ValueTypeNames.Token).Set("st1")
        prim.CreateAttribute("rbvk:lightmap:quantity", Sdf.ValueTypeNames.Token).Set("irradiance")
        sh_maps = list((mesh.sh if mesh.sh is not None else sh_textures or {}).items())
        if mesh.sh_order is not None:
            sh_maps = sh_maps[:(mesh.sh_order + 1) ** 2] if mesh.sh_order > 0 else []
        for name, texture in sh_maps:
            prim.CreateAttribute(f"rbvk:lightmap:sh:{name}", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath("./" + texture))
        if sh_maps:
            prim.CreateAttribute("rbvk:lightmap:shOrder", Sdf.ValueTypeNames.Int).Set(int(np.sqrt(len(sh_maps))) - 1)
    for path, scale_offset in (instancers or {}).items():
        primvar = UsdGeom.PrimvarsAPI(stage.OverridePrim(path)).CreatePrimvar(
            "rbvk:lightmapScaleOffset", Sdf.ValueTypeNames.Float4Array, UsdGeom.Tokens.vertex)  # per instance
        primvar.Set(Vt.Vec4fArray.FromNumpy(np.ascontiguousarray(scale_offset, dtype=np.float32)))
    bind_lightmaps(stage, src, bind, assignments)
    if probes is not None:
        write_light_probes(stage, probes, float(UsdGeom.GetStageMetersPerUnit(src)))
    layer.customLayerData = {"rbvk:bake": {**custom, "binding": bind}}
    del stage
    _over_existing(layer, src)
    layer.subLayerPaths.append(sublayer_path(source, output))

    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.stem}.tmp{os.getpid()}{output.suffix}")
    if not layer.Export(str(tmp)):
        raise OSError(f"cannot write {tmp}")
    place(tmp, output)


#: Where the light probes go: a root prim, so that no transform of the stage's applies to
#: their world positions (and SH in world axes).
LIGHT_PROBES_PRIM = "/rbvk_light_probes"
PROBE_NORMALISATION = ("c_lm = integral over the whole sphere of the incident radiance L(w) Y_lm(w) dw; irradiance "
                       "at unit normal n: E(n) = sum_lm A_l c_lm Y_lm(n), A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4")


def write_light_probes(stage, probes, meters_per_unit: float) -> None:
    """The light probes as a UsdGeom.Points prim at LIGHT_PROBES_PRIM (README: "Light
    probes"): `points` in stage units, per point the primvar `rbvk:probe:sh` (color3f,
    vertex, elementSize 9: SH L2 of incident radiance, Sloan order, world axes) and
    `rbvk:probe:gridIndex`, and the grid and the estimate as attributes."""
    from pxr import Gf, Sdf, UsdGeom, Vt

    from rbvk.bake.sh_maps import SH_BASIS, SH_NAMES

    points = UsdGeom.Points.Define(stage, LIGHT_PROBES_PRIM)
    scale = 1.0 / meters_per_unit
    points.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(probes.positions * scale, np.float32)))
    points.CreateWidthsAttr(Vt.FloatArray([0.1 * probes.spacing * scale] * len(probes.positions)))
    api = UsdGeom.PrimvarsAPI(points.GetPrim())
    sh = api.CreatePrimvar("rbvk:probe:sh", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex, 9)
    sh.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(probes.sh.reshape(-1, 3), np.float32)))
    index = api.CreatePrimvar("rbvk:probe:gridIndex", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex)
    index.Set(Vt.IntArray([int(i) for i in probes.index]))
    prim = points.GetPrim()
    for name, kind, value in (
            ("rbvk:probe:quantity", Sdf.ValueTypeNames.Token, "incidentRadianceSH"),
            ("rbvk:probe:shBasis", Sdf.ValueTypeNames.String, SH_BASIS),
            ("rbvk:probe:shCoefficients", Sdf.ValueTypeNames.String, " ".join(SH_NAMES)),
            ("rbvk:probe:shNormalisation", Sdf.ValueTypeNames.String, PROBE_NORMALISATION),
            ("rbvk:probe:units", Sdf.ValueTypeNames.String, "W m^-2 (UsdLux radiance integrated over steradians)"),
            ("rbvk:probe:gridOrigin", Sdf.ValueTypeNames.Float3, Gf.Vec3f(*(np.asarray(probes.origin) * scale))),
            ("rbvk:probe:gridSpacing", Sdf.ValueTypeNames.Float, float(probes.spacing * scale)),
            ("rbvk:probe:gridDims", Sdf.ValueTypeNames.Int3, Gf.Vec3i(*(int(n) for n in probes.dims))),
            ("rbvk:probe:dropped", Sdf.ValueTypeNames.Int, int(probes.dropped)),
            ("rbvk:probe:estimatedRelativeRmsError", Sdf.ValueTypeNames.Float, float(probes.error)),
            ("rbvk:probe:directions", Sdf.ValueTypeNames.Int, int(probes.directions))):
        prim.CreateAttribute(name, kind, variability=Sdf.VariabilityUniform).Set(value)


def sublayer_path(source: Path, output: Path) -> str:
    """The input as the layer at `output` sublayers it: relative to the layer's folder."""
    return os.path.relpath(Path(source).resolve(), Path(output).resolve().parent)


def instance_roots(stage, prim_paths) -> list[str]:
    """The instanceable prims above any of `prim_paths` (instance proxies), outermost first."""
    roots = set()
    for path in prim_paths:
        prim = stage.GetPrimAtPath(path)
        if not prim or not prim.IsInstanceProxy():
            continue
        prim = prim.GetParent()
        while prim and not prim.IsPseudoRoot():
            if prim.IsInstance():
                roots.add(str(prim.GetPath()))
            prim = prim.GetParent()
    return sorted(roots, key=lambda p: (p.count("/"), p))


def _over_existing(layer, src) -> None:
    """Make every prim spec the input also has an `over`: authoring a new prim below one
    (the looks scope under the default prim) defines its ancestors, as the input is not
    composed in while the layer is written, and a `def` there would claim to define them."""
    from pxr import Sdf

    def visit(path):
        if path.IsPrimPath() and src.GetPrimAtPath(path):
            layer.GetPrimAtPath(path).specifier = Sdf.SpecifierOver

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)


def has_bake(path) -> bool:
    """Whether the stage's layer stack holds a bake layer written by `write_bake_layer`
    (its customLayerData carries `rbvk:bake`): the bake itself, or a layer over it (what
    a user adds after the bake, objects the bake's light probes light)."""
    from .common import open_stage

    stage, _ = open_stage(path)
    return any("rbvk:bake" in dict(layer.customLayerData) for layer in stage.GetLayerStack(includeSessionLayers=False))
