"""The `--sh auto` rule and the SH bookkeeping, without a GPU."""
from __future__ import annotations

import numpy as np

from rbvk.bake.sh_maps import L1_MIN_ROUGHNESS, SH_NAMES, coefficients, layer_data, material_sh_order
from rbvk.usd_io.materials import Material, MaterialInput, Texture


def test_l1_threshold_is_where_band_2_is_attenuated_as_the_cosine_lobe_does():
    """Phong-equivalent exponent s = 2 / alpha^2 - 2 of alpha = roughness^2: at the
    threshold exp(-2^2 / (2 s)) equals A_2 / A_0 = (pi / 4) / pi."""
    alpha = L1_MIN_ROUGHNESS ** 2
    s = 2 / alpha ** 2 - 2
    assert abs(np.exp(-4 / (2 * s)) - 0.25) < 1e-12


def _material(roughness, normal_mapped: bool, rough_textured: bool = False) -> Material:
    tex = Texture("/x.exr", "./x.exr", "raw", "raw", "rgb")
    return Material(roughness=MaterialInput(roughness, tex if rough_textured else None),
                    normal=MaterialInput((0.0, 0.0, 1.0), tex if normal_mapped else None))


def test_auto_order_per_material():
    assert material_sh_order(None) == 0
    assert material_sh_order(_material(0.1, False)) == 0
    assert material_sh_order(_material(0.1, True)) == 2
    assert material_sh_order(_material(L1_MIN_ROUGHNESS, True)) == 1
    assert material_sh_order(_material(1.0, True)) == 1
    assert material_sh_order(_material(1.0, True, rough_textured=True)) == 2


def test_coefficient_names_and_layer_data():
    assert [coefficients(o) for o in (0, 1, 2)] == [1, 4, 9]
    assert SH_NAMES[:4] == ("L00", "L1m1", "L10", "L11") and len(SH_NAMES) == 9
    assert layer_data(0, "0")["shBasis"].startswith("L0 only")
    assert layer_data(1, "1")["shCoefficients"] == "L00 L1m1 L10 L11"
    assert "per material" in layer_data(2, "auto")["shOrderRule"]


def test_numpy_basis_is_orthonormal_and_convolves_a_sun_to_the_l2_kernel():
    """sh_basis: int Y_i Y_j dw = delta_ij (midpoint quadrature over the sphere), and the
    irradiance of a sun's coefficients E Y(l) is E (3/32 + t/2 + 15/32 t^2), t = n.l."""
    from rbvk.bake.sh_maps import irradiance, sh_basis

    n = 400
    ct, ph = np.meshgrid(1 - 2 * (np.arange(n) + 0.5) / n, (np.arange(2 * n) + 0.5) * np.pi / n, indexing="ij")
    st = np.sqrt(1 - ct ** 2)
    w = np.stack([st * np.cos(ph), st * np.sin(ph), ct], axis=-1).reshape(-1, 3)
    y = sh_basis(w)
    np.testing.assert_allclose(y.T @ y * (4 * np.pi / len(w)), np.eye(9), atol=1e-4)
    sun = np.array([0.6, 0.0, 0.8])
    e = irradiance((2.0 * sh_basis(sun))[:, None], w)[:, 0]
    t = w @ sun
    np.testing.assert_allclose(e, 2.0 * (3 / 32 + t / 2 + 15 / 32 * t * t), atol=1e-5)
