"""Seams in a bake: a wall built of two meshes side by side, lit by light bounced off the
floor, looked up (numpy, from the layer's st1 and the lit EXR, as a linear sampler reads
them) just either side of the shared edge. Without stitching the two charts' noise shows
as a step along the edge; stitched (the default) the step is gone and the light away from
the edge is what the unstitched bake has."""
from __future__ import annotations

import numpy as np
import pytest

import rbvk

pytestmark = pytest.mark.gpu


def quad(name: str, corners) -> str:
    points = ", ".join(f"({x}, {y}, {z})" for x, y, z in corners)
    return (f'    def Mesh "{name}"\n    {{\n        int[] faceVertexCounts = [4]\n'
            f'        int[] faceVertexIndices = [0, 1, 2, 3]\n        point3f[] points = [{points}]\n'
            '        uniform token subdivisionScheme = "none"\n    }\n')


# the wall z = -1 (facing +z), x in [-1, 1] as two meshes meeting at x = 0; the light
# faces the floor, so the wall gets bounced light only (the gathered light's noise)
STAGE = ('#usda 1.0\n(\n    defaultPrim = "World"\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'
         'def Xform "World"\n{\n'
         + quad("WallL", [(-1, 0, -1), (0, 0, -1), (0, 1.5, -1), (-1, 1.5, -1)])
         + quad("WallR", [(0, 0, -1), (1, 0, -1), (1, 1.5, -1), (0, 1.5, -1)])
         + quad("Floor", [(-2, 0, -1), (-2, 0, 2), (2, 0, 2), (2, 0, -1)])
         + '    def RectLight "Light"\n    {\n        float inputs:intensity = 20\n'
           '        float inputs:width = 0.5\n        float inputs:height = 0.3\n'
           '        double3 xformOp:translate = (0, 1.2, 0.5)\n        float3 xformOp:rotateXYZ = (-90, 0, 0)\n'
           '        uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]\n    }\n'
           '    def Camera "Camera"\n    {\n        double3 xformOp:translate = (0, 0.75, 2.5)\n'
           '        uniform token[] xformOpOrder = ["xformOp:translate"]\n    }\n}\n')


def lit_lookups(layer, mesh: str, points: np.ndarray) -> np.ndarray:
    """(n, 3) the lit map of quad `mesh` at world `points` on it, bilinear, clamped."""
    import OpenImageIO as oiio
    from pxr import Usd, UsdGeom

    stage = Usd.Stage.Open(str(layer))  # held while its prim is read
    prim = stage.GetPrimAtPath(mesh)
    corners = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)
    st1 = np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("st1").Get(), float)
    path = prim.GetAttribute("rbvk:lightmap:file").Get().resolvedPath.replace(".irradiance.", ".lit.")
    image = oiio.ImageBuf(path).get_pixels(oiio.FLOAT)[..., :3]
    h, w = image.shape[:2]
    out = []
    for p in points:
        for tri in ((0, 1, 2), (0, 2, 3)):
            a, b, c = corners[list(tri)]
            (l1, l2), *_ = np.linalg.lstsq(np.array([b - a, c - a]).T, p - a, rcond=None)
            if min(l1, l2) >= -1e-9 and l1 + l2 <= 1 + 1e-9:
                st = st1[tri[0]] + l1 * (st1[tri[1]] - st1[tri[0]]) + l2 * (st1[tri[2]] - st1[tri[0]])
                break
        x, y = st[0] * w - 0.5, (1 - st[1]) * h - 0.5  # st's t runs up, the image's rows down
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - x0, y - y0

        def at(r, col):
            return image[min(max(r, 0), h - 1), min(max(col, 0), w - 1)]

        out.append((1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x0 + 1))
                   + fy * ((1 - fx) * at(y0 + 1, x0) + fx * at(y0 + 1, x0 + 1)))
    return np.array(out)


def along_the_seam(layer, offset: float) -> tuple[np.ndarray, np.ndarray]:
    ys = np.linspace(0.05, 1.45, 141)
    left = lit_lookups(layer, "/World/WallL", np.array([(-offset, y, -1.0) for y in ys])).mean(axis=1)
    right = lit_lookups(layer, "/World/WallR", np.array([(offset, y, -1.0) for y in ys])).mean(axis=1)
    return left, right


def test_stitched_seams_show_no_step(tmp_path):
    (tmp_path / "wall.usda").write_text(STAGE)
    layers = {}
    for stitch in (False, True):
        layers[stitch] = tmp_path / f"stitch{int(stitch)}" / "wall.baked.usda"
        rbvk.bake(tmp_path / "wall.usda", layers[stitch], stitch_seams=stitch)
    steps = {}
    for stitch, layer in layers.items():
        left, right = along_the_seam(layer, 1e-4)
        mean = 0.5 * (left + right).mean()
        steps[stitch] = np.abs(right - left).max() / mean
    # unstitched: the two charts' own noise (1.3 % at most when this test was written)
    assert steps[False] > 3e-3, steps
    assert steps[True] < 5e-4, steps
    # away from the edge (10 cm, a few texels) the stitched map is the unstitched one
    for a, b in zip(along_the_seam(layers[True], 0.1), along_the_seam(layers[False], 0.1)):
        np.testing.assert_allclose(a, b, rtol=1e-3)
