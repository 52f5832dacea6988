"""Reflective shadow maps against numpy: the exact texel rays, positions and fluxes of a
plane under a distant light, the total power local lights send onto a square against
closed-form solid angles and form factors, area lights seen from points of their area
against the exact power they send onto it, and ShapingAPI's weight on each texel against
usd_io's Shaping.factor."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rbvk.bundle.geometry import BundleGeometry
from rbvk.layouts import CONSTANTS
from rbvk.passes.rsm import ReflectiveShadowMap
from rbvk.render.gi.rsm_light import RsmLight, casts_vpls, orthonormal_frame, rsm_light
from rbvk.usd_io.light_field import rect_irradiance_exact
from rbvk.usd_io.lights import Light, Shaping
from tests.gi.scenes import floor

pytestmark = pytest.mark.gpu
ALBEDO = np.array([0.8, 0.5, 0.25])


def _render(device, commands, tris, light, size, local, radius=None):
    bounds = (np.zeros(3), radius) if radius else None
    with BundleGeometry(device, commands, tris, bounds=bounds) as geometry, \
            ReflectiveShadowMap(device, commands, geometry, np.tile(ALBEDO, (len(tris), 1)), size, local) as rsm:
        rsm.run(light)
        return rsm.read(), geometry.radius


def test_distant_light_rsm_of_a_plane_matches_numpy(device, commands):
    d = np.array([0.3, -1.0, 0.2])
    d /= np.linalg.norm(d)
    e = np.array([2.0, 1.0, 0.5])
    light = RsmLight(CONSTANTS["RSM_DISTANT"], orthonormal_frame(d), np.zeros(3), e)
    size, radius = 96, 1.5
    got, _ = _render(device, commands, floor(), light, size, local=False, radius=radius)

    # numpy: the ray through each texel centre, intersected with y = 0
    x_axis, y_axis, z_axis = light.frame
    ndc = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    nx, ny = np.meshgrid(ndc, ndc)  # [row, column]: row is the image's y
    origin = (nx[..., None] * x_axis + ny[..., None] * y_axis) * radius - 2.0 * radius * z_axis
    hit = origin - (origin[..., 1] / z_axis[1])[..., None] * z_axis
    inside = (np.abs(hit[..., 0]) < 1.0) & (np.abs(hit[..., 2]) < 1.0)
    # texels whose centre ray lands within a texel of the square's edge may go either way
    texel = 2.0 * radius / size / abs(z_axis[1])
    clear = (np.abs(np.abs(hit[..., 0]) - 1.0) > texel) & (np.abs(np.abs(hit[..., 2]) - 1.0) > texel)
    covered = got["position"][..., 3] == 1.0
    np.testing.assert_array_equal(covered[clear], inside[clear])
    assert covered.sum() > 0.3 * size * size
    np.testing.assert_allclose(got["position"][covered][:, :3], hit[covered], atol=2e-6)
    np.testing.assert_allclose(got["normal"][covered][:, :3], np.tile([0.0, 1.0, 0.0], (covered.sum(), 1)), atol=1e-6)
    texel_flux = e * ALBEDO * (2.0 * radius / size) ** 2
    np.testing.assert_allclose(got["flux"][covered][:, :3], np.tile(texel_flux, (covered.sum(), 1)), rtol=1e-5)
    np.testing.assert_allclose(got["flux"][covered][:, 3], (2.0 * radius / size) ** 2 / abs(d[1]), rtol=1e-5)
    assert not got["flux"][~covered].any() and not got["position"][~covered].any()
    # the plane intercepts E cos(theta) A of the beam
    total = got["flux"][..., :3].sum(axis=(0, 1))
    np.testing.assert_allclose(total, e * ALBEDO * 4.0 * abs(d[1]), rtol=0.02)


def _square_solid_angle(half: float, h: float) -> float:
    """Solid angle of the square |x|, |z| <= half seen from height h above its centre."""
    a = 2.0 * half
    return 4.0 * math.asin(a * a / (a * a + 4.0 * h * h))


def _square_cosine_integral(half: float, h: float) -> float:
    """Integral of cos(theta) over the square's solid angle from a point at height h
    facing it: pi x the point-to-rectangle form factor, four corner rectangles."""
    x = y = half / h
    f = (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
         + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2.0 * math.pi)
    return math.pi * 4.0 * f


@pytest.mark.parametrize("mode", ["RSM_ISOTROPIC", "RSM_COSINE"])
def test_local_light_rsm_power_onto_a_square_matches_closed_form(device, commands, mode):
    h, intensity = 0.6, np.array([3.0, 2.0, 1.0])
    frame = orthonormal_frame([0.0, 1.0, 0.0])  # local -z points down at the square
    light = RsmLight(CONSTANTS[mode], frame, np.array([0.0, h, 0.0]), intensity)
    got, _ = _render(device, commands, floor(), light, 128, local=True)
    covered = got["position"][..., 3] == 1.0
    np.testing.assert_allclose(got["position"][covered][:, 1], 0.0, atol=1e-6)
    total = got["flux"][..., :3].sum(axis=(0, 1)) / ALBEDO
    expected = _square_solid_angle(1.0, h) if mode == "RSM_ISOTROPIC" else _square_cosine_integral(1.0, h)
    # texels straddling the square's edge are counted whole or not at all: about 1 %
    np.testing.assert_allclose(total, intensity * expected, rtol=0.015)
    # the texels' surface areas add up to the square's: edge texels are counted whole, and
    # at the square's rim they are the largest (oblique): 2.1 % measured
    np.testing.assert_allclose(got["flux"][covered][:, 3].sum(), 4.0, rtol=0.03)
    if mode == "RSM_COSINE":  # the hemicube never draws the face behind the light
        assert not covered[:, 4 * 128:5 * 128].any()


def test_usd_lights_give_rsm_power_as_ulux_radiance():
    m = np.eye(4)
    m[3, :3] = [0.0, 2.0, 0.0]
    rect = Light("rect", "/Rect", "RectLight", m, np.array([4.0, 4.0, 4.0]), width=0.5, height=0.25,
                 world_area=0.125)
    view = rsm_light(rect, np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(view.power, 4.0 * 0.125)
    np.testing.assert_allclose(view.origin, [0.0, 1.0, 0.0])
    np.testing.assert_allclose(view.frame[2], [0.0, 0.0, 1.0])
    sphere = Light("sphere", "/Sphere", "SphereLight", m, np.array([1.0, 2.0, 3.0]), radius=0.1)
    np.testing.assert_allclose(rsm_light(sphere, np.zeros(3)).power, np.array([1.0, 2.0, 3.0]) * math.pi * 0.01)
    sun = Light("distant", "/Sun", "DistantLight", np.eye(4), np.array([5.0, 5.0, 5.0]))
    view = rsm_light(sun, np.zeros(3))
    np.testing.assert_allclose(view.power, 5.0)
    np.testing.assert_allclose(view.frame[2], [0.0, 0.0, -1.0])
    dome = Light("dome", "/Dome", "DomeLight", np.eye(4), np.ones(3))
    with pytest.raises(ValueError, match="/Dome"):
        rsm_light(dome, np.zeros(3))


SPOT = Shaping(cone_angle=30.0, cone_softness=0.3, focus=2.0, focus_tint=(1.0, 0.25, 0.1))


@pytest.mark.parametrize("mode", ["RSM_ISOTROPIC", "RSM_COSINE"])
def test_shaping_weighs_each_texel_of_a_local_light_as_usd_io(device, commands, mode):
    """A spot (cone 30 degrees, softness 0.3, focus 2 tinted red) 0.6 m above the square:
    each texel's flux is the unshaped map's times Shaping.factor towards its ray (the
    ray from the light to the texel's exact hit), zero beyond the cone."""
    h = 0.6
    plain = RsmLight(CONSTANTS[mode], orthonormal_frame([0.0, 1.0, 0.0]), np.array([0.0, h, 0.0]),
                     np.array([3.0, 2.0, 1.0]))
    flat, _ = _render(device, commands, floor(), plain, 128, local=True)
    shaped, _ = _render(device, commands, floor(), dataclasses.replace(plain, shaping=SPOT), 128, local=True)
    covered = flat["position"][..., 3] == 1.0
    np.testing.assert_array_equal(shaped["position"], flat["position"])  # shaping moves no texel
    to_texel = flat["position"][covered][:, :3] - plain.origin
    cos_off_axis = to_texel @ -plain.frame[2] / np.linalg.norm(to_texel, axis=1)
    factor = SPOT.factor(cos_off_axis)
    ratio = shaped["flux"][covered][:, :3] / flat["flux"][covered][:, :3]
    # within 2e-3 of the factor's scale: the GPU's acos (lavapipe's is a polynomial, about
    # 1e-4 rad off) moves the soft edge's smoothstep by up to 1.2e-3 (measured)
    np.testing.assert_allclose(ratio, factor, atol=2e-3)
    np.testing.assert_array_equal(shaped["flux"][covered][:, 3], flat["flux"][covered][:, 3])  # areas unshaped
    theta = np.degrees(np.arccos(cos_off_axis))
    beyond, soft = theta > 30.01, (theta > 21.5) & (theta < 29.5)
    assert beyond.sum() > 1000 and soft.sum() > 100  # the test spans the cut and the soft edge
    assert not shaped["flux"][covered][beyond][:, :3].any()
    # the tint: off the axis green and blue fall faster than red (focusTint 1, 0.25, 0.1)
    off_axis = (theta > 10) & (theta < 29.5)
    assert (ratio[off_axis, 1] < ratio[off_axis, 0]).all() and (ratio[off_axis, 2] < ratio[off_axis, 1]).all()


def test_a_shaped_usd_light_carries_its_shaping_into_the_rsm_push():
    from rbvk.render.gi.rsm_light import rsm_push

    m = np.eye(4)
    m[3, :3] = [0.0, 2.0, 0.0]
    disk = Light("disk", "/Disk", "DiskLight", m, np.array([4.0, 4.0, 4.0]), radius=0.1, world_area=math.pi * 0.01,
                 shaping=SPOT)
    view = rsm_light(disk, np.zeros(3))
    assert view.shaping is SPOT
    push = rsm_push(view, 3.0, 64)
    cutoff, start = SPOT.cone_radians()
    np.testing.assert_allclose([push["axis_x"][3], push["axis_y"][3], push["axis_z"][3], push["power"][3]],
                               [2.0, 1.0, 0.25, 0.1])
    np.testing.assert_allclose(push["near_far"][2:], [cutoff, start], rtol=1e-6)
    assert push["mode_face_size"][3] == 1
    unshaped = rsm_push(dataclasses.replace(view, shaping=None), 3.0, 64)
    assert unshaped["mode_face_size"][3] == 0 and unshaped["axis_x"][3] == 0 and not unshaped["near_far"][2:].any()
    sun = Light("distant", "/Sun", "DistantLight", np.eye(4), np.array([5.0, 5.0, 5.0]), shaping=SPOT)
    assert rsm_light(sun, np.zeros(3)).shaping is None  # UsdLux shapes local lights only


class _Strata:
    """A stand-in for a numpy Generator whose `uniform(size=(1, 2))` returns the centres
    of a k x k grid of the unit square in turn: the mean over k^2 draws is a midpoint
    quadrature, so a test of the mean needs no Monte Carlo tolerance."""

    def __init__(self, k: int):
        self.k, self.i = k, 0

    def uniform(self, size):
        a, b = divmod(self.i, self.k)
        self.i += 1
        return np.array([[(a + 0.5) / self.k, (b + 0.5) / self.k]])


def _power_onto_square(device, commands, light, draws: int | None) -> float:
    """The RSM's flux onto the square over its albedo: one view from the light's centre
    point (draws None), or the mean over draws^2 strata of its area."""
    if draws is None:
        got, _ = _render(device, commands, floor(), rsm_light(light, np.zeros(3)), 128, local=True)
        return float(got["flux"][..., 0].sum() / ALBEDO[0])
    strata = _Strata(draws)
    total = 0.0
    for _ in range(draws * draws):
        got, _ = _render(device, commands, floor(), rsm_light(light, np.zeros(3), strata), 128, local=True)
        total += float(got["flux"][..., 0].sum() / ALBEDO[0])
    return total / draws ** 2


def _floor_grid(n: int) -> np.ndarray:
    g = (np.arange(n) + 0.5) / n * 2.0 - 1.0
    x, z = np.meshgrid(g, g)
    return np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=-1)


