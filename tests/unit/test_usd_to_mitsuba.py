"""The benchmark's USD -> Mitsuba 3 converter (benchmarks/references/usd_to_mitsuba.py).

The description is checked against values computed here from the authored attributes
(UsdLux radiance with exposure and normalize, the conformed horizontal fov); where a
Python with ``mitsuba`` exists (RBVK_MITSUBA_PYTHON, else .venv-mitsuba in the checkout)
Mitsuba itself must report the same fov and emitter radiance, and a render must show the
RectLight at its radiance exactly where the camera's projection puts it, and nothing
from its back.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from references.usd_to_mitsuba import describe_stage  # noqa: E402

STAGE = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def RectLight "Light"
{
    float inputs:width = 2
    float inputs:height = 1
    float inputs:intensity = 3
    float inputs:exposure = 1
    bool inputs:normalize = true
    color3f inputs:color = (1, 0.5, 0.25)
    float xformOp:rotateY = %(turn)s
    uniform token[] xformOpOrder = ["xformOp:rotateY"]
}
def Camera "Camera"
{
    float focalLength = 50
    float horizontalAperture = 36
    float verticalAperture = 24
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 0, 5)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""
WIDTH, HEIGHT = 60, 40


def _stage(tmp_path: Path, turn: float) -> Path:
    path = tmp_path / f"light_{int(turn)}.usda"
    path.write_text(STAGE % {"turn": turn})
    return path


def test_description_matches_the_authored_values(tmp_path):
    desc = describe_stage(_stage(tmp_path, 180), "/Camera", WIDTH, HEIGHT)
    (light,) = desc["lights"]
    # intensity 2^exposure / area (normalize) x colour
    np.testing.assert_allclose(light["radiance"], 3 * 2 / (2 * 1) * np.array([1, 0.5, 0.25]), rtol=1e-6)
    assert light["kind"] == "rect" and (light["width"], light["height"]) == (2, 1)
    np.testing.assert_allclose(light["axis"], [0, 0, 1], atol=1e-6)  # turned 180 degrees: emits towards +Z
    s = desc["sensor"]
    assert s["fov_x"] == pytest.approx(math.degrees(2 * math.atan(18 / 50)))
    assert s["fov_y"] == pytest.approx(math.degrees(2 * math.atan(12 / 50)))
    np.testing.assert_allclose(s["origin"], [0, 0, 5])
    np.testing.assert_allclose(s["forward"], [0, 0, -1], atol=1e-12)
    # a square image expands the vertical aperture: the horizontal fov stays
    square = describe_stage(_stage(tmp_path, 180), "/Camera", 40, 40)["sensor"]
    assert square["fov_x"] == pytest.approx(s["fov_x"]) and square["fov_y"] == pytest.approx(s["fov_x"])


def _mitsuba_python() -> Path:
    path = Path(os.environ.get("RBVK_MITSUBA_PYTHON") or ROOT / ".venv-mitsuba" / "bin" / "python")
    if not path.exists():
        pytest.skip(f"no Python with mitsuba at {path} (set RBVK_MITSUBA_PYTHON)")
    return path


def _inspect(tmp_path: Path, turn: float) -> dict:
    desc = describe_stage(_stage(tmp_path, turn), "/Camera", WIDTH, HEIGHT)
    desc_path = tmp_path / f"desc_{int(turn)}.json"
    desc_path.write_text(json.dumps(desc))
    out = subprocess.run([str(_mitsuba_python()), str(ROOT / "benchmarks" / "references" / "mitsuba_render.py"),
                          "inspect", str(desc_path), "--variant", "scalar_rgb", "--render-spp", "16"],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def test_mitsuba_sees_the_same_camera_and_light(tmp_path):
    seen = _inspect(tmp_path, 180)
    assert seen["x_fov"] == pytest.approx(math.degrees(2 * math.atan(18 / 50)), rel=1e-6)
    assert seen["film_size"] == [WIDTH, HEIGHT]
    radiance = 3 * np.array([1, 0.5, 0.25])
    (value,) = seen["emitters"].values()
    np.testing.assert_allclose(value, radiance, rtol=1e-6)
    image = np.asarray(seen["image"])
    # the 2 m x 1 m light 5 m away covers |x| < W/2 * (1/5) / (18/50) pixels from the centre
    half_w, half_h = WIDTH / 2 * 0.2 / 0.36, HEIGHT / 2 * 0.1 / 0.24
    cols, rows = np.arange(WIDTH) + 0.5 - WIDTH / 2, np.arange(HEIGHT) + 0.5 - HEIGHT / 2
    inside = (np.abs(rows)[:, None] < half_h - 0.5) & (np.abs(cols)[None, :] < half_w - 0.5)
    outside = (np.abs(rows)[:, None] > half_h + 0.5) | (np.abs(cols)[None, :] > half_w + 0.5)
    np.testing.assert_allclose(image[inside], np.broadcast_to(radiance, image[inside].shape), rtol=1e-5)
    assert np.all(image[outside] == 0)
    # turned away, the one-sided light shows nothing
    assert np.all(np.asarray(_inspect(tmp_path, 0)["image"]) == 0)


# STAGE with a DistantLight instead of its RectLight (same header and camera)
SUN = STAGE.split("def RectLight")[0] + """def DistantLight "Sun"
{
    float inputs:angle = 0.53
    float inputs:intensity = 3
    bool inputs:normalize = %(normalize)s
    color3f inputs:color = (1, 0.5, 0.25)
}
def Camera""" + STAGE.split("def Camera")[1]


@pytest.mark.parametrize("normalize", ["true", "false"])
def test_distant_light_with_an_angle_is_a_directional_light_of_its_irradiance(tmp_path, normalize):
    path = tmp_path / "sun.usda"
    path.write_text(SUN % {"normalize": normalize})
    desc = describe_stage(path, "/Camera", 8, 8)
    (light,) = desc["lights"]
    # the cone's irradiance on a facing surface: L pi sin^2(angle / 2); normalized, L = intensity / that
    cone = math.pi * math.sin(math.radians(0.53) / 2) ** 2
    expected = 3 * np.array([1, 0.5, 0.25]) * (1.0 if normalize == "true" else cone)
    np.testing.assert_allclose(light["irradiance"], expected, rtol=1e-5)
    assert any("no penumbra" in w for w in desc["warnings"])
    wide = SUN.replace("0.53", "20")
    path.write_text(wide % {"normalize": normalize})
    with pytest.raises(NotImplementedError):
        describe_stage(path, "/Camera", 8, 8)
