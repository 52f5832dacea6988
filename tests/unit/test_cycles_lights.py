"""bench_references.blender_lights: every UsdLux light as Blender 5.0.1 Cycles settings, which
cycles_bake.py sets in place of Blender's importer conversion (which takes no time sample
at the frame rbvk bakes, and gives a DistantLight's sun 4x its intensity).

Expected values are the spec's (docs/usd-conventions.md 3.2-3.3) worked by hand, with Cycles'
units as measured (BENCHMARKS section 32): with ``normalize`` on a light of strength S emits
S / (pi A) (A: its emitting area), a sun gives the irradiance S; Blender is Z-up, and its
importer turns a Y-up stage +90 degrees about X, (x, y, z) -> (x, -z, y)."""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_references import blender_lights  # noqa: E402

HEAD = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "%s"
)
"""


def prim(kind: str, name: str, *lines: str, schemas: str = "") -> str:
    return f'def {kind} "{name}" {schemas}\n{{\n' + "".join(f"    {line}\n" for line in lines) + "}\n"


SKY = (prim("DistantLight", "Sun", "float inputs:angle = 0.53", "float inputs:intensity = 3",
             "bool inputs:normalize = %s", "color3f inputs:color = (1, 0.95, 0.85)")
       + prim("DomeLight", "Sky", "float inputs:intensity = 0.25", "float inputs:exposure = 1",
              "color3f inputs:color = (0.6, 0.75, 1)"))


def convert(tmp_path, body: str, up: str = "Y", frame=None) -> dict:
    path = tmp_path / "lights.usda"
    path.write_text(HEAD % up + body)
    return blender_lights(path, frame)


def one(out: dict) -> dict:
    assert not out["unsupported"], out["unsupported"]
    (light,) = out["lights"]
    return light


def strength(light: dict) -> np.ndarray:
    """Blender's strength per channel: energy x colour."""
    return light["energy"] * np.array(light["color"])


def emits_towards(light: dict) -> np.ndarray:
    """Blender's emission direction (an area light's and a sun's local -Z) in Blender's axes."""
    m = np.array(light["matrix"])
    assert np.allclose(m[:3, :3].T @ m[:3, :3], np.eye(3), atol=1e-9) and np.linalg.det(m[:3, :3]) > 0
    return -m[:3, 2]


@pytest.mark.parametrize("normalize", [True, False])
def test_the_sun_is_its_spec_irradiance_and_the_dome_its_radiance(tmp_path, normalize):
    out = convert(tmp_path, SKY % ("1" if normalize else "0"))
    sun = one(out)
    # normalized: intensity is the illuminance; otherwise the radiance over a cone of
    # half-angle 0.265 degrees, whose irradiance is L pi sin^2(theta)
    cone = 1.0 if normalize else math.pi * math.sin(math.radians(0.53) / 2) ** 2
    assert sun["type"] == "SUN" and sun["name"] == "Sun"
    np.testing.assert_allclose(strength(sun), np.array([3, 2.85, 2.55]) * cone, rtol=1e-6)
    assert max(sun["color"]) == pytest.approx(1.0)
    assert sun["angle"] == pytest.approx(math.radians(0.53), rel=1e-6)  # Blender's angle is the diameter too
    assert out["dome"] == pytest.approx([0.6 * 0.5, 0.75 * 0.5, 1.0 * 0.5], rel=1e-6)  # 0.25 x 2^exposure
    assert out["kinds"] == ["distant", "dome"]


def test_an_unrotated_sun_travels_along_its_minus_z_in_blender_axes(tmp_path):
    """A light travels along its local -Z: in a Y-up stage that is Blender's +Y, (x, y, z) -> (x, -z, y)."""
    body = prim("DistantLight", "Sun", "float inputs:intensity = 1")
    np.testing.assert_allclose(emits_towards(one(convert(tmp_path, body))), [0, 1, 0], atol=1e-9)
    sun = one(convert(tmp_path, body, up="Z"))
    np.testing.assert_allclose(emits_towards(sun), [0, 0, -1], atol=1e-9)


