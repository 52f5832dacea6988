"""Opacity of surfaces for the bake: constant, or a UsdUVTexture looked up per point.

UsdPreviewSurface ``opacity`` with ``opacityThreshold`` (docs/spec_usdpreviewsurface.rst):
a threshold > 0 is a **cutout** ("opacity values less than the opacityThreshold will not
be rendered": foliage cards), else the surface is partly transparent, which the bake
models as **stochastic transparency** (a surface of opacity a is present with
probability a; rbvk.bake.solver). Per triangle (`surface_presence`) this is the
probability a ray meets it; an opacity texture is also evaluated per point:

* **per fragment** (GPU): the bundles and the area lights' cube shadow maps look the
  texture up at each fragment's st (glsl/include/opacity_texture.glsl) and keep or drop
  the fragment: a cutout where opacity >= threshold, else with probability = opacity.
  `pack_opacity` gives their buffers; a scene without opacity textures gets none of
  this (the constant variants, or the plain ones when all is opaque);
* **per texel** (`texel_presence`): the fraction of a light-map texel's footprint that is
  present, the mean over its sub-samples (as rbvk.bake.texel_materials filters colours)
  of [opacity >= threshold] for a cutout, of opacity otherwise. The solver normalises the
  texel's gathered light by it (hits arrive only where present), and a texel with none
  present (under a cut-away region) is invalid: no deposits, no direct light, filled
  from its valid neighbours (rbvk.bake.texel_validity.fill_invalid).

Opacity textures are read raw (no sRGB decoding: a `sourceColorSpace` of ``auto``
would decode the r channel of an 8-bit RGB image, but opacity is not a colour); an
authored ``sRGB`` is honoured. UDIM sets and meshes without the reader's st primvar
keep the texture's mean (per triangle), with a warning.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .texel_materials import (TexturePack, corner_primvar, texel_texture_mean, texture_pixels,
                              triangle_materials, _OUTPUTS)


@dataclass
class TexturedOpacity:
    """An opacity texture looked up per point on `triangles` (scene ids), with their
    corners' st (n, 3, 2) of its primvar (its UsdTransform2d not yet applied)."""

    path: str  # the mesh or GeomSubset bound to the material
    texture: object  # usd_io.materials.Texture, colour space resolved for opacity
    threshold: float  # opacityThreshold: > 0 a cutout
    triangles: np.ndarray
    st: np.ndarray

    def presence(self, opacity: np.ndarray) -> np.ndarray:
        """Presence of points of the given opacity: a cutout's 0 / 1, else opacity in [0, 1]."""
        if self.threshold > 0:
            return (opacity >= self.threshold).astype(float)
        return np.clip(opacity, 0.0, 1.0)


def opacity_texture(texture):
    """`texture` read as opacity: raw, unless sRGB is authored."""
    return texture if texture.source_color_space == "sRGB" else replace(texture, color_space="raw")


def texel_opacities(texture) -> np.ndarray:
    """(h * w,) the opacity a texture output gives at its texel centres."""
    values = texture_pixels(texture).reshape(-1, 4) * np.asarray(texture.scale) + np.asarray(texture.bias)
    return values[:, 0] if texture.output == "rgb" else values[:, _OUTPUTS[texture.output]]


def surface_presence(meshes, materials, stage, warnings: list[str], time=None):
    """(presence (T,) or None, [TexturedOpacity]): per triangle the probability that a ray
    meets it (a constant opacity a; a cutout's 1 where a >= threshold, else 0; a
    texture's mean presence over its texels), None when every surface is opaque (the
    bake then models no transparency at all); and the opacity textures the GPU and the
    texels evaluate per point."""
    presence = np.ones(len(meshes.triangles))
    textured = []
    for path, mat, tris in triangle_materials(meshes, materials):
        if not mat.opacity.is_textured:
            a = min(max(float(np.asarray(mat.opacity.value, float).reshape(-1)[0]), 0.0), 1.0)
            presence[tris] = (1.0 if a >= mat.opacity_threshold else 0.0) if mat.cutout else a
            continue
        tex = opacity_texture(mat.opacity.texture)
        st = None
        prim = meshes.prim_paths[int(meshes.tri_prim[tris[0]])]
        if tex.udim_tiles:
            warnings.append(f"{path}: opacity: a UDIM texture ({tex.shader}) is baked with its mean over its tiles")
        else:
            st = corner_primvar(stage, prim, tex.uv_primvar, meshes.tri_corners[tris], meshes.tri_face[tris], time)
            if st is None:
                warnings.append(f"{prim}: primvars:{tex.uv_primvar}: missing or unusable, so opacity "
                                f"({tex.shader}) is baked with its texture's mean")
        found = TexturedOpacity(path, tex, float(mat.opacity_threshold), tris, st)
        try:
            tiles = [replace(tex, file=f) for f in tex.udim_tiles] or [tex]
            presence[tris] = float(np.mean([found.presence(texel_opacities(tile)).mean() for tile in tiles]))
        except OSError:  # unreadable: the UsdPreviewSurface fallback
            warnings.append(f"{path}: opacity: {tex.file} cannot be read; the fallback opacity is used")
            presence[tris] = float(found.presence(np.asarray([float(mat.opacity.value)])).mean())
            continue
        if st is not None:
            textured.append(found)
    if np.all(presence == 1.0) and not textured:
        return None, []
    return presence, textured


@dataclass
class OpacityTextures:
    """GPU buffers' contents for per-fragment opacity (rbvk.layouts OPACITY_TRIANGLE,
    MATERIAL_TEXTURE): per triangle its texture record (-1: constant) and threshold and
    its corners' st (UsdTransform2d applied: it is affine, so interpolation commutes),
    every texture's RGBA texels in one array, and a record per texture."""

    triangles: np.ndarray  # OPACITY_TRIANGLE (T,)
    texels: np.ndarray  # (N, 4) float32
    textures: np.ndarray  # MATERIAL_TEXTURE (K,)


def pack_opacity(textured: list[TexturedOpacity], triangle_count: int) -> OpacityTextures | None:
    """OpacityTextures of the per-point opacity textures; None without any."""
    from ..layouts import OPACITY_TRIANGLE

    if not textured:
        return None
    rows = OPACITY_TRIANGLE.zeros(triangle_count)
    rows["texture"] = -1
    pack = TexturePack()
    for t in textured:
        tex = t.texture
        st = t.st if tex.uv_transform is None else tex.uv_transform.apply(t.st)
        rows["texture"][t.triangles] = pack.add(tex)
        rows["threshold"][t.triangles] = t.threshold
        for k in range(3):
            rows[f"st{k}"][t.triangles] = st[:, k]
    return OpacityTextures(rows, pack.texels(), pack.records())


def texel_presence(atlas, presence: np.ndarray | None, textured: list[TexturedOpacity]) -> np.ndarray | None:
    """(H, W) fraction of each covered texel's footprint that is present: the per-triangle
    presence of its owner, or where the owner has an opacity texture the footprint mean
    of the points' presence; None when every surface is opaque."""
    if presence is None:
        return None
    owner = atlas.texel_triangle
    out = np.where(atlas.covered, np.asarray(presence, float)[np.maximum(owner, 0)], 0.0)
    for t in textured:
        texels, means = texel_texture_mean(atlas, t.texture, t.st, t.triangles, transform=t.presence)
        mine = np.isin(owner.ravel()[texels], t.triangles)  # a shared texel keeps its owner's material
        out.reshape(-1)[texels[mine]] = means[mine, 0]
    return out
