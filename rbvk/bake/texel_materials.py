"""Material inputs per light-map texel: UsdUVTexture lookups through each mesh's `st`.

A textured ``diffuseColor`` (or ``emissiveColor``) is evaluated as a renderer would
(UsdPreviewSurface / UsdUVTexture, docs/spec_usdpreviewsurface.rst):

* **decode**: the image is read as float; ``sourceColorSpace`` sRGB (the loader's
  effective space: ``auto`` is sRGB for 8-bit RGB(A) images) decodes the colour channels
  with the sRGB transfer function, never alpha; raw keeps the values. A 1-channel image
  is grey (r, r, r, 1), 2 channels grey and alpha;
* **lookup**: ``st`` from the reader's primvar (any interpolation, indexed primvars
  flattened), through the ``UsdTransform2d`` when there is one; image row
  ``(1 - t) h`` (st (0, 0) is the image's lower left); bilinear between texel centres
  with the ``wrapS``/``wrapT`` mode (repeat, mirror, clamp, black: outside is 0);
* **value** ``= texel * scale + bias``, then the connected output (``rgb`` or one
  channel, broadcast to a colour).

Per texel, the value is the **mean over the texel's footprint**: the texel is divided
into a grid of sub-samples (as the atlas does for texel areas), every sub-sample inside
one of the material's triangles looks the texture up at its interpolated st, and the
texel averages them, so a texture finer than a texel is box-filtered, not aliased: two
sub-samples per texture texel across a light-map texel, at least the atlas's 4 a side,
at most 16. A texel shared by two materials keeps its owner triangle's material.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .atlas import SUPERSAMPLE

#: The most sub-samples per side of a light-map texel (256 lookups a texel).
MAX_SUBSAMPLES = 16
#: Sub-samples evaluated at once (bounds the memory of a large triangle's footprint).
SAMPLES_PER_CHUNK = 1 << 20
_OUTPUTS = {"r": 0, "g": 1, "b": 2, "a": 3}


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The sRGB transfer function, inverted (IEC 61966-2-1)."""
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


@lru_cache(maxsize=32)
def _decoded(path: str, color_space: str) -> np.ndarray:
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)  # the file's values, as a renderer reads them
    buf = oiio.ImageBuf(path, 0, 0, config)
    if buf.has_error:
        raise OSError(f"cannot read {path}: {buf.geterror()}")
    pixels = np.asarray(buf.get_pixels(oiio.FLOAT), np.float64)
    if pixels.ndim == 2:
        pixels = pixels[..., None]
    c = pixels.shape[2]
    if c == 1:
        rgba = np.concatenate([np.repeat(pixels, 3, axis=2), np.ones_like(pixels)], axis=2)
    elif c == 2:
        rgba = np.concatenate([np.repeat(pixels[..., :1], 3, axis=2), pixels[..., 1:2]], axis=2)
    elif c == 3:
        rgba = np.concatenate([pixels, np.ones_like(pixels[..., :1])], axis=2)
    else:
        rgba = pixels[..., :4].copy()
    if color_space == "sRGB":
        rgba[..., :3] = srgb_to_linear(rgba[..., :3])
    rgba.setflags(write=False)
    return rgba


def texture_pixels(texture) -> np.ndarray:
    """(h, w, 4) linear RGBA of a `usd_io.materials.Texture` (decoded once, cached)."""
    return _decoded(texture.file, texture.color_space)


def _wrap(i: np.ndarray, n: int, mode: str) -> tuple[np.ndarray, np.ndarray]:
    """(index into 0..n-1, inside mask) of integer texel coordinates `i`."""
    if mode == "repeat":
        return np.mod(i, n), np.ones(i.shape, bool)
    if mode == "mirror":
        j = np.mod(i, 2 * n)
        return np.where(j >= n, 2 * n - 1 - j, j), np.ones(i.shape, bool)
    inside = (i >= 0) & (i < n)
    return np.clip(i, 0, n - 1), (inside if mode == "black" else np.ones(i.shape, bool))


