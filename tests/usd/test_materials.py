"""usd_io.materials: bound UsdPreviewSurface materials, textures located and checked."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pxr")
oiio = pytest.importorskip("OpenImageIO")

from rbvk.usd_io.common import SceneError
from rbvk.usd_io.materials import DEFAULT_MATERIAL, load_materials

HEADER = '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'
QUAD = """
    point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
"""


def mesh(name: str, material: str | None = None, extra: str = "", purpose: str = "") -> str:
    meta = '(\n    prepend apiSchemas = ["MaterialBindingAPI"]\n)' if material else ""
    rel = f"    rel material:binding{purpose} = <{material}>\n" if material else ""
    return f'def Mesh "{name}" {meta}\n{{\n{QUAD}{rel}{extra}}}\n'


def material(name: str, surface_inputs: str, nodes: str = "", shader_id: str = "UsdPreviewSurface",
             outputs: str = 'token outputs:surface.connect = </Looks/{name}/Surface.outputs:surface>',
             interface: str = "") -> str:
    outputs = outputs.format(name=name)
    return f"""def Material "{name}"
{{
    {outputs}
    {interface}
    def Shader "Surface"
    {{
        uniform token info:id = "{shader_id}"
{surface_inputs}
        token outputs:surface
    }}
{nodes}
}}
"""


def write(tmp_path: Path, meshes: str, looks: str, name: str = "scene.usda") -> Path:
    path = tmp_path / name
    path.write_text(HEADER + meshes + 'def Scope "Looks"\n{\n' + looks + "}\n")
    return path


def image(path: Path, pixels: np.ndarray, fmt: str) -> Path:
    h, w, c = pixels.shape
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, c, "float"))
    buf.set_pixels(oiio.ROI(), np.ascontiguousarray(pixels, dtype=np.float32))
    assert buf.write(str(path), fmt), buf.geterror()
    return path


def uv_texture(name: str, file: str, output: str, extra: str = "", st: str = "Reader") -> str:
    st_line = f"        float2 inputs:st.connect = </Looks/M/{st}.outputs:result>\n" if st else ""
    return f"""    def Shader "{name}"
    {{
        uniform token info:id = "UsdUVTexture"
        asset inputs:file = @{file}@
{st_line}{extra}
        float3 outputs:rgb
        float outputs:r
        float outputs:a
    }}
"""


READER = """    def Shader "Reader"
    {
        uniform token info:id = "UsdPrimvarReader_float2"
        string inputs:varname.connect = </Looks/M.inputs:uvSet>
        float2 outputs:result
    }
"""


# ----------------------------------------------------------------------------- constants
def test_constant_inputs(tmp_path):
    surf = """
        color3f inputs:diffuseColor = (0.2, 0.4, 0.6)
        color3f inputs:emissiveColor = (1, 2, 3)
        float inputs:roughness = 0.3
        float inputs:metallic = 0.1
        float inputs:opacity = 0.5
        float inputs:opacityThreshold = 0.25
        int inputs:useSpecularWorkflow = 1
        color3f inputs:specularColor = (0.04, 0.05, 0.06)
        float inputs:ior = 1.33
