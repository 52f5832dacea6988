"""The scene's displacement: UsdPreviewSurface `displacement` height textures as a
rbvk.bundle.geometry.Displacement, for the bake and `rbvk render` alike.

A mesh whose bound material feeds `inputs:displacement` from a UsdUVTexture is moved
along its smooth normals (area-weighted face normals at shared corners, so shared edges
stay closed) by the texture's channel times its scale plus bias, in the stage's units
(times metersPerUnit), read through the texture's `st` primvar. The tessellation stages
choose their level from the bundle pixel. One height texture per scene is displaced
(it is one GPU image); meshes with another texture are warned about and kept flat.
"""
from __future__ import annotations

import numpy as np

CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}


def load_displacement(stage, meshes, materials, frame, warnings: list[str]):
    """A Displacement for the triangles of `meshes` (usd_io SceneTriangles) whose
    material has a displacement texture, or None (no tessellation at all)."""
    from ..bundle.geometry import Displacement
    from ..bundle.tessellation import smooth_normals

    chosen, mask, uvs = None, np.zeros(len(meshes.triangles), bool), np.zeros(meshes.triangles.shape[:2] + (2,))
    for i, prim in enumerate(meshes.prim_paths):
        mat = materials.get(prim)
        if mat is None or not mat.displacement.is_textured:
            continue
        tex = mat.displacement.texture
        key = (tex.file, tex.output, tex.scale, tex.bias, tex.uv_primvar, tex.uv_transform)
        where = f"{prim}: {mat.shader}.inputs:displacement"
        if tex.udim_tiles or tex.output == "rgb":
            warnings.append(f"{where}: {'UDIM' if tex.udim_tiles else 'an rgb output'} is not a height texture "
                            "rbvk displaces with; the mesh is kept flat")
            continue
        if chosen is not None and key != chosen:
            warnings.append(f"{where}: a second displacement texture ({tex.asset}); only one per scene is "
                            "displaced yet, this mesh is kept flat")
            continue
        sel = np.flatnonzero(meshes.tri_prim == i)
        st = _corner_st(stage, prim, tex.uv_primvar, meshes.tri_corners[sel], meshes.tri_face[sel], frame)
        if st is None:
            warnings.append(f"{prim}: primvars:{tex.uv_primvar}: missing, but {where} reads it; the mesh is kept flat")
            continue
        if tex.uv_transform is not None:
            st = tex.uv_transform.apply(st)
        if (st.min() < 0 or st.max() > 1) and "clamp" not in (tex.wrap_s, tex.wrap_t):
            warnings.append(f"{where}: st outside [0, 1] with wrap {tex.wrap_s}/{tex.wrap_t}; the height "
                            "texture is clamped at its edges")
        chosen = key
        mask[sel] = True
        uvs[sel] = np.stack([st[..., 0], 1.0 - st[..., 1]], axis=-1)  # st (0, 0) is the image's lower left
        texture = tex
    if chosen is None:
        return None
    heights = _height_map(texture) * meshes.meters_per_unit
    normals = np.zeros(meshes.triangles.shape)
    normals[mask] = smooth_normals(meshes.triangles[mask], meshes.tri_prim[mask])
    return Displacement(normals, uvs, heights, scale=1.0, tess_level=None, displaced=mask)


def _corner_st(stage, prim_path: str, name: str, corners: np.ndarray, faces: np.ndarray, frame):
    """(n, 3, 2) values of primvar `name` at each triangle corner (face-vertex indices
    `corners`, faces `faces`), any interpolation, indexed or not; None if absent."""
    from pxr import Usd, UsdGeom

    time = Usd.TimeCode.Default() if frame is None else frame
    prim = stage.GetPrimAtPath(prim_path)
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not primvar or not primvar.HasValue():
        return None
    values = np.asarray(primvar.ComputeFlattened(time), np.float64).reshape(-1, 2)
    interp = primvar.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying:
        return values[corners]
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        fvi = np.asarray(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get(time), np.int64)
        return values[fvi[corners]]
    if interp == UsdGeom.Tokens.uniform:
        return np.repeat(values[faces][:, None], 3, axis=1)
    return np.broadcast_to(values[0], corners.shape + (2,)).copy()


def _height_map(tex) -> np.ndarray:
    """(H, W) height in stage units: the texture's channel times scale plus bias
    (sRGB-encoded channels decoded first, as the spec's sourceColorSpace says)."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(tex.file)
    pixels = buf.get_pixels(oiio.FLOAT)
    if pixels is None or buf.has_error:
        raise OSError(f"{tex.file}: cannot read the displacement texture: {buf.geterror()}")
    pixels = np.asarray(pixels, np.float64).reshape(buf.spec().height, buf.spec().width, -1)
    c = CHANNELS[tex.output]
    value = pixels[..., min(c, pixels.shape[2] - 1)] if c < 3 or pixels.shape[2] > 3 else np.ones(pixels.shape[:2])
    if tex.color_space == "sRGB" and c < 3:
        value = np.where(value <= 0.04045, value / 12.92, ((value + 0.055) / 1.055) ** 2.4)
    return value * tex.scale[c] + tex.bias[c]