def test_a_rect_light_seen_from_points_of_its_area_sends_its_exact_power(device, commands):
    """A 1.2 x 0.8 m RectLight 0.35 m above the square, facing it: the mean of its RSMs
    from 64 strata of its area is the exact polygon irradiance integrated over the
    square (0.3 % measured); from its centre alone the map was 5.8 % high."""
    m = np.eye(4)
    m[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]  # local -z (emitting) points down
    m[3, :3] = [0.3, 0.35, 0.0]
    rect = Light("rect", "/Rect", "RectLight", m, np.array([2.0, 2.0, 2.0]), width=1.2, height=0.8, world_area=0.96)
    exact = 4.0 * np.mean([rect_irradiance_exact(rect, p, [0.0, 1.0, 0.0])[0] for p in _floor_grid(100)])
    # texels straddling the square's edge count whole or not at all (about 1 %, as above)
    assert _power_onto_square(device, commands, rect, 8) == pytest.approx(exact, rel=0.012)
    assert _power_onto_square(device, commands, rect, None) > 1.04 * exact  # what the centre alone gave


def test_a_cylinder_light_casts_vpls_from_its_side(device, commands):
    """A CylinderLight (r = 0.1 m, l = 1 m along X) 0.3 m above the square: the mean of
    its RSMs from 64 strata of its side (each a cosine lobe about the point's normal) is
    numpy's quadrature of L cos cos / d^2 between its side and the square (0.1 %
    measured). A cylinder treated as a line has no area to cast from."""
    m = np.eye(4)
    m[3, :3] = [0.2, 0.3, 0.1]
    radiance, r, length = 2.0, 0.1, 1.0
    tube = Light("cylinder", "/Tube", "CylinderLight", m, np.full(3, radiance), radius=r, length=length,
                 world_area=2.0 * math.pi * r * length)
    a, x = np.meshgrid((np.arange(96) + 0.5) / 96 * 2.0 * math.pi, ((np.arange(64) + 0.5) / 64 - 0.5) * length)
    normals = np.stack([np.zeros_like(a), np.cos(a), np.sin(a)], axis=-1).reshape(-1, 3)
    points = np.stack([x, r * np.cos(a), r * np.sin(a)], axis=-1).reshape(-1, 3) + m[3, :3]
    receivers = _floor_grid(120)
    total = 0.0
    for c in range(0, len(points), 256):
        d = receivers[None] - points[c:c + 256, None]
        dist2 = (d * d).sum(axis=-1)
        dist = np.sqrt(dist2)
        cos_light = np.maximum((d * normals[c:c + 256, None]).sum(axis=-1) / dist, 0.0)
        total += float((cos_light * np.maximum(-d[..., 1] / dist, 0.0) / dist2).sum())
    exact = radiance * total * (tube.world_area / len(points)) * (4.0 / len(receivers))
    assert _power_onto_square(device, commands, tube, 8) == pytest.approx(exact, rel=0.012)
    line = dataclasses.replace(tube, treat_as_line=True)
    assert casts_vpls(tube) and not casts_vpls(line)
    with pytest.raises(ValueError, match="/Tube"):
        rsm_light(line, np.zeros(3))


