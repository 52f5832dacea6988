"""Small USD stages with textured UsdPreviewSurface materials, for the material tests."""
from __future__ import annotations

from pathlib import Path

import numpy as np

HEADER = '#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'


def write_image(path: Path, pixels: np.ndarray, dtype: str = "float") -> Path:
    """pixels (h, w, c), row 0 at the top, written as `dtype` ("float" or "uint8": then
    pixels are 0..255 integers)."""
    import OpenImageIO as oiio

    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, oiio.UINT8 if dtype == "uint8" else oiio.FLOAT)
    spec.attribute("oiio:UnassociatedAlpha", 1)  # store the values as given
    out = oiio.ImageOutput.create(str(path))
    assert out is not None and out.open(str(path), spec), oiio.geterror()
    data = np.ascontiguousarray(pixels, np.uint8 if dtype == "uint8" else np.float32)
    assert out.write_image(data), out.geterror()
    out.close()
    return path


def _material(name: str, surface: str, nodes: str = "") -> str:
    return f'''def Scope "Looks_{name}"
{{
    def Material "M"
    {{
        token outputs:surface.connect = </Looks_{name}/M/Surface.outputs:surface>
        def Shader "Surface"
        {{
            uniform token info:id = "UsdPreviewSurface"
{surface}
            token outputs:surface
        }}
{nodes}
    }}
}}
'''


def _mesh(name: str, points, body: str = "", bound: bool = False) -> str:
    pts = ", ".join(f"({p[0]:g}, {p[1]:g}, {p[2]:g})" for p in points)
    meta = '(\n    prepend apiSchemas = ["MaterialBindingAPI"]\n)\n' if bound else ""
    binding = f"    rel material:binding = </Looks_{name}/M>\n" if bound else ""
    return f'''def Mesh "{name}" {meta}{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [{pts}]
    uniform token subdivisionScheme = "none"
{body}{binding}}}
'''


def textured_mesh(name: str, points, st, input_name: str = "diffuseColor", file: str = "tex.png",
                  extra_texture: str = "", surface: str = "", st_interpolation: str = "vertex") -> str:
    """A quad mesh `name` (4 points, one face) with `st` and its own material whose
    `input_name` is a UsdUVTexture of `file` through a primvar reader of st."""
    sts = ", ".join(f"({s[0]:g}, {s[1]:g})" for s in st)
    body = f'    texCoord2f[] primvars:st = [{sts}] (interpolation = "{st_interpolation}")\n'
    nodes = f'''        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @{file}@
            float2 inputs:st.connect = </Looks_{name}/M/Reader.outputs:result>
{extra_texture}
            float3 outputs:rgb
        }}
        def Shader "Reader"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
'''
    connect = f"            color3f inputs:{input_name}.connect = </Looks_{name}/M/Tex.outputs:rgb>\n"
    return _mesh(name, points, body, True) + _material(name, connect + surface, nodes)


def plain_mesh(name: str, points, surface: str = "") -> str:
    return _mesh(name, points, "", bool(surface)) + (_material(name, surface) if surface else "")


def stage(path: Path, *parts: str) -> Path:
    path.write_text(HEADER + "\n".join(parts))
    return path
