"""The bake layer's light-map material and its binding modes (usd_io.bake_layer,
usd_io.lightmap_binding), written from a hand-made source stage: no bake needed."""
from __future__ import annotations

import numpy as np
import pytest


def _look(name: str, rgb: str) -> str:
    path = f"/World/Looks/{name}"
    return (f'        def Material "{name}" {{\n'
            f'            token outputs:surface.connect = <{path}/surface.outputs:surface>\n'
            f'            def Shader "surface" {{\n'
            f'                uniform token info:id = "UsdPreviewSurface"\n'
            f'                color3f inputs:diffuseColor = ({rgb})\n'
            f'                token outputs:surface\n'
            f'            }}\n'
            f'        }}')


SOURCE_TEMPLATE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
    def Mesh "floor" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 2, 3, 3, 2, 4, 5]
        point3f[] points = [(-2, 0, -2), (-2, 0, 0), (2, 0, 0), (2, 0, -2), (2, 0, 2), (-2, 0, 2)]
        uniform token subdivisionScheme = "none"
        rel material:binding = </World/Looks/grey>
        uniform token subsetFamily:materialBind:familyType = "nonOverlapping"
        def GeomSubset "front" (prepend apiSchemas = ["MaterialBindingAPI"])
        {
            uniform token elementType = "face"
            uniform token familyName = "materialBind"
            int[] indices = [1]
            rel material:binding = </World/Looks/red>
        }
    }
    def Mesh "box" (prepend apiSchemas = ["MaterialBindingAPI"])
    {
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 2]
        point3f[] points = [(0, 1, 0), (1, 1, 0), (0, 2, 0)]
        uniform token subdivisionScheme = "none"
        rel material:binding:full = </World/Looks/red>
    }
    def Scope "Looks"
    {
{looks}
    }
}

def Mesh "Ground"
{
    int[] faceVertexCounts = [3]
    int[] faceVertexIndices = [0, 1, 2]
    point3f[] points = [(0, -1, 0), (1, -1, 0), (0, -1, 1)]
    uniform token subdivisionScheme = "none"
}
"""
SOURCE = SOURCE_TEMPLATE.replace("{looks}", _look("grey", "0.5, 0.5, 0.5") + "\n" + _look("red", "0.8, 0.1, 0.1"))

MESHES = {"/World/floor": 8, "/World/box": 3, "/Ground": 3}
ORIGINAL = {"/World/floor": "/World/Looks/grey", "/World/floor/front": "/World/Looks/red",
            "/World/box": "/World/Looks/red", "/Ground": None}
PURPOSES = ("allPurpose", "full", "preview")


def _write(tmp_path, bind):
    from rbvk.usd_io.bake_layer import BakedMesh, write_bake_layer

    tmp_path.mkdir(parents=True, exist_ok=True)
    src = tmp_path / "scene.usda"
    src.write_text(SOURCE)
    out = tmp_path / "out" / "scene.baked.usda"
    meshes = [BakedMesh(path, np.zeros((n, 2), np.float32)) for path, n in MESHES.items()]
    write_bake_layer(src, out, meshes, "textures/scene.irradiance.exr", "textures/scene.lit.exr", {}, bind=bind)
    return out


def _bound(stage, path, purpose):
    from pxr import UsdShade

    material, _ = UsdShade.MaterialBindingAPI(stage.GetPrimAtPath(path)).ComputeBoundMaterial(purpose)
    return str(material.GetPath()) if material else None


LIGHTMAP = "/World/rbvk_looks/lightmap"


def test_variant_baked_binds_the_light_map_for_every_purpose_and_live_restores_the_originals(tmp_path):
    from pxr import Usd

    stage = Usd.Stage.Open(str(_write(tmp_path, "variant")))
    for root in ("/World", "/Ground"):
        vset = stage.GetPrimAtPath(root).GetVariantSets().GetVariantSet("lighting")
        assert vset.GetVariantNames() == ["baked", "live"] and vset.GetVariantSelection() == "baked"
    # the subset's own per-face binding and box's full-purpose one are overridden too
    for path in ORIGINAL:
        assert [_bound(stage, path, p) for p in PURPOSES] == [LIGHTMAP] * 3, path
    for root in ("/World", "/Ground"):
        stage.GetPrimAtPath(root).GetVariantSets().SetSelection("lighting", "live")
    for path, original in ORIGINAL.items():
        assert _bound(stage, path, "full") == original, path
    assert _bound(stage, "/World/floor/front", "preview") == "/World/Looks/red"


def test_full_binds_every_purpose_without_a_variant_and_preview_only_the_preview_purpose(tmp_path):
    from pxr import Usd

    stage = Usd.Stage.Open(str(_write(tmp_path / "full", "full")))
    assert not stage.GetPrimAtPath("/World").GetVariantSets().HasVariantSet("lighting")
    for path in ORIGINAL:
        assert [_bound(stage, path, p) for p in PURPOSES] == [LIGHTMAP] * 3, path
    stage = Usd.Stage.Open(str(_write(tmp_path / "preview", "preview")))
    for path in MESHES:
        assert _bound(stage, path, "preview") == LIGHTMAP
        assert _bound(stage, path, "full") == ORIGINAL[path]


@pytest.mark.parametrize("bind", ["variant", "full"])
def test_rbvk_reads_the_production_materials_through_the_bake(tmp_path, bind):
    """usd_io.materials (what rbvk render and a bake read) skips the emit-only light-map
    material: the original diffuse colours, per subset too; unbound stays the default."""
    from rbvk.usd_io.materials import load_materials

    out = _write(tmp_path, bind)
    materials = load_materials(str(out), list(MESHES))
    expected = {"/World/floor": 0.5, "/World/floor/front": 0.8, "/World/box": 0.8, "/Ground": 0.18}
    for path, red in expected.items():
        assert materials[path].diffuse_color.value[0] == pytest.approx(red), path
        assert not np.any(materials[path].emissive_color.value), path


def test_layer_is_overs_on_the_input_and_the_material_is_a_pure_emitter(tmp_path):
    from pxr import Sdf, Usd, UsdShade, UsdValidation

    out = _write(tmp_path, "variant")
    layer = Sdf.Layer.FindOrOpen(str(out))
    for path in ("/World", "/World/floor", "/World/floor/front", "/World/box", "/Ground"):
        assert layer.GetPrimAtPath(path).specifier == Sdf.SpecifierOver, path
    assert layer.GetPrimAtPath("/World/rbvk_looks").specifier == Sdf.SpecifierDef
    stage = Usd.Stage.Open(str(out))
    surface = UsdShade.Shader(stage.GetPrimAtPath(LIGHTMAP + "/surface"))
    # metalness workflow, metallic 1, albedo black: F0 = F90 = albedo = 0 and no diffuse
    assert surface.GetInput("useSpecularWorkflow").Get() == 0
    assert surface.GetInput("metallic").Get() == 1.0
    assert tuple(surface.GetInput("diffuseColor").Get()) == (0, 0, 0)
    source = surface.GetInput("emissiveColor").GetConnectedSources()[0][0]
    texture = UsdShade.Shader(source.source.GetPrim())
    assert texture.GetInput("file").Get().path == "./textures/scene.lit.exr"
    errors = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)
    assert not [e for e in errors if e.GetName() != "UnresolvableDependency"], [e.GetMessage() for e in errors]
