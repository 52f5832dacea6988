"""Spherical-harmonics light maps: coefficient names, what the layer says about them, and
which order each material needs (`--sh auto`).

Basis: the seed's real SH (glsl/include/sh.glsl), Sloan order l(l+1)+m, world axes as
authored, signs of Ramamoorthi & Hanrahan 2001. A texel's coefficient c_lm is the plain
projection of the radiance incident on its front side, int L(w) Y_lm(w) dw (W m^-2 per
unit Y, from UsdLux radiance in W m^-2 sr^-1), and the irradiance it gives a normal n is
the cosine-lobe convolution E(n) = sum_lm A_l c_lm Y_lm(n), A_0 = pi, A_1 = 2 pi / 3,
A_2 = pi / 4.

Truncation error, for the worst lighting (a sun; per unit sun irradiance, n.l = cos t):
L1 reconstructs 1/4 + cos t / 2: off by up to 0.25 (at the terminator and facing the sun);
L2 reconstructs 3/32 + cos t / 2 + 15/32 cos^2 t: off by at most 3/32 = 0.094 (at the
terminator), +1/16 facing the sun, and rings down to -0.040 behind it (Ramamoorthi &
Hanrahan's 9 % bound). Smooth lighting (a sky, bounce light) is far better.
"""
from __future__ import annotations

import numpy as np

SH_NAMES = ("L00", "L1m1", "L10", "L11", "L2m2", "L2m1", "L20", "L21", "L22")
SH_BASIS = ("real SH (the seed's Y_lm, signs of Ramamoorthi & Hanrahan 2001), Sloan order l(l+1)+m: "
            "Y00 = 0.282095, Y1-1 = 0.488603 y, Y10 = 0.488603 z, Y11 = 0.488603 x, "
            "Y2-2 = 1.092548 xy, Y2-1 = 1.092548 yz, Y20 = 0.315392 (3 z^2 - 1), Y21 = 1.092548 xz, "
            "Y22 = 0.546274 (x^2 - y^2), in the stage's world axes as authored")
SH_NORMALISATION = ("c_lm = integral of incident radiance L(w) Y_lm(w) dw over the sphere (only the texel's "
                    "front hemisphere receives); irradiance for a normal n: E(n) = sum A_l c_lm Y_lm(n) with "
                    "A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4 (Ramamoorthi & Hanrahan 2001)")
SH_UNITS = "W m^-2 (UsdLux radiance W m^-2 sr^-1 integrated over steradians) per unit basis function"

#: Roughness at and above which a normal-mapped material gets L1 instead of L2.
#: A GGX lobe of alpha = roughness^2 (UsdPreviewSurface squares it) is about a Phong
#: lobe of exponent s = 2 / alpha^2 - 2 (Walter et al. 2007), whose SH band-l attenuation
#: is about exp(-l^2 / (2 s)) (Ramamoorthi & Hanrahan 2001). Dropping band 2 (L1) costs
#: no more than it does for the diffuse cosine lobe, whose band 2 is attenuated to
#: A_2 / A_0 = 1/4, when exp(-2 / s) <= 1/4: s <= 2 / ln 4, roughness >= this.
L1_MIN_ROUGHNESS = float((2.0 / (2.0 / np.log(4.0) + 2.0)) ** 0.25)

SH_ORDER_RULE = (f"--sh auto, per material: L0 (irradiance only) without a normal map (the texel's own normal "
                 f"is the only one used); with a normal map, L1 where roughness >= {L1_MIN_ROUGHNESS:.2f} (a lobe "
                 "that blurs band 2 as much as the diffuse cosine lobe: L1 keeps the light's dominant "
                 "direction, worst case 25 % irradiance error under a sun), else L2 (worst case 9.4 %); a "
                 "textured roughness counts as low (L2). The atlas holds the highest order any mesh needs; each "
                 "mesh's texels receive, and the mesh names, the coefficient maps of its own order only "
                 "(rbvk:lightmap:shOrder; the others stay zero)")


#: Cosine-lobe convolution A_l of each coefficient, in Sloan order.
COSINE_LOBE = np.array([np.pi] + [2 * np.pi / 3] * 3 + [np.pi / 4] * 5)


def sh_basis(w: np.ndarray) -> np.ndarray:
    """(..., 9) basis functions at unit directions w (..., 3), as glsl/include/sh.glsl."""
    x, y, z = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y,
                     1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)],
                    axis=-1)


def irradiance(c: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """E(n) = sum_k A_k c_k Y_k(n) of coefficients c (..., K, channels) at normals (..., 3)."""
    k = c.shape[-2]
    return np.einsum("...k,...kc->...c", sh_basis(normals)[..., :k] * COSINE_LOBE[:k], c)


def coefficients(order: int) -> int:
    return (int(order) + 1) ** 2


def material_sh_order(material) -> int:
    """The order `--sh auto` gives a UsdPreviewSurface material (SH_ORDER_RULE)."""
    if material is None or not material.normal.is_textured:
        return 0
    if material.roughness.is_textured:
        return 2
    return 1 if float(np.asarray(material.roughness.value, float).ravel()[0]) >= L1_MIN_ROUGHNESS else 2


def mesh_sh_orders(prim_paths, materials, option: str) -> dict[str, int]:
    """Per mesh prim, the SH order of its light maps for `--sh 0|1|2|auto`."""
    if option != "auto":
        return {prim: int(option) for prim in prim_paths}
    return {prim: material_sh_order(materials.get(prim)) for prim in prim_paths}


def triangle_sh_orders(scene, option: str) -> np.ndarray:
    """(T,) the SH order of each triangle's mesh (a bake Scene)."""
    orders = mesh_sh_orders(scene.meshes.prim_paths, scene.materials, option)
    return np.array([orders[p] for p in scene.meshes.prim_paths] or [0], int)[scene.meshes.tri_prim]


def layer_data(order: int, option: str) -> dict:
    """The SH part of the layer's customLayerData for a bake of highest order `order`."""
    if order == 0:
        return {"shBasis": "L0 only (irradiance)", "shOrder": 0, "shOrderRule": SH_ORDER_RULE if option == "auto"
                else "--sh 0"}
    return {"shBasis": SH_BASIS, "shOrder": order, "shCoefficients": " ".join(SH_NAMES[:coefficients(order)]),
            "shNormalisation": SH_NORMALISATION, "shUnits": SH_UNITS,
            "shOrderRule": SH_ORDER_RULE if option == "auto" else f"--sh {option}: every mesh"}