def test_what_the_map_leaves_out_is_said_once_per_light(caplog):
    """rsm_light runs for every light every frame: a shaping it does not apply (here on a
    cylinder) is warned about once, not once a frame."""
    m = np.eye(4)
    tube = Light("cylinder", "/ShapedTube", "CylinderLight", m, np.ones(3), radius=0.1, length=1.0,
                 world_area=2.0 * math.pi * 0.1, shaping=SPOT, file="once.usda")
    with caplog.at_level("WARNING", logger="rbvk.render.gi.rsm_light"):
        for _ in range(3):
            rsm_light(tube, np.zeros(3), np.random.default_rng(0))
    said = [r for r in caplog.records if "/ShapedTube" in r.getMessage()]
    assert len(said) == 1 and "CylinderLight" in said[0].getMessage()


def test_an_ies_profile_weighs_each_texel_as_usd_io(device, commands, tmp_path):
    """A treatAsPoint downlight 0.6 m over the square with an IES profile whose width
    varies with the azimuth (turned 30 degrees about its axis): each texel's flux is the
    unprofiled map's times usd_io's Light.shaping_factor towards its ray."""
    from rbvk.usd_io.lights import load_lights
    from tests.usd.ies_files import downlight, downlight_prim, write_ies

    write_ies(tmp_path / "down.ies", *downlight())
    (tmp_path / "light.usda").write_text('#usda 1.0\n(\n    metersPerUnit = 1\n    upAxis = "Y"\n)\n'
                                         + downlight_prim("down.ies", 0.6, 3.0))
    [light] = load_lights(str(tmp_path / "light.usda"))
    view = rsm_light(light, np.zeros(3))
    assert view.ies is not None
    shaped, _ = _render(device, commands, floor(), view, 128, local=True)
    flat, _ = _render(device, commands, floor(), dataclasses.replace(view, shaping=None, ies=None), 128, local=True)
    covered = flat["position"][..., 3] == 1.0
    to_texel = flat["position"][covered][:, :3] - view.origin
    w = to_texel / np.linalg.norm(to_texel, axis=1, keepdims=True)
    factor = light.shaping_factor(w)
    ratio = shaped["flux"][covered][:, :3] / flat["flux"][covered][:, :3]
    np.testing.assert_allclose(ratio, factor, rtol=2e-3, atol=2e-3 * factor.max())
    assert factor.max() > 3 * factor.min()  # the profile varies over the square