"""
    path = write(tmp_path, mesh("A", "/Looks/M"), material("M", surf))
    mats = load_materials(path, ["/A"])
    m = mats["/A"]
    assert m.path == "/Looks/M" and m.shader == "/Looks/M/Surface" and not m.is_default
    np.testing.assert_allclose(m.diffuse_color.value, (0.2, 0.4, 0.6), rtol=1e-6)
    np.testing.assert_allclose(m.emissive_color.value, (1, 2, 3))
    assert m.roughness.value == pytest.approx(0.3) and m.metallic.value == pytest.approx(0.1)
    assert m.opacity.value == pytest.approx(0.5) and m.opacity_threshold == pytest.approx(0.25) and m.cutout
    assert m.use_specular_workflow and m.ior == pytest.approx(1.33)
    np.testing.assert_allclose(m.specular_color.value, (0.04, 0.05, 0.06), rtol=1e-6)
    assert m.diffuse_color.authored and not m.clearcoat.authored
    assert m.normal.value == (0.0, 0.0, 1.0) and m.displacement.value == 0.0
    assert m.textures() == {} and mats.warnings == []
    assert m.binding == "/A.material:binding"


def test_unbound_prims_get_the_default_material_without_warnings(tmp_path):
    path = write(tmp_path, mesh("A") + mesh("B", "/Looks/M"), material("M", ""))
    mats = load_materials(path, ["/A", "/B"])
    assert mats["/A"] is DEFAULT_MATERIAL and mats["/A"].is_default
    assert mats["/A"].diffuse_color.value == (0.18, 0.18, 0.18)
    assert mats["/A"].roughness.value == 0.5 and mats["/A"].opacity.value == 1.0 and not mats["/A"].cutout
    # bound, nothing authored on the surface: every spec fallback, not the default object
    assert mats["/B"].path == "/Looks/M" and mats["/B"].diffuse_color.value == (0.18, 0.18, 0.18)
    assert mats.warnings == []


def test_full_purpose_wins_and_preview_is_ignored(tmp_path):
    meshes = f'''def Mesh "A" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{{
{QUAD}    rel material:binding = </Looks/All>
    rel material:binding:full = </Looks/Full>
    rel material:binding:preview = </Looks/Preview>
}}
''' + mesh("B", "/Looks/Preview", purpose=":preview") + mesh("C", "/Looks/All")
    looks = "".join(material(n, f"        color3f inputs:diffuseColor = ({v}, {v}, {v})")
                    for n, v in (("All", 0.1), ("Full", 0.2), ("Preview", 0.3)))
    mats = load_materials(write(tmp_path, meshes, looks), ["/A", "/B", "/C"])
    assert mats["/A"].path == "/Looks/Full"
    assert mats["/B"].is_default  # only a preview binding: a baker resolves "full"
    assert mats["/C"].path == "/Looks/All"


def test_inherited_binding_and_geom_subsets(tmp_path):
    meshes = '''def Xform "G" (
    prepend apiSchemas = ["MaterialBindingAPI"]
)
{
    rel material:binding = </Looks/Red>
    def Mesh "Two" (
        prepend apiSchemas = ["MaterialBindingAPI"]
    )
    {
        point3f[] points = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
        int[] faceVertexCounts = [4, 4]
        int[] faceVertexIndices = [0, 1, 2, 3, 1, 4, 5, 2]
        uniform token subsetFamily:materialBind:familyType = "partition"
        def GeomSubset "Right" (
            prepend apiSchemas = ["MaterialBindingAPI"]
        )
        {
            uniform token elementType = "face"
            uniform token familyName = "materialBind"
            int[] indices = [1]
            rel material:binding = </Looks/Blue>
        }
    }
}
'''
    looks = (material("Red", "        color3f inputs:diffuseColor = (1, 0, 0)")
             + material("Blue", "        color3f inputs:diffuseColor = (0, 0, 1)"))
    mats = load_materials(write(tmp_path, meshes, looks), ["/G/Two"])
    assert mats["/G/Two"].path == "/Looks/Red"
    assert mats["/G/Two/Right"].path == "/Looks/Blue"
    (sub, faces), = mats.subsets["/G/Two"]
    assert sub == "/G/Two/Right" and faces.tolist() == [1]


# ----------------------------------------------------------------------------- textures
def test_textured_inputs(tmp_path):
    (tmp_path / "tex").mkdir()
    image(tmp_path / "tex" / "albedo.png", np.full((4, 4, 3), 0.5), "uint8")
    image(tmp_path / "tex" / "rough.exr", np.full((2, 2, 1), 0.7), "half")
    image(tmp_path / "tex" / "normal.png", np.full((2, 2, 3), 0.5), "uint8")
    image(tmp_path / "tex" / "glow.png", np.full((2, 2, 4), 1.0), "uint8")
    image(tmp_path / "tex" / "spec.exr", np.full((2, 2, 3), 0.04), "half")
    surf = """
        color3f inputs:diffuseColor.connect = </Looks/M/Albedo.outputs:rgb>
        float inputs:roughness.connect = </Looks/M/Rough.outputs:r>
        normal3f inputs:normal.connect = </Looks/M/Normal.outputs:rgb>
        color3f inputs:emissiveColor.connect = </Looks/M/Glow.outputs:rgb>
        float inputs:opacity.connect = </Looks/M/Glow.outputs:a>
        color3f inputs:specularColor.connect = </Looks/M/Spec.outputs:rgb>
