"""The scene's displacement: UsdPreviewSurface `displacement` height textures as a
rbvk.bundle.geometry.Displacement, for the bake and `rbvk render` alike.

A mesh whose bound material feeds `inputs:displacement` from a UsdUVTexture is moved
along its smooth normals (area-weighted face normals at shared corners, so shared edges
stay closed) by the texture's channel times its scale plus bias, in the stage's units
(times metersPerUnit), read through the texture's `st` primvar. The tessellation stages
choose their level from the bundle pixel. One height texture per scene is displaced
(it is one GPU image); meshes with another texture are warned about and kept flat.

**Phong tessellation** (Boubekeur and Alexa 2008) is asked for per mesh by the rbvk
attribute `uniform token rbvk:tessellation = "phong"` (and `float rbvk:phongAlpha`, default
0.75, the authors' shape factor): the mesh is drawn as the curved surface through its
corners with its smooth normals, instead of its flat faces (a coarse control cage, e.g. one
authored with a subdivisionScheme, looks round). USD's own subdivisionScheme is not the
trigger: its default is catmullClark, which most exporters leave on flat meshes. The bake
(`load_displacement`) tessellates Phong meshes when the scene's tessellated meshes share
one shape (the same alpha, and all or none height-displaced: its bundle shaders take one
alpha and one height scale); the dynamic renderer (`load_tessellation`) takes both per
mesh.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

CHANNELS = {"r": 0, "g": 1, "b": 2, "a": 3}
PHONG_ALPHA = 0.75  # Boubekeur and Alexa's usual shape factor
TESSELLATION_MODES = ("auto", "off", "phong")  # the scene's own, none at all, Phong on every mesh too


def phong_alphas(stage, meshes, frame, warnings: list[str], mode: str = "auto") -> np.ndarray:
    """(T,) Phong shape factor of each triangle's mesh (0: flat): its `rbvk:tessellation`
    and `rbvk:phongAlpha` with `mode` "auto", PHONG_ALPHA everywhere with "phong", 0 with
    "off"."""
    from pxr import Usd

    out = np.zeros(len(meshes.triangles))
    if mode != "auto":
        out[:] = PHONG_ALPHA if mode == "phong" else 0.0
        return out
    time = Usd.TimeCode.Default() if frame is None else frame
    for i, path in enumerate(meshes.prim_paths):
        prim = stage.GetPrimAtPath(path)
        attr = prim.GetAttribute("rbvk:tessellation") if prim else None
        value = attr.Get(time) if attr else None
        if value is None or value == "none":
            continue
        if value != "phong":
            warnings.append(f"{path}: rbvk:tessellation: {value!r} is not one rbvk knows (\"phong\" or \"none\"); "
                            "the mesh is kept flat")
            continue
        alpha_attr = prim.GetAttribute("rbvk:phongAlpha")
        alpha = alpha_attr.Get(time) if alpha_attr else None
        alpha = PHONG_ALPHA if alpha is None else float(alpha)
        if not 0.0 <= alpha <= 1.0:
            warnings.append(f"{path}: rbvk:phongAlpha: {alpha} outside [0, 1]; {PHONG_ALPHA} is used")
            alpha = PHONG_ALPHA
        out[meshes.tri_prim == i] = alpha
    return out


@dataclass
class SurfaceTessellation:
    """Per-triangle refinement of the dynamic renderer's tessellated meshes: `mask` (T,)
    the tessellated triangles, corner `normals` (T, 3, 3) (smooth, unit), height-map
    `uvs` (T, 3, 2), Phong `alpha` (T,), height `scale` (T,: 1 where the height map moves
    the mesh, 0 where only Phong curves it), and the `height_map` (H, W) in metres."""

    mask: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    alpha: np.ndarray
    scale: np.ndarray
    height_map: np.ndarray
    groups: np.ndarray  # (T,) mesh of each triangle: smooth normals are averaged within one

    def displacement(self, select: np.ndarray, scale: float):
        """The rbvk.bundle.geometry.Displacement of triangles `select` at one height scale
        (for the numpy mirror and the level choice)."""
        from ..bundle.geometry import Displacement

        return Displacement(self.normals[select], self.uvs[select], self.height_map, scale=scale, tess_level=None)

    def moved(self, triangles: np.ndarray):
        """The same tessellation on the triangles at another time (normals recomputed)."""
        from ..bundle.tessellation import smooth_normals

        normals = np.zeros(triangles.shape)
        normals[self.mask] = smooth_normals(triangles[self.mask], self.groups[self.mask])
        return replace(self, normals=normals)


def load_tessellation(stage, meshes, materials, frame, warnings: list[str], mode: str = "auto"):
    """The dynamic renderer's SurfaceTessellation of `meshes`, or None when no mesh is
    Phong-tessellated or displaced (then nothing is tessellated)."""
    from ..bundle.tessellation import smooth_normals

    alpha = phong_alphas(stage, meshes, frame, warnings, mode)
    disp = None if mode == "off" else _height_displacement(stage, meshes, materials, frame, warnings)
    heighted = disp.mask(len(meshes.triangles)) if disp is not None else np.zeros(len(meshes.triangles), bool)
    mask = heighted | (alpha > 0)
    if not mask.any():
        return None
    normals = np.zeros(meshes.triangles.shape)
    normals[mask] = smooth_normals(meshes.triangles[mask], meshes.tri_prim[mask])
    uvs = disp.uvs if disp is not None else np.zeros(meshes.triangles.shape[:2] + (2,))
    heights = disp.height_map if disp is not None else np.zeros((1, 1))
    return SurfaceTessellation(mask, normals, uvs, alpha, heighted.astype(float), heights,
                               np.asarray(meshes.tri_prim))


def load_displacement(stage, meshes, materials, frame, warnings: list[str]):
    """A Displacement for the triangles of `meshes` (usd_io SceneTriangles) whose
    material has a displacement texture or that ask for Phong tessellation, or None (no
    tessellation at all). The bake's shaders take one Phong alpha and one height scale:
    Phong meshes that do not fit them are warned about and kept flat."""
    from ..bundle.geometry import Displacement
    from ..bundle.tessellation import smooth_normals

    disp = _height_displacement(stage, meshes, materials, frame, warnings)
    alpha = phong_alphas(stage, meshes, frame, warnings)
    if not (alpha > 0).any():
        return disp
    curved = alpha > 0
    common = float(alpha.max())
    heighted = disp.mask(len(meshes.triangles)) if disp is not None else np.zeros(len(meshes.triangles), bool)
    one_shape = (alpha[curved] == common).all() and (not heighted.any() or (heighted[curved].all()
                                                                            and (alpha[heighted] == common).all()))
    if not one_shape:
        for i in np.unique(meshes.tri_prim[curved]):
            warnings.append(f"{meshes.prim_paths[i]}: rbvk:tessellation: the scene's tessellated meshes differ in "
                            "Phong alpha or height map, which the bake's shaders take once; the bake keeps this "
                            "mesh's Phong tessellation off (the dynamic renderer applies it)")
        return disp
    if disp is not None:
        return replace(disp, phong_alpha=common)
    normals = np.zeros(meshes.triangles.shape)
    normals[curved] = smooth_normals(meshes.triangles[curved], meshes.tri_prim[curved])
    return Displacement(normals, np.zeros(meshes.triangles.shape[:2] + (2,)), np.zeros((1, 1)), scale=0.0,
                        tess_level=None, phong_alpha=common, displaced=curved)


def _height_displacement(stage, meshes, materials, frame, warnings: list[str]):
    """The Displacement of the meshes whose material has a displacement texture, or None."""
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
