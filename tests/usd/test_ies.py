"""IES LM-63 profiles (usd_io.ies) and the ShapingAPI's ies:* inputs (usd_io.lights):
the parser against the tables the tests write (every LM-63 type C symmetry, against an
independent unfolding of the written half or quadrant), its errors, the profile's power
against brute-force quadrature, angleScale moving a feature where the schema's formula
says, normalize keeping a point light's total power, and the azimuth convention."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.usd_io.common import SceneError
from rbvk.usd_io.ies import IesError, load_ies, parse_ies
from rbvk.usd_io.lights import load_lights
from tests.usd.ies_files import downlight, ies_text, write_ies

RNG = np.random.default_rng(7)


def bilinear(vertical, horizontal, candela, v, h):
    """Independent reference: np.interp along the vertical angle on each written row,
    then along the horizontal angle between rows (v, h scalars, inside the table)."""
    per_row = np.array([np.interp(v, vertical, row) for row in candela])
    return float(np.interp(h, horizontal, per_row)) if len(horizontal) > 1 else float(per_row[0])


def test_full_table_round_trips_with_the_multiplier_and_ballast_factor():
    vertical = np.array([0, 5, 12.5, 30, 60, 90, 135, 180.0])
    horizontal = np.array([0, 30, 90, 150, 200, 270, 330, 360.0])
    candela = RNG.uniform(0, 100, (8, 8))
    candela[-1] = candela[0]
    p = parse_ies(ies_text(vertical, horizontal, candela, multiplier=2.5, ballast=0.8))
    np.testing.assert_array_equal(p.vertical, vertical)
    np.testing.assert_array_equal(p.horizontal, horizontal)
    np.testing.assert_allclose(p.candela, candela * 2.0, rtol=1e-8)
    for v, h in RNG.uniform([0, 0], [180, 360], (50, 2)):
        assert p.candela_at(v, h) == pytest.approx(2.0 * bilinear(vertical, horizontal, candela, v, h), rel=1e-7)


def _unfold(kind: str, h: np.ndarray) -> np.ndarray:
    """The written horizontal angle that LM-63's symmetry `kind` makes equal to h."""
    h = np.mod(h, 360.0)
    if kind == "rotational":
        return np.zeros_like(h)
    if kind == "quadrant":  # mirror planes 0-180 and 90-270
        h1 = np.where(h > 180, 360 - h, h)
        return np.where(h1 > 90, 180 - h1, h1)
    if kind == "bilateral":  # mirror plane 0-180
        return np.where(h > 180, 360 - h, h)
    if kind == "bilateral 90-270":  # mirror plane 90-270: I(h) = I(180 - h)
        return np.where(h < 90, 180 - h, np.where(h > 270, 540 - h, h))
    return h


@pytest.mark.parametrize("kind, written", [
    ("rotational", [0.0]),
    ("quadrant", [0, 20, 45, 70, 90.0]),
    ("bilateral", [0, 15, 60, 100, 180.0]),
    ("bilateral 90-270", [90, 120, 180, 200, 270.0]),
    ("full, short of 360", [0, 50, 120, 200, 300.0]),
])
def test_horizontal_symmetries_unfold_to_the_whole_turn(kind, written):
    vertical = np.array([0, 20, 45, 90, 120, 180.0])
    written = np.array(written)
    candela = RNG.uniform(1, 50, (len(written), len(vertical)))
    p = parse_ies(ies_text(vertical, written, candela))
    assert p.horizontal[0] == 0 and p.horizontal[-1] == 360 and np.all(np.diff(p.horizontal) > 0)
    v = RNG.uniform(0, 180, 400)
    h = RNG.uniform(0, 360, 400)
    got = p.candela_at(v, h)
    if kind == "full, short of 360":  # wraps from its last angle round to the 0 plane
        ext_h, ext_c = np.append(written, 360.0), np.vstack([candela, candela[:1]])
        want = [bilinear(vertical, ext_h, ext_c, a, b) for a, b in zip(v, h)]
    else:
        want = [bilinear(vertical, written, candela, a, b) for a, b in zip(v, _unfold(kind, h))]
    np.testing.assert_allclose(got, want, rtol=1e-7)  # the file holds 9 digits


def test_half_vertical_ranges_emit_nothing_in_the_other_hemisphere():
    down = parse_ies(ies_text([0, 45, 90], [0], [[10, 8, 3]]))
    assert down.candela_at(90, 0) == 3 and down.candela_at(90.01, 0) == 0 and down.candela_at(170, 40) == 0
    up = parse_ies(ies_text([90, 135, 180], [0], [[2, 8, 10]]))
    assert up.candela_at(89.99, 0) == 0 and up.candela_at(180, 0) == 10 and up.candela_at(112.5, 77) == 5