def sample_texture(texture, st: np.ndarray) -> np.ndarray:
    """(n, 3) colour a UsdUVTexture output gives at `st` (n, 2) of its primvar: the
    UsdTransform2d, bilinear lookup with the wrap modes, scale and bias, the output."""
    st = np.asarray(st, np.float64).reshape(-1, 2)
    if texture.uv_transform is not None:
        st = texture.uv_transform.apply(st)
    pixels = texture_pixels(texture)
    h, w = pixels.shape[:2]
    x = st[:, 0] * w - 0.5
    y = (1.0 - st[:, 1]) * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    value = np.zeros((len(st), 4))
    for dx, dy, wgt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        xi, xin = _wrap(x0 + dx, w, texture.wrap_s)
        yi, yin = _wrap(y0 + dy, h, texture.wrap_t)
        value += wgt * np.where((xin & yin)[:, None], pixels[yi, xi], 0.0)
    value = value * np.asarray(texture.scale) + np.asarray(texture.bias)
    if texture.output == "rgb":
        return value[:, :3]
    return np.repeat(value[:, _OUTPUTS[texture.output]][:, None], 3, axis=1)


def mean_texture_value(texture) -> np.ndarray:
    """(3,) mean colour of a texture output over its image (texel centres): the
    per-triangle constant where a per-pixel value cannot be used."""
    pixels = texture_pixels(texture)
    value = pixels.reshape(-1, 4).mean(axis=0) * np.asarray(texture.scale) + np.asarray(texture.bias)
    return value[:3] if texture.output == "rgb" else np.full(3, value[_OUTPUTS[texture.output]])


# --------------------------------------------------------------------------- primvars
def corner_primvar(stage, prim_path: str, name: str, corners: np.ndarray, faces: np.ndarray, time=None):
    """(n, 3, 2) values of the float2 primvar `name` at triangle corners (`corners`:
    face-vertex indices, `faces`: face of each triangle), any interpolation, indexed or
    not; None when the prim has no such primvar."""
    from pxr import UsdGeom

    from ..usd_io.common import resolve_time

    time = resolve_time(time)
    prim = stage.GetPrimAtPath(prim_path)
    primvar = UsdGeom.PrimvarsAPI(prim).GetPrimvar(name)
    if not primvar or not primvar.HasValue():
        return None
    values = primvar.ComputeFlattened(time)
    if values is None:
        return None
    values = np.asarray(values, np.float64).reshape(-1, 2)
    interp = primvar.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying:
        index = corners
    elif interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying):
        fvi = np.asarray(UsdGeom.Mesh(prim).GetFaceVertexIndicesAttr().Get(time), np.int64)
        index = fvi[corners]
    elif interp == UsdGeom.Tokens.uniform:
        index = np.repeat(faces[:, None], 3, axis=1)
    else:  # constant
        index = np.zeros(corners.shape, np.int64)
    if len(values) == 0 or index.max(initial=0) >= len(values):
        return None
    return values[index]