"""
    nodes = (uv_texture("Albedo", "./tex/albedo.png", "rgb", """
        float4 inputs:scale = (2, 2, 2, 1)
        float4 inputs:bias = (0.1, 0, 0, 0)
        token inputs:wrapS = "repeat"
        token inputs:wrapT = "mirror"
""", st="Xf")
             + uv_texture("Rough", "./tex/rough.exr", "r")
             + uv_texture("Normal", "./tex/normal.png", "rgb", """
        token inputs:sourceColorSpace = "raw"
        float4 inputs:scale = (2, 2, 2, 1)
        float4 inputs:bias = (-1, -1, -1, 0)
""")
             + uv_texture("Glow", "./tex/glow.png", "a", '        token inputs:sourceColorSpace = "sRGB"\n')
             + uv_texture("Spec", "./tex/spec.exr", "rgb")
             + READER + """    def Shader "Xf"
    {
        uniform token info:id = "UsdTransform2d"
        float2 inputs:in.connect = </Looks/M/Reader.outputs:result>
        float2 inputs:scale = (2, 3)
        float inputs:rotation = 90
        float2 inputs:translation = (0.5, 0.25)
        float2 outputs:result
    }
""")
    path = write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes, interface='string inputs:uvSet = "st1"'))
    mats = load_materials(path, ["/A"])
    assert mats.warnings == []
    m = mats["/A"]
    albedo = m.diffuse_color.texture
    assert albedo.file == str(tmp_path / "tex" / "albedo.png") and Path(albedo.file).is_absolute()
    assert albedo.asset == "./tex/albedo.png"
    assert albedo.color_space == "sRGB" and albedo.source_color_space == "auto"  # 8-bit RGB under auto
    assert albedo.output == "rgb" and albedo.uv_primvar == "st1"  # varname through the material interface
    assert albedo.scale == (2, 2, 2, 1) and albedo.bias == pytest.approx((0.1, 0, 0, 0))
    assert (albedo.wrap_s, albedo.wrap_t) == ("repeat", "mirror")
    assert (albedo.width, albedo.height, albedo.channels, albedo.pixel_format) == (4, 4, 3, "uint8")
    xf = albedo.uv_transform
    assert xf.scale == (2, 3) and xf.rotation == 90 and xf.translation == (0.5, 0.25)
    np.testing.assert_allclose(xf.apply([1.0, 0.0]), [0.5, 2.25], atol=1e-12)  # (2,0) rotated 90° + t
    rough = m.roughness.texture
    assert rough.color_space == "raw" and rough.output == "r"  # half EXR under auto: linear
    assert rough.wrap_s == "black"  # useMetadata without metadata
    assert m.normal.texture.color_space == "raw"
    glow = m.emissive_color.texture
    assert glow.color_space == "sRGB" and glow.channels == 4
    assert m.opacity.texture.output == "a" and m.opacity.texture.file == glow.file
    assert m.specular_color.texture.color_space == "raw"  # a 3-channel half EXR is linear under auto
    assert set(m.textures()) == {"diffuse_color", "roughness", "normal", "emissive_color", "opacity", "specular_color"}


def test_texture_path_is_anchored_to_the_authoring_layer(tmp_path):
    sub = tmp_path / "assets"
    sub.mkdir()
    image(sub / "a.png", np.full((2, 2, 3), 0.3), "uint8")
    inner = write(sub, mesh("A", "/Looks/M"),
                  material("M", "        color3f inputs:diffuseColor.connect = </Looks/M/T.outputs:rgb>\n",
                           uv_texture("T", "./a.png", "rgb") + READER.replace(
                               'string inputs:varname.connect = </Looks/M.inputs:uvSet>', 'string inputs:varname = "st"')),
                  name="inner.usda")
    outer = tmp_path / "outer.usda"
    outer.write_text(HEADER.replace(")\n", f"    subLayers = [@./assets/{inner.name}@]\n)\n", 1))
    mats = load_materials(outer, ["/A"])
    assert mats["/A"].diffuse_color.texture.file == str(sub / "a.png")
    assert mats["/A"].diffuse_color.texture.uv_primvar == "st"


def test_missing_and_unreadable_textures_are_one_error(tmp_path):
    (tmp_path / "junk.png").write_text("this is not a png")
    surf = """
        color3f inputs:diffuseColor.connect = </Looks/M/Missing.outputs:rgb>
        float inputs:roughness.connect = </Looks/M/Junk.outputs:r>
        float inputs:metallic = nan