@pytest.mark.parametrize("text, needle", [
    (ies_text([0, 90], [0], [[1, 1]], tilt="INCLUDE"), "TILT=INCLUDE is not supported"),
    (ies_text([0, 90], [0], [[1, 1]], kind=2), "photometric type B is not supported"),
    (ies_text([0, 90], [0], [[1, 1]], kind=3), "photometric type A is not supported"),
    (ies_text([0, 90], [0], [[1, 1]]).rsplit(" ", 1)[0], "need 18 numbers after TILT, the file has 17"),
    (ies_text([0, 90], [0], [[1, 1]]) + "4\n", "1 numbers more than"),
    (ies_text([0, 60, 50, 90], [0], [[1, 1, 1, 1]]), "strictly increasing"),
    (ies_text([0, 60], [0], [[1, 1]]), "vertical angles 0..60: type C needs 0..90, 90..180 or 0..180"),
    (ies_text([0, 90], [10, 90], [[1, 1], [1, 1]]), "horizontal angles 10..90"),
    (ies_text([0, 90], [0, 120], [[1, 1], [1, 1]]), "horizontal angles 0..120"),
    (ies_text([0, 90], [0], [[1, -1]]), "negative candela"),
    (ies_text([0, 90], [0], [[1, 1]]).replace("1 -1 1", "1 -1 x"), "non-numeric"),
    ("IESNA:LM-63-2002\n[TEST] no tilt\n", "no TILT= line"),
    ("hello\n", "not an IES LM-63 file"),
    ("", "empty file"),
])
def test_malformed_files_say_what_is_wrong(text, needle):
    with pytest.raises(IesError, match=".*") as info:
        parse_ies(text)
    assert needle in str(info.value), str(info.value)


def test_the_mean_intensity_is_the_integral_over_the_sphere_by_4_pi():
    # constant over the sphere: exactly the constant; over one hemisphere: half of it
    assert parse_ies(ies_text([0, 90, 180], [0], [[7, 7, 7]])).mean_intensity() == pytest.approx(7, rel=1e-12)
    assert parse_ies(ies_text([0, 30, 90], [0], [[7, 7, 7]])).mean_intensity() == pytest.approx(3.5, rel=1e-12)
    # an irregular table against a brute-force midpoint rule over (theta, phi)
    p = parse_ies(ies_text(*downlight(n_h=7, top=90)))
    n = 1200
    theta = (np.arange(n) + 0.5) * (math.pi / n)
    phi = (np.arange(2 * n) + 0.5) * (math.pi / n)
    t, f = np.meshgrid(theta, phi, indexing="ij")
    values = p.candela_at(np.degrees(t), np.degrees(f)) * np.sin(t)
    brute = values.sum() * (math.pi / n) ** 2 / (4 * math.pi)
    assert p.mean_intensity() == pytest.approx(brute, rel=2e-3)  # the jump at 90 degrees limits the midpoint rule