# --------------------------------------------------------------------------- footprints
def subsamples_per_side(atlas, texture, st_corners: np.ndarray, triangles: np.ndarray) -> int:
    """Sub-samples per light-map texel side: two per texture texel across a light-map
    texel (a grid at the texture's own spacing would alias with it), from the ratio of
    the triangles' texture-texel area to their light-map area; 4 to 16."""
    def area2(p):
        return np.abs((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
                      - (p[:, 2, 0] - p[:, 0, 0]) * (p[:, 1, 1] - p[:, 0, 1]))

    st = st_corners if texture.uv_transform is None else texture.uv_transform.apply(st_corners)
    h, w = texture_pixels(texture).shape[:2]
    tex_area = area2(st * np.array([w, h])).sum()
    map_area = area2(atlas.uvs[triangles] * np.array([atlas.width, atlas.height])).sum()
    ratio = np.sqrt(tex_area / map_area) if map_area > 0 else 1.0
    return int(np.clip(np.ceil(2 * ratio), SUPERSAMPLE, MAX_SUBSAMPLES))


def texel_texture_mean(atlas, texture, st_corners: np.ndarray, triangles: np.ndarray, transform=None):
    """Footprint means of `texture` over the light-map texels of `triangles` (scene
    triangle ids; `st_corners` (n, 3, 2) their st): every sub-sample point (per_side^2 a
    texel) inside one of the triangles looks the texture up at its interpolated st, and
    each texel averages its sub-samples (of `transform(value)` when given: a function of
    the (n, 3) looked-up values, e.g. a cutout's threshold test). Returns (flat texel indices, (m, 3) means);
    a texel none of whose sub-samples falls inside (a sliver) gets its centre's value
    on its owner triangle, clamped into it."""
    def lookup(st):
        value = sample_texture(texture, st)
        return value if transform is None else transform(value)

    s = subsamples_per_side(atlas, texture, st_corners, triangles)
    w, h = atlas.width, atlas.height
    total = np.zeros((h, w, 3))
    count = np.zeros((h, w))
    px = atlas.uvs[triangles] * np.array([w * s, h * s])
    e0, e1 = px[:, 1] - px[:, 0], px[:, 2] - px[:, 0]
    laid_out = np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]) > 1e-12  # not in this atlas: zero uvs
    for k in np.flatnonzero(laid_out):
        p = px[k]
        x0, y0 = np.maximum(np.floor(p.min(axis=0)).astype(int), 0)
        x1, y1 = np.minimum(np.ceil(p.max(axis=0)).astype(int), (w * s, h * s))
        # whole texel rows per chunk, about SAMPLES_PER_CHUNK sub-samples each (memory)
        rows = max(1, SAMPLES_PER_CHUNK // max(x1 - x0, 1) // s) * s
        for ya in range(y0 - y0 % s, y1, rows):
            yb = min(ya + rows, y1)
            gx, gy = np.meshgrid(np.arange(x0, x1) + 0.5, np.arange(max(ya, y0), yb) + 0.5)
            bary = _barycentrics(p, gx.ravel(), gy.ravel())
            inside = np.all(bary >= 0, axis=1)
            if not inside.any():
                continue
            value = lookup(bary[inside] @ st_corners[k])
            tx, ty = gx.ravel()[inside].astype(int) // s, gy.ravel()[inside].astype(int) // s
            tx0, ty0 = tx.min(), ty.min()
            bw, bh = tx.max() - tx0 + 1, ty.max() - ty0 + 1
            local = (ty - ty0) * bw + (tx - tx0)  # bincount over the chunk's texels only
            for c in range(3):
                total[ty0:ty0 + bh, tx0:tx0 + bw, c] += np.bincount(local, value[:, c], bh * bw).reshape(bh, bw)
            count[ty0:ty0 + bh, tx0:tx0 + bw] += np.bincount(local, minlength=bh * bw).reshape(bh, bw)
    total, count = total.reshape(-1, 3), count.ravel()
    owner = atlas.texel_triangle.ravel()
    row = np.full(max(int(owner.max(initial=0)), int(triangles.max(initial=0))) + 1, -1, np.int64)
    row[triangles] = np.arange(len(triangles))
    owned = np.flatnonzero((owner >= 0) & (row[np.maximum(owner, 0)] >= 0))
    texels = np.union1d(np.flatnonzero(count > 0), owned)
    means = np.zeros((len(texels), 3))
    hit = count[texels] > 0
    means[hit] = total[texels[hit]] / count[texels[hit]][:, None]
    sliver = texels[~hit]  # owned texels without a sub-sample inside: the clamped centre
    if len(sliver):  # (an owner is laid out: it covers a texel)
        k = row[owner[sliver]]
        ys, xs = np.divmod(sliver, w)
        centre = np.stack([(xs + 0.5) * s, (ys + 0.5) * s], axis=1)
        bary = np.stack([_barycentrics(px[j], c[:1], c[1:])[0] for j, c in zip(k, centre)])
        bary = np.clip(bary, 0.0, None)
        bary /= bary.sum(axis=1, keepdims=True)
        means[~hit] = lookup(np.einsum("ni,nij->nj", bary, st_corners[k]))
    return texels, means


def _barycentrics(p: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """(n, 3) barycentrics of points (x, y) in the 2-D triangle p (3, 2)."""
    e0, e1 = p[1] - p[0], p[2] - p[0]
    det = e0[0] * e1[1] - e0[1] * e1[0]
    qx, qy = x - p[0, 0], y - p[0, 1]
    w1 = (qx * e1[1] - qy * e1[0]) / det
    w2 = (e0[0] * qy - e0[1] * qx) / det
    return np.stack([1 - w1 - w2, w1, w2], axis=1)


# --------------------------------------------------------------------------- the maps
def triangle_materials(meshes, materials):
    """[(path, Material, triangle ids)] for every bound material: a mesh's own, and its
    materialBind GeomSubsets' for the triangles of their faces."""
    out = []
    for i, prim in enumerate(meshes.prim_paths):
        mat = materials.get(prim)
        sel = meshes.tri_prim == i
        taken = np.zeros(len(meshes.triangles), bool)
        for subset, faces in getattr(materials, "subsets", {}).get(prim, ()):
            in_subset = sel & np.isin(meshes.tri_face, faces) & ~taken
            if in_subset.any() and materials.get(subset) is not None:
                out.append((subset, materials[subset], np.flatnonzero(in_subset)))
                taken |= in_subset
        rest = np.flatnonzero(sel & ~taken)
        if mat is not None and len(rest):
            out.append((prim, mat, rest))
    return out


#: The inputs evaluated per texel / pixel: (Material attribute, UsdPreviewSurface input).
TEXTURED_INPUTS = (("diffuse_color", "diffuseColor"), ("emissive_color", "emissiveColor"))


def textured_inputs(meshes, materials, stage, warnings: list[str], use: str, time=None):
    """Yield (input index, Material attribute, Texture, triangle ids, their corners' st
    (n, 3, 2)) for every textured diffuseColor / emissiveColor that can be evaluated per
    point; the others (UDIM sets, no st primvar) keep their mean colour, with a warning
    saying how they are `use`d ("baked", "rendered")."""
    for path, mat, tris in triangle_materials(meshes, materials):
        for k, (name, input_name) in enumerate(TEXTURED_INPUTS):
            tex = getattr(mat, name).texture
            if tex is None:
                continue
            if tex.udim_tiles:
                warnings.append(f"{path}: {input_name}: UDIM textures are {use} with their mean colour")
                continue
            prim = meshes.prim_paths[int(meshes.tri_prim[tris[0]])]
            st = corner_primvar(stage, prim, tex.uv_primvar, meshes.tri_corners[tris], meshes.tri_face[tris], time)
            if st is None:
                warnings.append(f"{prim}: primvars:{tex.uv_primvar}: missing or unusable, so {input_name} "
                                f"({tex.shader}) is {use} with its mean colour")
                continue
            yield k, name, tex, tris, st


def texel_material_maps(atlas, meshes, materials, stage, albedo: np.ndarray, emission: np.ndarray,
                        warnings: list[str], time=None):
    """Per-texel albedo and emission (H, W, 3): the per-triangle constants `albedo`,
    `emission` (T, 3) where the input is constant, the footprint mean of the texture
    where it is textured. Returns (albedo, emission, whether any input was textured)."""
    covered = atlas.covered
    owner = np.maximum(atlas.texel_triangle, 0)
    maps = {"diffuse_color": np.where(covered[..., None], albedo[owner], 0.0),
            "emissive_color": np.where(covered[..., None], emission[owner], 0.0)}
    flat_owner = atlas.texel_triangle.ravel()
    textured = False
    for _, name, tex, tris, st in textured_inputs(meshes, materials, stage, warnings, "baked", time):
        texels, means = texel_texture_mean(atlas, tex, st, tris)
        # a texel shared with another material's triangle keeps its owner's material
        mine = np.isin(flat_owner[texels], tris)
        maps[name].reshape(-1, 3)[texels[mine]] = means[mine]
        textured = True
    return maps["diffuse_color"], maps["emissive_color"], textured


# --------------------------------------------------------------------------- per-pixel lookups
_WRAP_CODES = {"black": "TEXTURE_WRAP_BLACK", "clamp": "TEXTURE_WRAP_CLAMP", "repeat": "TEXTURE_WRAP_REPEAT",
               "mirror": "TEXTURE_WRAP_MIRROR"}


@dataclass
class PackedTextures:
    """Textured albedo, emission, opacity and normal maps for per-pixel lookups on the GPU
    (glsl/include/material_texture.glsl): every texture's linear RGBA texels in one
    array, a MaterialTexture record each, and per triangle the record indices (T, 4)
    (albedo, emission, opacity, normal; -1 for a constant) and each corner's st for them,
    (T, 3, 2) each, with the texture's UsdTransform2d applied (it is affine, so
    interpolation commutes); `opacity` (T, 2) the constant opacity (rbvk.bake.opacity
    presence: a cutout's 0 or 1) and the opacity texture's opacityThreshold; `tangents`
    (T, 4) the normal map's tangent frame (`tangent_frames`; zeros without one)."""

    texels: np.ndarray  # (N, 4) float32
    records: np.ndarray  # MATERIAL_TEXTURE.dtype (K,)
    triangle_textures: np.ndarray  # (T, 4) int32
    albedo_st: np.ndarray  # (T, 3, 2) float32
    emission_st: np.ndarray
    opacity_st: np.ndarray
    opacity: np.ndarray  # (T, 2) float32
    normal_st: np.ndarray  # (T, 3, 2) float32
    tangents: np.ndarray  # (T, 4) float32

    @property
    def any(self) -> bool:
        return len(self.records) > 0


def record_of(texture, offset: int) -> np.ndarray:
    """The MaterialTexture record of `texture` whose texels start at `offset`."""
    from ..layouts import CONSTANTS, MATERIAL_TEXTURE

    h, w = texture_pixels(texture).shape[:2]
    r = MATERIAL_TEXTURE.zeros()
    r["offset"], r["width"], r["height"] = offset, w, h
    r["channel"] = -1 if texture.output == "rgb" else _OUTPUTS[texture.output]
    r["wrap_s"], r["wrap_t"] = CONSTANTS[_WRAP_CODES[texture.wrap_s]], CONSTANTS[_WRAP_CODES[texture.wrap_t]]
    r["scale"], r["bias"] = texture.scale, texture.bias
    return r


class TexturePack:
    """Textures for per-pixel lookups (glsl/include/material_texture.glsl): their linear
    RGBA texels in one array and a MaterialTexture record each, one per distinct
    texture output."""

    def __init__(self):
        self._texels, self._records, self._index, self._offset = [], [], {}, 0

    def add(self, texture) -> int:
        """The record index of `texture` (added the first time)."""
        key = (texture.file, texture.color_space, texture.output, texture.wrap_s, texture.wrap_t, texture.scale,
               texture.bias)
        if key not in self._index:
            pixels = texture_pixels(texture)
            self._records.append(record_of(texture, self._offset))
            self._texels.append(pixels.reshape(-1, 4))
            self._offset += pixels.shape[0] * pixels.shape[1]
            self._index[key] = len(self._records) - 1
        return self._index[key]

    def texels(self) -> np.ndarray:
        """(N, 4) float32."""
        return np.concatenate(self._texels).astype(np.float32) if self._texels else np.zeros((0, 4), np.float32)

    def records(self) -> np.ndarray:
        """MATERIAL_TEXTURE (K,)."""
        from ..layouts import MATERIAL_TEXTURE

        return np.concatenate([r[None] for r in self._records]) if self._records else MATERIAL_TEXTURE.zeros(0)


def pack_textures(meshes, materials, stage, warnings: list[str], time=None) -> PackedTextures:
    """PackedTextures of the scene's textured diffuseColor, emissiveColor and opacity
    inputs; an input that cannot be looked up per pixel (UDIM, no st) keeps its
    constant (opacity its mean), with a warning."""
    from .opacity import surface_presence

    n = len(meshes.triangles)
    refs = np.full((n, 4), -1, np.int32)
    sts = [np.zeros((n, 3, 2), np.float32) for _ in range(4)]
    pack = TexturePack()
    presence, textured = surface_presence(meshes, materials, stage, warnings, time)
    opacity = np.zeros((n, 2), np.float32)
    opacity[:, 0] = 1.0 if presence is None else presence
    for t in textured:
        opacity[t.triangles, 1] = t.threshold
    found = list(textured_inputs(meshes, materials, stage, warnings, "rendered", time))
    normals = list(normal_maps(meshes, materials, stage, warnings, time))
    for k, _, tex, tris, st in found + [(2, "opacity", t.texture, t.triangles, t.st) for t in textured] + normals:
        refs[tris, k] = pack.add(tex)
        sts[k][tris] = st if tex.uv_transform is None else tex.uv_transform.apply(st)
    tangents = np.zeros((n, 4), np.float32)
    for _, _, _, tris, _ in normals:
        tangents[tris] = tangent_frames(meshes.triangles[tris], sts[3][tris])
    return PackedTextures(pack.texels(), pack.records(), refs, sts[0], sts[1], sts[2], opacity, sts[3], tangents)


def normal_maps(meshes, materials, stage, warnings: list[str], time=None):
    """textured_inputs' tuples (index 3) of the UsdPreviewSurface normal maps the renderer
    can turn normals by (a UDIM set, or a mesh without the texture's st, keeps the face
    normal, with a warning)."""
    for path, mat, tris in triangle_materials(meshes, materials):
        tex = mat.normal.texture
        if tex is None:
            continue
        prim = meshes.prim_paths[int(meshes.tri_prim[tris[0]])]
        st = None if tex.udim_tiles else corner_primvar(stage, prim, tex.uv_primvar, meshes.tri_corners[tris],
                                                        meshes.tri_face[tris], time)
        if st is None:
            warnings.append(f"{prim}: {path}: inputs:normal: a UDIM set or no primvars:{tex.uv_primvar}: rendered "
                            "with the face normal")
            continue
        yield 3, "normal", tex, tris, st


def tangent_frames(triangles: np.ndarray, st: np.ndarray) -> np.ndarray:
    """(T, 4) per triangle the unit tangent along +s in the face's plane (xyz) and the
    handedness w = sign((N x T) . dP/dt), so that the bitangent along +t is w N x T:
    the tangent space of a normal map, x along s, y along t, z the face normal (the
    UsdPreviewSurface convention, st's origin at the lower left). Zero where st is degenerate."""
    tris, st = np.asarray(triangles, float), np.asarray(st, float)
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    d1, d2 = st[:, 1] - st[:, 0], st[:, 2] - st[:, 0]
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    ok = np.abs(det) > 1e-20
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    dp_ds = (e1 * d2[:, 1:] - e2 * d1[:, 1:]) * inv
    dp_dt = (e2 * d1[:, :1] - e1 * d2[:, :1]) * inv
    normal = np.cross(e1, e2)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    tangent = dp_ds - normal * np.einsum("ij,ij->i", dp_ds, normal)[:, None]
    length = np.linalg.norm(tangent, axis=1, keepdims=True)
    ok &= length[:, 0] > 1e-20
    tangent = np.where(ok[:, None], tangent / np.maximum(length, 1e-30), 0.0)
    w = np.where(np.einsum("ij,ij->i", np.cross(normal, tangent), dp_dt) < 0, -1.0, 1.0)
    return np.concatenate([tangent, np.where(ok, w, 0.0)[:, None]], axis=1).astype(np.float32)