"""
    nodes = uv_texture("Missing", "./nowhere.png", "rgb") + uv_texture("Junk", "./junk.png", "r") + READER
    path = write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes, interface='string inputs:uvSet = "st"'))
    with pytest.raises(SceneError) as info:
        load_materials(path, ["/A", "/NoSuchPrim"])
    problems = info.value.problems
    assert len(problems) == 4, problems
    text = "\n".join(problems)
    assert f"{path}: /Looks/M/Missing: inputs:file: @./nowhere.png@ cannot be resolved" in text
    assert str(tmp_path / "nowhere.png") in text
    assert "(feeds /Looks/M/Surface.inputs:diffuseColor)" in text
    assert f"{path}: /Looks/M/Junk: inputs:file: {tmp_path / 'junk.png'}: not a readable image" in text
    assert f"{path}: /Looks/M/Surface: inputs:metallic: nan is not finite" in text
    assert f"{path}: /NoSuchPrim: (prim): no such prim" in text


def test_missing_texture_as_warning_uses_the_texture_fallback(tmp_path):
    surf = "        color3f inputs:diffuseColor.connect = </Looks/M/Missing.outputs:rgb>\n"
    nodes = uv_texture("Missing", "./nowhere.png", "rgb", "        float4 inputs:fallback = (0.3, 0.2, 0.1, 1)\n") + READER
    path = write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes, interface='string inputs:uvSet = "st"'))
    mats = load_materials(path, ["/A"], missing_textures="warn")
    m = mats["/A"]
    assert m.diffuse_color.texture is None
    np.testing.assert_allclose(m.diffuse_color.value, (0.3, 0.2, 0.1), rtol=1e-6)
    assert any("/Looks/M/Missing: inputs:file: @./nowhere.png@ cannot be resolved" in w for w in mats.warnings)


def test_udim_tiles(tmp_path):
    for tile in (1001, 1002):
        image(tmp_path / f"lm.{tile}.exr", np.full((2, 2, 3), 0.5), "half")
    surf = "        color3f inputs:diffuseColor.connect = </Looks/M/T.outputs:rgb>\n"
    nodes = uv_texture("T", "./lm.<UDIM>.exr", "rgb") + READER
    path = write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes, interface='string inputs:uvSet = "st"'))
    tex = load_materials(path, ["/A"])["/A"].diffuse_color.texture
    assert tex.file == str(tmp_path / "lm.<UDIM>.exr")
    assert [Path(t).name for t in tex.udim_tiles] == ["lm.1001.exr", "lm.1002.exr"]


# ----------------------------------------------------------------------------- unsupported
def test_non_preview_surface_shader_warns(tmp_path):
    looks = (material("X", "        color3f inputs:base_color = (1, 0, 0)", shader_id="ND_standard_surface_surfaceshader")
             + material("Y", "", outputs="token outputs:mtlx:surface.connect = </Looks/Y/Surface.outputs:surface>",
                        shader_id="ND_open_pbr_surface_surfaceshader"))
    path = write(tmp_path, mesh("A", "/Looks/X") + mesh("B", "/Looks/Y"), looks)
    mats = load_materials(path, ["/A", "/B"])
    assert mats["/A"].diffuse_color.value == (0.18, 0.18, 0.18) and mats["/A"].path == "/Looks/X"
    assert mats["/B"].diffuse_color.value == (0.18, 0.18, 0.18)
    text = "\n".join(mats.warnings)
    assert "/Looks/X/Surface: info:id: surface shader ND_standard_surface_surfaceshader (MaterialX) is not a " \
           "UsdPreviewSurface" in text
    assert "/Looks/Y: outputs:surface: only mtlx:surface surface outputs" in text


def test_unsupported_nodes_and_inputs_warn_naming_the_input(tmp_path):
    surf = """
        color3f inputs:diffuseColor.connect = </Looks/M/Vc.outputs:result>
        float inputs:displacement = 0.2
        float inputs:sheen = 1
