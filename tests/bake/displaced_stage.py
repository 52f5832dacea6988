"""A USD stage with a displaced floor: a grid mesh whose UsdPreviewSurface reads its
`displacement` from a UsdUVTexture height map, lit by a DistantLight, seen by /World/Camera
(shared by the displaced-stage bake and render tests)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from rbvk.bake.textures import write_exr


def grid_mesh_usda(name: str, size: float, quads: int, material: str | None) -> str:
    """A Y-up floor at y = 0 (normal +y), quads x quads faces, vertex-interpolated st."""
    n = quads + 1
    xs = np.linspace(-size / 2, size / 2, n)
    points = [(x, 0.0, z) for z in xs[::-1] for x in xs]  # rows from +z (st t = 0) to -z
    st = [(i / quads, j / quads) for j in range(n) for i in range(n)]
    faces = []
    for j in range(quads):
        for i in range(quads):
            a = j * n + i
            faces += [a, a + n, a + n + 1, a + 1][::-1]  # counter-clockwise seen from +y
    fmt = lambda vs: ", ".join("(" + ", ".join(f"{c:g}" for c in v) + ")" for v in vs)  # noqa: E731
    binding = f'\n        rel material:binding = <{material}>' if material else ""
    api = ' (prepend apiSchemas = ["MaterialBindingAPI"])' if material else ""
    return f"""
    def Mesh "{name}"{api}
    {{
        int[] faceVertexCounts = [{", ".join(["4"] * quads * quads)}]
        int[] faceVertexIndices = [{", ".join(map(str, faces))}]
        point3f[] points = [{fmt(points)}]
        texCoord2f[] primvars:st = [{fmt(st)}] (interpolation = "vertex")
        uniform token subdivisionScheme = "none"{binding}
    }}"""


def displaced_stage(tmp_path: Path, height_map: np.ndarray, scale: float, bias: float = 0.0,
                    displaced: bool = True, quads: int = 8) -> Path:
    """The stage file; the height map (rows: t from 1 at the top to 0) is written as a
    half EXR in its red channel."""
    write_exr(tmp_path / "height.exr", np.repeat(np.asarray(height_map, np.float32)[..., None], 3, axis=2), {})
    disp = f"""
                float inputs:displacement.connect = </World/Looks/bumpy/height.outputs:r>""" if displaced else ""
    text = f"""#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{{{grid_mesh_usda("floor", 2.0, quads, "/World/Looks/bumpy")}
    def Scope "Looks"
    {{
        def Material "bumpy"
        {{
            token outputs:surface.connect = </World/Looks/bumpy/surface.outputs:surface>
            def Shader "surface"
            {{
                uniform token info:id = "UsdPreviewSurface"
                color3f inputs:diffuseColor = (0.5, 0.5, 0.5){disp}
                token outputs:surface
            }}
            def Shader "height"
            {{
                uniform token info:id = "UsdUVTexture"
                asset inputs:file = @./height.exr@
                token inputs:sourceColorSpace = "raw"
                float4 inputs:scale = ({scale}, {scale}, {scale}, 1)
                float4 inputs:bias = ({bias}, {bias}, {bias}, 0)
                float2 inputs:st.connect = </World/Looks/bumpy/st.outputs:result>
                float outputs:r
            }}
            def Shader "st"
            {{
                uniform token info:id = "UsdPrimvarReader_float2"
                string inputs:varname = "st"
                float2 outputs:result
            }}
        }}
    }}
    def DistantLight "sun"
    {{
        float inputs:intensity = 3
        float inputs:angle = 0
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }}
    def Camera "Camera"
    {{
        float focalLength = 10
        float horizontalAperture = 20
        float verticalAperture = 20
        float2 clippingRange = (0.1, 100)
        double3 xformOp:translate = (0, 2, 0)
        float3 xformOp:rotateXYZ = (-90, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    }}
}}
"""
    path = tmp_path / "displaced.usda"
    path.write_text(text)
    return path
