"""Write a bake back into USD as a new layer that sublayers the untouched input.

The layer holds only overs (after shared/docs/usd-conventions.md section 4.2):
`primvars:st1` (face-varying light-map UVs) and `rbvk:lightmap:*` asset attributes on
each baked mesh, plus one preview material (`material:binding:preview`) whose
UsdPreviewSurface emits the baked "lit albedo" texture through st1, so usdview/Storm
shows the bake while production bindings stay as they were. Stage metadata is copied
(only the root layer's metadata counts), provenance goes to `customLayerData`, and the
file is written to a temporary name and renamed.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np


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


def write_bake_layer(source: Path, output: Path, meshes: list[BakedMesh], irradiance_texture: str,
                     lit_texture: str, custom: dict, sh_textures: dict[str, str] | None = None,
                     instancers: dict[str, np.ndarray] | None = None) -> None:
    """`irradiance_texture`, `lit_texture` and the `sh_textures` ({coefficient name:
    path}, in coefficient order) are paths relative to `output`'s folder; a mesh names the
    first (sh_order + 1)^2 of them (`rbvk:lightmap:sh:NAME`) and its `rbvk:lightmap:shOrder`.
    `instancers` {PointInstancer path: (instances, 4)}: each instance's light-map st =
    prototype st1 * (sx, sy) + (ox, oy), written as the per-instance primvar
    `primvars:rbvk:lightmapScaleOffset`."""
    from pxr import Sdf, Usd, UsdGeom, UsdShade, Vt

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
    materials = {}  # one preview material per lit texture

    def preview(lit: str):
        if lit not in materials:
            name = "lightmap_preview" + (f"_{len(materials)}" if materials else "")
            materials[lit] = _preview_material(stage, f"{looks}/{name}", "./" + lit)
        return materials[lit]

    for root_path in instance_roots(src, [m.prim_path for m in meshes]):
        # Each instance needs its own light-map UVs, but overs under an instance are
        # ignored by composition: the bake layer makes those instances real prims.
        stage.OverridePrim(root_path).SetInstanceable(False)
    for mesh in meshes:
        irradiance = mesh.irradiance or irradiance_texture
        material = preview(mesh.lit or lit_texture)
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
        binding = UsdShade.MaterialBindingAPI.Apply(prim)
        binding.Bind(material, UsdShade.Tokens.weakerThanDescendants, UsdShade.Tokens.preview)
    for path, scale_offset in (instancers or {}).items():
        primvar = UsdGeom.PrimvarsAPI(stage.OverridePrim(path)).CreatePrimvar(
            "rbvk:lightmapScaleOffset", Sdf.ValueTypeNames.Float4Array, UsdGeom.Tokens.vertex)  # per instance
        primvar.Set(Vt.Vec4fArray.FromNumpy(np.ascontiguousarray(scale_offset, dtype=np.float32)))
    layer.customLayerData = {"rbvk:bake": custom}
    del stage
    layer.subLayerPaths.append(os.path.relpath(source, output.parent))

    output.parent.mkdir(parents=True, exist_ok=True)
    tmp = output.with_name(f".{output.stem}.tmp{os.getpid()}{output.suffix}")
    if not layer.Export(str(tmp)):
        raise OSError(f"cannot write {tmp}")
    os.replace(tmp, output)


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


def _preview_material(stage, path: str, texture: str):
    from pxr import Sdf, UsdShade

    material = UsdShade.Material.Define(stage, path)
    surface = UsdShade.Shader.Define(stage, path + "/surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((0.0, 0.0, 0.0))
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(1)
    surface.CreateInput("specularColor", Sdf.ValueTypeNames.Color3f).Set((0.0, 0.0, 0.0))
    reader = UsdShade.Shader.Define(stage, path + "/st1")
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("st1")
    tex = UsdShade.Shader.Define(stage, path + "/lit")
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(texture))
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("raw")
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(reader.ConnectableAPI(), "result")
    tex.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
    surface.CreateInput("emissiveColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(tex.ConnectableAPI(), "rgb")
    material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
    return material


def has_bake(path) -> bool:
    """Whether the stage's root layer is a bake layer written by `write_bake_layer`
    (its customLayerData carries `rbvk:bake`)."""
    from .common import open_stage

    stage, _ = open_stage(path)
    return "rbvk:bake" in dict(stage.GetRootLayer().customLayerData)
