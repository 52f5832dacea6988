"""The bake layer's light-map material and how it is bound (`rbvk bake --bind`).

The material is a pure emitter under the UsdPreviewSurface spec: its `emissiveColor`
reads the baked "lit" texture (albedo x irradiance / pi + emission) through st1, and
nothing reflects. The metalness workflow with `metallic` 1 and `diffuseColor` black is
the exact way to say so: "If metallic is 1, then both F0 (reflectivity at 0 degree
incidence) and edge F90 reflectivity will simply be the Albedo", so both are 0 and the
diffuse lobe, albedo x (1 - metallic), is 0 too. The specular workflow cannot: with
`specularColor` black "Edge color is assumed white", so grazing views would still reflect.

Binding modes:

* `preview`: `material:binding:preview` on each mesh; renderers that resolve `full`
  (Blender's import, hdPrman, Karma) keep the production look;
* `full`: the light-map material for every purpose (all-purpose, `full`, `preview`);
* `variant`: the same bindings inside the `baked` variant of a variant set `lighting`
  (`baked` selected; `live` authors nothing) on each root prim above baked meshes.

`full` and `variant` bind through collections on the root prims with
`bindMaterialAs = strongerThanDescendants`: a variant's opinion is weaker than the
sublayered input's own `material:binding` on the mesh (LIVRPS: local before variants),
but a stronger-than-descendants binding on an ancestor wins over any binding below it,
GeomSubsets' per-face bindings included (the collection expands to descendants).

rbvk's own readers (usd_io.materials) must still see the production material: each
rebound mesh and subset records it in `rbvk:lightmap:originalMaterial`, and the
light-map material is marked with customData `rbvk:role = "lightmap"`.
"""
from __future__ import annotations

BIND_MODES = ("variant", "full", "preview")
VARIANT_SET, BAKED, LIVE = "lighting", "baked", "live"
ROLE_KEY, ROLE = "rbvk:role", "lightmap"
ORIGINAL = "rbvk:lightmap:originalMaterial"


def lightmap_material(stage, path: str, texture: str):
    """A Material at `path` whose surface only emits `texture` (looked up through st1)."""
    from pxr import Sdf, UsdShade

    material = UsdShade.Material.Define(stage, path)
    material.GetPrim().SetCustomDataByKey(ROLE_KEY, ROLE)
    surface = UsdShade.Shader.Define(stage, path + "/surface")
    surface.CreateIdAttr("UsdPreviewSurface")
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((0.0, 0.0, 0.0))
    surface.CreateInput("useSpecularWorkflow", Sdf.ValueTypeNames.Int).Set(0)
    surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(1.0)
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


def is_lightmap_material(material) -> bool:
    return bool(material) and material.GetPrim().GetCustomDataByKey(ROLE_KEY) == ROLE


def bind_lightmaps(stage, src, mode: str, assignments: dict[str, object]) -> None:
    """Bind each mesh of `assignments` {mesh path: light-map Material} on the bake
    layer's `stage` as `mode` says; `src` is the composed input (for the originals)."""
    from pxr import UsdShade

    if mode not in BIND_MODES:
        raise ValueError(f"bind mode {mode!r}: expected one of {BIND_MODES}")
    if mode == "preview":
        for path, material in assignments.items():
            UsdShade.MaterialBindingAPI.Apply(stage.OverridePrim(path)).Bind(
                material, UsdShade.Tokens.weakerThanDescendants, UsdShade.Tokens.preview)
        return
    for path in assignments:
        _record_original(stage, src, path)
    by_root: dict[str, dict[str, list[str]]] = {}  # root prim -> material path -> meshes
    for path, material in assignments.items():
        root = "/" + path.strip("/").split("/")[0]
        by_root.setdefault(root, {}).setdefault(str(material.GetPath()), []).append(path)
    for root, groups in sorted(by_root.items()):
        prim = stage.OverridePrim(root)
        if mode == "full":
            _bind_collections(prim, groups)
            continue
        variants = prim.GetVariantSets().AddVariantSet(VARIANT_SET)
        variants.AddVariant(BAKED)
        variants.AddVariant(LIVE)  # authors nothing: the input's own bindings show through
        variants.SetVariantSelection(BAKED)
        with variants.GetVariantEditContext():
            _bind_collections(prim, groups)


def _bind_collections(prim, groups: dict[str, list[str]]) -> None:
    """One collection per light-map material on `prim`, bound for every purpose."""
    from pxr import Usd, UsdShade

    api = UsdShade.MaterialBindingAPI.Apply(prim)
    for k, (material_path, meshes) in enumerate(sorted(groups.items())):
        name = "rbvkLightmap" + (f"_{k}" if k else "")
        collection = Usd.CollectionAPI.Apply(prim, name)
        includes = collection.CreateIncludesRel()
        for mesh in sorted(meshes):
            includes.AddTarget(mesh)
        material = UsdShade.Material(prim.GetStage().GetPrimAtPath(material_path))
        for purpose in (UsdShade.Tokens.allPurpose, UsdShade.Tokens.full, UsdShade.Tokens.preview):
            api.Bind(collection, material, name, UsdShade.Tokens.strongerThanDescendants, purpose)


def _record_original(stage, src, path: str) -> None:
    """`rbvk:lightmap:originalMaterial` on the mesh and its materialBind subsets: the
    material the input binds for the `full` purpose (no target: unbound)."""
    from pxr import UsdShade

    prim = src.GetPrimAtPath(path)
    prims = [prim] + [s.GetPrim() for s in UsdShade.MaterialBindingAPI(prim).GetMaterialBindSubsets()]
    for p in prims:
        material, _ = UsdShade.MaterialBindingAPI(p).ComputeBoundMaterial(UsdShade.Tokens.full)
        rel = stage.OverridePrim(p.GetPath()).CreateRelationship(ORIGINAL, custom=True)
        rel.SetTargets([material.GetPath()] if material else [])


def original_material(prim):
    """The production Material recorded for `prim` by a `full` or `variant` bake (None:
    unbound in the input, or nothing recorded)."""
    from pxr import UsdShade

    rel = prim.GetRelationship(ORIGINAL)
    targets = rel.GetTargets() if rel else []
    material = UsdShade.Material(prim.GetStage().GetPrimAtPath(targets[0])) if targets else None
    return material if material else None