"""
    nodes = """    def Shader "Vc"
    {
        uniform token info:id = "UsdPrimvarReader_float3"
        string inputs:varname = "displayColor"
        float3 outputs:result
    }
"""
    mats = load_materials(write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes)), ["/A"])
    assert mats["/A"].diffuse_color.value == (0.18, 0.18, 0.18)
    text = "\n".join(mats.warnings)
    assert "/Looks/M/Surface: inputs:diffuseColor: fed by /Looks/M/Vc (UsdPrimvarReader_float3)" in text
    assert "/Looks/M/Surface: inputs:displacement: a constant displacement is not applied" in text
    assert "/Looks/M/Surface: inputs:sheen: not a UsdPreviewSurface input" in text
    assert mats["/A"].displacement.value == pytest.approx(0.2)


def test_unconnected_st_and_bad_normal_map_warn(tmp_path):
    image(tmp_path / "n.png", np.full((2, 2, 3), 0.5), "uint8")
    surf = "        normal3f inputs:normal.connect = </Looks/M/N.outputs:rgb>\n"
    nodes = uv_texture("N", "./n.png", "rgb", st="")
    mats = load_materials(write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, nodes)), ["/A"])
    text = "\n".join(mats.warnings)
    assert "/Looks/M/N: inputs:st: st is not connected" in text
    assert "/Looks/M/Surface: inputs:normal: an 8-bit normal map needs sourceColorSpace raw" in text
    assert mats["/A"].normal.texture.color_space == "sRGB"  # what auto gives an 8-bit RGB file


def test_wrongly_typed_constant_inputs_are_errors_naming_the_input(tmp_path):
    """Found by the fuzz corpus: a string diffuseColor raised ValueError from float()."""
    surf = """
        string inputs:diffuseColor = "red"
        string inputs:roughness = "rough"
"""
    with pytest.raises(SceneError) as info:
        load_materials(write(tmp_path, mesh("A", "/Looks/M"), material("M", surf)), ["/A"])
    problems = info.value.problems
    assert any("/Looks/M/Surface: inputs:diffuseColor: red is not a finite 3-vector" in p for p in problems), problems
    assert any("/Looks/M/Surface: inputs:roughness: 'rough' is not a number" in p for p in problems), problems


@pytest.mark.parametrize("scale, bias, warns", [
    ("(2, 2, 2, 1)", "(-1, -1, -1, 0)", False),
    ("(2, -2, 2, 2)", "(-1, 1, -1, -1)", False),  # usd-wg's McUsd: green flipped
    ("(1, 1, 1, 1)", "(0, 0, 0, 0)", True),
    ("(2, 2, 2, 1)", "(-1, 1, -1, 0)", True),  # a bias that does not match its scale
])
def test_a_normal_map_decodes_to_unit_vectors_with_any_sign(tmp_path, scale, bias, warns):
    image(tmp_path / "n.png", np.full((2, 2, 3), 0.5), "uint8")
    surf = "        normal3f inputs:normal.connect = </Looks/M/N.outputs:rgb>\n"
    extra = (f'        token inputs:sourceColorSpace = "raw"\n        float4 inputs:scale = {scale}\n'
             f"        float4 inputs:bias = {bias}\n")
    mats = load_materials(write(tmp_path, mesh("A", "/Looks/M"), material("M", surf, uv_texture("N", "./n.png", "rgb",
                                                                                                 extra) + READER)),
                          ["/A"])
    assert any("8-bit normal map" in w for w in mats.warnings) == warns, mats.warnings