RECT = prim(
    "RectLight", "Panel",
    "float inputs:width = 0.5",
    "float inputs:height = 0.3",
    "float inputs:intensity = 4",
    "float inputs:exposure = 1",
    "bool inputs:normalize = %s",
    "float inputs:diffuse = 0.5",
    "color3f inputs:color = (0.5, 1, 0.75)",
    "double3 xformOp:translate = (0.3, 1.2, -0.7)",
    "float xformOp:rotateX = -90",
    "float3 xformOp:scale = (%s)",
    'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX", "xformOp:scale"]')


@pytest.mark.parametrize("scale", ["2, 1.5, 1", "-2, 1.5, 1"])
@pytest.mark.parametrize("normalize", [True, False])
def test_a_rect_light_is_an_area_light_of_its_world_size(tmp_path, normalize, scale):
    light = one(convert(tmp_path, RECT % ("1" if normalize else "0", scale)))
    assert (light["type"], light["shape"]) == ("AREA", "RECTANGLE")
    assert (light["size"], light["size_y"]) == pytest.approx((1.0, 0.45), rel=1e-6)
    area = 1.0 * 0.45
    # L = intensity 2^exposure / (normalize ? area : 1) x colour; S = pi A L x diffuse
    radiance = 4 * 2 * np.array([0.5, 1, 0.75]) / (area if normalize else 1.0)
    np.testing.assert_allclose(strength(light), math.pi * area * radiance * 0.5, rtol=1e-6)
    m = np.array(light["matrix"])
    np.testing.assert_allclose(m[:3, 3], [0.3, 0.7, 1.2], atol=1e-9)  # (x, -z, y)
    # rotateX(-90) aims local -Z at USD -Y (down), Blender -Z; a mirrored X does not flip it
    np.testing.assert_allclose(emits_towards(light), [0, 0, -1], atol=1e-6)
    # the rect's edges: its width along X, its height along USD Z (Blender's Y)
    assert abs(m[0, 0]) == pytest.approx(1.0) and abs(m[1, 1]) == pytest.approx(1.0)


def test_a_normalized_light_keeps_its_power_whatever_its_size(tmp_path):
    """S = pi A L and L = I / A: a normalized area light's strength is pi I 2^exposure."""
    small = one(convert(tmp_path, RECT % ("1", "1, 1, 1")))
    large = one(convert(tmp_path, RECT % ("1", "3, 2, 1")))
    np.testing.assert_allclose(strength(small), strength(large), rtol=1e-6)
    np.testing.assert_allclose(strength(small), math.pi * 8 * np.array([0.5, 1, 0.75]) * 0.5, rtol=1e-6)


DISK = prim(
    "DiskLight", "Disk",
    "float inputs:radius = 0.25",
    "float inputs:intensity = 6",
    "bool inputs:enableColorTemperature = 1",
    "float inputs:colorTemperature = 4000",
    "float3 xformOp:scale = (%s)",
    'uniform token[] xformOpOrder = ["xformOp:scale"]')


def test_a_disk_light_is_a_disk_or_an_ellipse_of_its_world_diameters(tmp_path):
    from pxr import UsdLux

    tint = np.array(UsdLux.BlackbodyTemperatureAsRgb(4000.0)) / np.array(UsdLux.BlackbodyTemperatureAsRgb(6500.0))
    disk = one(convert(tmp_path, DISK % "2, 2, 2"))
    assert (disk["type"], disk["shape"], disk["size"]) == ("AREA", "DISK", pytest.approx(1.0))
    np.testing.assert_allclose(strength(disk), math.pi * (math.pi * 0.5 ** 2) * 6 * tint, rtol=1e-6)
    np.testing.assert_allclose(np.array(disk["color"]) / np.array(disk["color"])[0], tint / tint[0], rtol=1e-6)
    # unrotated, a Y-up stage's -Z is Blender's +Y
    np.testing.assert_allclose(emits_towards(disk), [0, 1, 0], atol=1e-9)
    ellipse = one(convert(tmp_path, DISK % "1.6, 0.8, 1"))
    assert ellipse["shape"] == "ELLIPSE"
    assert (ellipse["size"], ellipse["size_y"]) == pytest.approx((0.8, 0.4), rel=1e-6)
    np.testing.assert_allclose(strength(ellipse), math.pi * (math.pi * 0.4 * 0.2) * 6 * tint, rtol=1e-6)