LIGHT = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)
def SphereLight "L" (
    prepend apiSchemas = ["ShapingAPI"]
)
{{
    float inputs:intensity = 3
    float inputs:radius = 0.1
    bool treatAsPoint = 1
    float inputs:shaping:cone:angle = 180
    asset inputs:shaping:ies:file = @{file}@
    float inputs:shaping:ies:angleScale = {scale}
    bool inputs:shaping:ies:normalize = {normalize}
    float3 xformOp:rotateXYZ = ({rx}, {ry}, {rz})
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
"""


def light_with(tmp_path, profile, scale=0.0, normalize=0, rotate=(0, 0, 0), file="p.ies"):
    write_ies(tmp_path / "p.ies", *profile)
    path = tmp_path / "light.usda"
    path.write_text(LIGHT.format(file=file, scale=scale, normalize=normalize, rx=rotate[0], ry=rotate[1],
                                 rz=rotate[2]))
    return path


def world(light, vertical_deg, horizontal_deg):
    """World emission direction at (vertical, horizontal) angles by the documented
    convention: the reversed direction's polar angles in the light's frame."""
    t, f = np.radians(vertical_deg), np.radians(horizontal_deg)
    towards_light = np.stack([np.sin(t) * np.cos(f), np.sin(t) * np.sin(f), np.cos(t)], axis=-1)
    return -towards_light @ np.stack([light.frame[0], light.frame[1], -light.frame[2]])


def test_azimuth_zero_is_along_local_minus_x_and_ninety_along_minus_y(tmp_path):
    """A lobe only in the 90 degree plane: it lights along the light's rotated local -Y,
    nothing along +Y or +-X (hdEmbree's convention, see IesShaping)."""
    vertical = [0, 30, 45, 60, 90, 180]
    horizontal = [0, 45, 90, 135, 180, 225, 270, 315, 360]
    candela = np.zeros((9, 6))
    candela[2, 2] = 50.0
    light = load_lights(light_with(tmp_path, (vertical, horizontal, candela), rotate=(20, -35, 70)))[0]
    s = math.sqrt(0.5)
    local = {"-Y": (0, -s, -s), "+Y": (0, s, -s), "-X": (-s, 0, -s), "+X": (s, 0, -s)}
    lin = light.linear / np.linalg.norm(light.linear, axis=1, keepdims=True)
    f = {k: light.shaping_factor(np.array(v) @ lin)[0] for k, v in local.items()}
    assert f["-Y"] == pytest.approx(50.0) and f["+Y"] == f["-X"] == f["+X"] == 0.0, f
    np.testing.assert_allclose(light.shaping_factor(world(light, 45, 90))[0], 50.0)


@pytest.mark.parametrize("scale", [0.5, 0.8, 1.6, -0.5, -1.4])
def test_angle_scale_moves_a_feature_as_the_schema_formula_says(tmp_path, scale):
    """A profile bright up to 30 degrees (for a negative scale: from 150 on), then dark:
    after angleScale s the edge sits at theta_light = 30 s (s > 0), or where
    (theta - 180) / -s + 180 = 150, i.e. theta = 180 - 30 |s| (s < 0)."""
    vertical = [0, 29.9, 30.1, 149.9, 150.1, 180] if scale < 0 else [0, 29.9, 30.1, 180]
    row = [0, 0, 0, 0, 10, 10] if scale < 0 else [10, 10, 0, 0]
    light = load_lights(light_with(tmp_path, (vertical, [0], [row]), scale=scale))[0]
    edge = 30 * scale if scale > 0 else 180 - 30 * abs(scale)
    bright_side = -1 if scale > 0 else 1
    for h in (0, 100, 250):
        inside = light.shaping_factor(world(light, edge + bright_side * 0.5, h))[0]
        outside = light.shaping_factor(world(light, edge - bright_side * 0.5, h))[0]
        assert inside == pytest.approx(10) and outside == pytest.approx(0), (scale, inside, outside)
    # the formula itself, as the schema writes it (then clamped to [0, pi])
    t = np.radians(np.linspace(0, 180, 19))
    want = t / scale if scale > 0 else (t - math.pi) / -scale + math.pi
    np.testing.assert_allclose(light.shaping.ies.profile_angle(t), np.clip(want, 0, math.pi))


def test_normalize_keeps_a_point_lights_total_power(tmp_path):
    """Sum of the treatAsPoint intensity over the sphere (midpoint quadrature) with the
    normalized profile equals the unshaped light's 4 pi I; unnormalized it is the
    profile's mean intensity times that."""
    profile = downlight(n_h=5, top=90)
    plain = load_lights(light_with(tmp_path, profile, rotate=(-90, 10, 0)))[0]
    n = 720
    t = (np.arange(n) + 0.5) * (math.pi / n)
    f = (np.arange(2 * n) + 0.5) * (math.pi / n)
    tt, ff = np.meshgrid(t, f, indexing="ij")
    dirs = np.stack([np.sin(tt) * np.cos(ff), np.sin(tt) * np.sin(ff), np.cos(tt)], axis=-1).reshape(-1, 3)
    solid = (np.sin(tt) * (math.pi / n) ** 2).reshape(-1)
    unshaped = 4 * math.pi * math.pi * 0.1 ** 2 * 3
    mean = plain.shaping.ies.profile.mean_intensity()
    power = (plain.point_intensity(dirs)[:, 0] * solid).sum()
    assert power == pytest.approx(unshaped * mean, rel=3e-3)
    normalized = load_lights(light_with(tmp_path, profile, normalize=1, rotate=(-90, 10, 0)))[0]
    power = (normalized.point_intensity(dirs)[:, 0] * solid).sum()
    assert power == pytest.approx(unshaped, rel=3e-3)


def test_unusable_profiles_are_errors_naming_prim_attribute_and_file(tmp_path):
    (tmp_path / "bad.ies").write_text(ies_text([0, 90], [0], [[1, 1]], kind=2))
    path = light_with(tmp_path, downlight(), file="bad.ies")
    with pytest.raises(SceneError) as info:
        load_lights(path)
    line = info.value.problems[0]
    assert "/L: inputs:shaping:ies:file: " in line and "bad.ies: photometric type B" in line, line
    path = light_with(tmp_path, downlight(), file="missing.ies")
    with pytest.raises(SceneError) as info:
        load_lights(path)
    assert "/L: inputs:shaping:ies:file: @missing.ies@ cannot be resolved" in info.value.problems[0]
    (tmp_path / "dir.ies").mkdir()
    with pytest.raises(IesError, match="cannot read the file"):
        load_ies(str(tmp_path / "dir.ies"))


def test_a_profile_on_a_distant_light_warns_that_it_has_no_effect(tmp_path):
    write_ies(tmp_path / "p.ies", *downlight())
    path = tmp_path / "sun.usda"
    path.write_text("""#usda 1.0
def DistantLight "Sun" (
    prepend apiSchemas = ["ShapingAPI"]
)
{
    float inputs:shaping:cone:angle = 180
    asset inputs:shaping:ies:file = @p.ies@
}
""")
    lights = load_lights(path)
    assert lights[0].shaping is None
    assert any("/Sun: inputs:shaping: ShapingAPI has no effect on a DistantLight" in w for w in lights.warnings)


def test_a_black_profile_normalized_emits_nothing_rather_than_nan(tmp_path):
    light = load_lights(light_with(tmp_path, ([0, 90, 180], [0], [[0, 0, 0]]), normalize=1))[0]
    assert light.shaping.ies.scale == 0.0
    f = light.shaping_factor(np.array([[0, -1.0, 0], [0.6, 0.8, 0]]))
    assert np.isfinite(f).all() and not f.any()
