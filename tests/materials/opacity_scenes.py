"""Leaf cards: quads whose UsdPreviewSurface opacity is a UsdUVTexture (foliage), for
the textured-opacity tests and benchmark."""
from __future__ import annotations

import numpy as np

from tests.materials.scenes import _material, _mesh

CARD_HEIGHT = 1.0
# the card's corners and st: s = x + 0.5, t = z + 0.5 (an affine map, any triangulation)
CARD = [(-0.5, CARD_HEIGHT, -0.5), (-0.5, CARD_HEIGHT, 0.5), (0.5, CARD_HEIGHT, 0.5), (0.5, CARD_HEIGHT, -0.5)]
CARD_ST = [(0, 0), (0, 1), (1, 1), (1, 0)]
FLOOR = [(-1.5, 0, -1.5), (-1.5, 0, 1.5), (1.5, 0, 1.5), (1.5, 0, -1.5)]


def checker_alpha() -> np.ndarray:
    """(8, 8) alpha, row 0 at the top (t = 1): a 4 x 4 checkerboard of 2 x 2 texel cells,
    with one more cell (s, t in [0.75, 1] x [0, 0.25]) cut away, so neither a flip of s
    or t nor a rotation maps it onto itself."""
    cells = (np.add.outer(np.arange(4), np.arange(4)) % 2 == 0).astype(float)  # [row, column]
    cells[3, 3] = 0.0  # bottom row (t < 0.25), last column (s > 0.75)
    return np.kron(cells, np.ones((2, 2)))


def card_mesh(name: str, file: str, output: str, surface: str = "", wrap: str = "clamp", points=None) -> str:
    """The card quad (`points`, default CARD) with primvars:st and a material whose
    opacity is channel `output` of the UsdUVTexture `file`."""
    sts = ", ".join(f"({s:g}, {t:g})" for s, t in CARD_ST)
    body = f'    texCoord2f[] primvars:st = [{sts}] (interpolation = "vertex")\n'
    nodes = f'''        def Shader "Tex"
        {{
            uniform token info:id = "UsdUVTexture"
            asset inputs:file = @{file}@
            float2 inputs:st.connect = </Looks_{name}/M/Reader.outputs:result>
            token inputs:wrapS = "{wrap}"
            token inputs:wrapT = "{wrap}"
            float outputs:{output}
        }}
        def Shader "Reader"
        {{
            uniform token info:id = "UsdPrimvarReader_float2"
            string inputs:varname = "st"
            float2 outputs:result
        }}
'''
    connect = f"            float inputs:opacity.connect = </Looks_{name}/M/Tex.outputs:{output}>\n"
    return _mesh(name, CARD if points is None else points, body, True) + _material(name, connect + surface, nodes)


def rgba_alpha(alpha: np.ndarray) -> np.ndarray:
    """An RGBA image (foliage: green colour, the alpha channel the cutout)."""
    rgba = np.zeros(alpha.shape + (4,))
    rgba[..., 1] = 0.6
    rgba[..., 3] = alpha
    return rgba