SPHERE = prim(
    "SphereLight", "Bulb",
    "float inputs:radius = 0.1",
    "float inputs:intensity = 20",
    "bool inputs:normalize = %s",
    "bool treatAsPoint = %s",
    "double3 xformOp:translate = (1.2, 1.4, 0.12)",
    "float3 xformOp:scale = (%s)",
    'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]')


@pytest.mark.parametrize("normalize", [True, False])
def test_a_sphere_light_is_a_point_light_of_its_world_radius(tmp_path, normalize):
    light = one(convert(tmp_path, SPHERE % ("1" if normalize else "0", "0", "3, 3, 3")))
    r = 0.3
    assert light["type"] == "POINT" and light["radius"] == pytest.approx(r, rel=1e-6)
    # S = pi (4 pi r^2) L with L = 20 / (normalize ? 4 pi r^2 : 1)
    expect = math.pi * 20 if normalize else 4 * math.pi ** 2 * r * r * 20
    np.testing.assert_allclose(strength(light), [expect] * 3, rtol=1e-6)
    np.testing.assert_allclose(np.array(light["matrix"])[:3, 3], [1.2, -0.12, 1.4], atol=1e-9)
    # treatAsPoint: a point (radius 0) of the sphere's intensity pi r^2 L = S / (4 pi)
    point = one(convert(tmp_path, SPHERE % ("1" if normalize else "0", "1", "3, 3, 3")))
    assert point["radius"] == 0.0 and point["energy"] == pytest.approx(light["energy"], rel=1e-9)


def test_the_values_are_those_at_the_frame(tmp_path):
    """luxtest time-samples every parameter; the light is the frame's, not the Default's."""
    body = """
def SphereLight "Bulb"
{
    float inputs:radius.timeSamples = {0: 0.5, 1: 0.2}
    float inputs:intensity.timeSamples = {0: 100, 1: 20}
    float inputs:exposure.timeSamples = {0: 0, 1: 1}
    double3 xformOp:translate.timeSamples = {0: (0, 3, 0), 1: (-0.3, 0.9, 0.2)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}
"""
    light = one(convert(tmp_path, body, frame=1.0))
    assert light["radius"] == pytest.approx(0.2, rel=1e-6)
    assert light["energy"] == pytest.approx(4 * math.pi ** 2 * 0.04 * 20 * 2, rel=1e-6)
    np.testing.assert_allclose(np.array(light["matrix"])[:3, 3], [-0.3, -0.2, 0.9], atol=1e-9)
    early = one(convert(tmp_path, body, frame=0.0))
    assert early["radius"] == pytest.approx(0.5) and early["energy"] == pytest.approx(4 * math.pi ** 2 * 0.25 * 100)


@pytest.mark.parametrize("body, why", [
    (prim("CylinderLight", "Tube", "float inputs:radius = 0.1", "float inputs:length = 1"), "no cylinder"),
    (SPHERE % ("0", "0", "1, 2, 1"), "ellipsoid"),
    (prim("SphereLight", "Spot", "float inputs:radius = 0.1", "float inputs:shaping:cone:angle = 30",
          schemas='(prepend apiSchemas = ["ShapingAPI"])'), "ShapingAPI"),
    (prim("DistantLight", "Wide", "float inputs:angle = 200"), "180"),
    (prim("RectLight", "Sheared",
          "matrix4d xformOp:transform = ((1, 0, 0, 0), (0.5, 1, 0, 0), (0, 0, 1, 0), (0, 0, 0, 1))",
          'uniform token[] xformOpOrder = ["xformOp:transform"]'), "shears"),
])
def test_what_cycles_cannot_represent_is_listed_not_converted(tmp_path, body, why):
    out = convert(tmp_path, body + SKY % "1")
    assert [light["name"] for light in out["lights"]] == ["Sun"]
    (reason,) = out["unsupported"]
    assert why in reason
