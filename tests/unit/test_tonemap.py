"""The numpy display transforms (rbvk.render.tonemap) against hand-computed values."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.render.tonemap import srgb_encode, tonemap


def test_clamp_is_the_identity_on_the_unit_interval():
    x = np.linspace(-1, 3, 9)
    np.testing.assert_array_equal(tonemap(x, "clamp"), np.clip(x, 0, 1))


def test_aces_values_and_shape():
    # Narkowicz's fit with the 0.6 input scale, evaluated by hand: 0.18 -> 0.1401
    assert tonemap(np.array(0.18), "aces") == pytest.approx(0.032517 / 0.232063, rel=1e-4)
    assert tonemap(np.array(0.0), "aces") == 0.0
    x = np.geomspace(1e-4, 1e3, 200)
    y = tonemap(x, "aces")
    assert np.all(np.diff(y) >= 0) and y[-1] == 1.0 and y[0] > 0
    assert tonemap(np.array(-1.0), "aces") == 0.0


def test_srgb_encoding_breakpoints():
    np.testing.assert_allclose(srgb_encode(np.array([0.0, 0.0031308, 0.5, 1.0, 2.0])),
                               [0.0, 0.0031308 * 12.92, 1.055 * 0.5 ** (1 / 2.4) - 0.055, 1.0, 1.0], rtol=1e-6)


def test_unknown_operator_is_refused():
    with pytest.raises(ValueError, match="tone map"):
        tonemap(np.zeros(3), "filmic")


def test_offline_png_goes_through_the_display_transform(tmp_path):
    import OpenImageIO as oiio

    from rbvk.render.offline import write_image

    linear = np.linspace(0, 4, 48).reshape(4, 4, 3)
    for op in ("clamp", "aces"):
        write_image(tmp_path / f"{op}.png", np.concatenate([linear, np.ones((4, 4, 1))], axis=2), op)
        pixels = oiio.ImageInput.open(str(tmp_path / f"{op}.png")).read_image("uint8")
        np.testing.assert_allclose(pixels[..., :3], np.round(srgb_encode(tonemap(linear, op)) * 255), atol=0)
