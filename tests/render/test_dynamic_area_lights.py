"""The dynamic renderer's textured RectLight, CylinderLight and treatAsLine light against
numpy quadrature of the emitting surface (each light cut into thousands of small patches,
E = sum L cos_x cos_y dA / d^2): the renderer draws its points with the bake's sampler,
and these check the whole path (sampler, factors, cube shadow maps, direct pass)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.render import scenes
from tests.render.frames import render
from tests.unit.test_light_samples import quadrant_texture, write_texture

pytestmark = pytest.mark.gpu
ALBEDO = 0.5
UP = np.array([0.0, 1.0, 0.0])


def _ground_irradiance(frame):
    """World points of the ground seen by the frame and their irradiance (radiance x pi / albedo)."""
    hit = frame.position[..., 3] > 0
    world = frame.position[..., :3].astype(np.float64)[hit] + frame.centre
    return world, frame.radiance[hit][:, :3] * math.pi / ALBEDO


def _quadrature(receivers, patch_points, patch_normals, patch_power):
    """Irradiance at ground receivers (normal +Y) from small patches (power = L dA, rgb)."""
    out = np.zeros((len(receivers), 3))
    for i, x in enumerate(receivers):
        v = patch_points - x
        d2 = np.einsum("ni,ni->n", v, v)
        w = v / np.sqrt(d2)[:, None]
        cos_x = np.maximum(w @ UP, 0.0)
        cos_y = np.maximum(-np.einsum("ni,ni->n", w, patch_normals), 0.0)
        out[i] = (patch_power * (cos_x * cos_y / d2)[:, None]).sum(axis=0)
    return out


def _compare(frame, exact, tolerance):
    world, got = _ground_irradiance(frame)
    lit = exact[:, 0] > 0.05 * exact.max()
    err = np.abs(got[lit] - exact[lit]).max() / exact.max()
    assert err < tolerance, err


def test_textured_rect_light_matches_quadrature_of_its_texels(device, commands, tmp_path):
    """A 0.8 x 0.6 m RectLight facing down with a red top-left quadrant on blue: the lit
    ground's colour and brightness follow the texels (mirrored the spec's way)."""
    from rbvk.usd_io.lights import load_lights, rect_texture_pixel

    image = quadrant_texture((4.0, 0.2, 0.1), (0.1, 0.3, 2.0))
    write_texture(tmp_path / "panel.exr", image)
    rect = scenes.rect_light(6.0, 0.8, 0.6, (0.1, 0.7, 0.0), (-90.0, 0.0, 0.0)).replace(
        "float inputs:width", 'asset inputs:texture:file = @panel.exr@\n    float inputs:width')
    path = scenes.write_stage(tmp_path / "t.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(), rect,
                              scenes.camera_down())
    [light] = load_lights(str(path))
    [frame] = render(device, commands, path, 20, 20, light_samples=256)

    n = 96  # patches per side: a texel is 12 x 16 of them
    x, y = np.meshgrid((np.arange(n) + 0.5) / n - 0.5, (np.arange(n) + 0.5) / n - 0.5, indexing="ij")
    local_x, local_y = x.ravel() * light.width, y.ravel() * light.height
    col, row = rect_texture_pixel(local_x, local_y, light.width, light.height)
    texel = image[np.minimum((row * image.shape[0]).astype(int), image.shape[0] - 1),
                  np.minimum((col * image.shape[1]).astype(int), image.shape[1] - 1)]
    points = np.outer(local_x, light.linear[0]) + np.outer(local_y, light.linear[1]) + light.position
    d_area = np.linalg.norm(np.cross(light.linear[0] * light.width, light.linear[1] * light.height)) / n ** 2
    power = light.radiance * light.diffuse * texel * d_area
    world, _ = _ground_irradiance(frame)
    exact = _quadrature(world, points, np.broadcast_to(light.axis, points.shape), power)
    assert exact[:, 0].max() > 2 * exact[:, 2].min()  # the red quadrant shows on the ground
    # 256 strata centres through the texel CDF straddle the quadrant's edge: 4.3 % at the
    # worst pixel (the same points in numpy give the same value); a mirrored texture is 41 % off
    _compare(frame, exact, 0.06)


@pytest.mark.parametrize("as_line", [False, True])
def test_cylinder_and_line_lights_match_quadrature_of_their_side(device, commands, tmp_path, as_line):
    """A CylinderLight 0.6 m above the ground along X (r = 0.1 m, l = 1 m), emitting from its
    side only; as treatAsLine its points lie on the axis and it emits L dA max(0, n.w)."""
    from rbvk.usd_io.lights import load_lights

    line = "\n    bool treatAsLine = 1" if as_line else ""
    cylinder = f"""
def CylinderLight "Tube"
{{
    float inputs:intensity = 5
    float inputs:radius = 0.1
    float inputs:length = 1{line}
    double3 xformOp:translate = (0, 0.6, 0.2)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""
    path = scenes.write_stage(tmp_path / "c.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              cylinder, scenes.camera_down())
    [light] = load_lights(str(path))
    assert light.treat_as_line == as_line
    [frame] = render(device, commands, path, 20, 20, light_samples=256)

    n_x, n_phi = 200, 120
    x = ((np.arange(n_x) + 0.5) / n_x - 0.5) * light.length
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * np.pi
    xx, pp = (a.ravel() for a in np.meshgrid(x, phi, indexing="ij"))
    normals = np.stack([np.zeros_like(pp), np.cos(pp), np.sin(pp)], axis=1)
    radial = 0.0 if as_line else light.radius
    points = np.stack([xx, radial * normals[:, 1], radial * normals[:, 2]], axis=1) + light.position
    d_area = light.length * 2 * np.pi * light.radius / (n_x * n_phi)
    power = np.broadcast_to(light.radiance * light.diffuse * d_area, (len(points), 3))
    world, _ = _ground_irradiance(frame)
    exact = _quadrature(world, points, normals, power)
    _compare(frame, exact, 0.03)


SHAPED = """def {kind} "Spot" (
    prepend apiSchemas = ["ShapingAPI"]
)
{{
    float inputs:intensity = 30
    float inputs:radius = {radius}
    {point}
    float inputs:shaping:cone:angle = 30
    float inputs:shaping:cone:softness = 0.3
    float inputs:shaping:focus = 2
    color3f inputs:shaping:focusTint = (1, 0.2, 0)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    double3 xformOp:translate = (0, 1.2, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
"""


@pytest.mark.parametrize("kind", ["SphereLight", "DiskLight"])
def test_shaping_cone_and_focus_weigh_each_receiver(device, commands, tmp_path, kind):
    """A downward spot (ShapingAPI 30 degree cone, softness 0.3, focus 2 tinted red): the
    ground across the cone's soft edge against numpy with usd_io's Shaping.factor of
    each emission direction (a treatAsPoint sphere's I = L pi r^2; a disk's patches).
    Unshaped, as before, the whole ground was lit and a point light took the factor of
    the one direction to the scene's centre."""
    from rbvk.usd_io.lights import load_lights

    sphere = kind == "SphereLight"
    light_text = SHAPED.format(kind=kind, radius=0.02 if sphere else 0.05,
                               point="bool treatAsPoint = 1" if sphere else "")
    path = scenes.write_stage(tmp_path / "t.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              light_text, scenes.camera_down())
    [light] = load_lights(str(path))
    assert light.shaping is not None
    [frame] = render(device, commands, path, 32, 32, light_samples=64)
    world, got = _ground_irradiance(frame)
    if sphere:
        v = world - light.position
        d2 = np.einsum("ni,ni->n", v, v)
        w = v / np.sqrt(d2)[:, None]
        exact = light.point_intensity(w) * np.maximum(-w[:, 1], 0.0)[:, None] / d2[:, None]
    else:
        n = 48
        rho, phi = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(4 * n) + 0.5) / (4 * n), indexing="ij")
        r, a = light.radius * np.sqrt(rho.ravel()), 2 * np.pi * phi.ravel()
        local = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
        points = local @ light.linear[:2] + light.position
        d_area = np.pi * light.radius ** 2 * abs(np.linalg.det(light.linear[:2, [0, 2]])) / len(points)
        exact = np.zeros((len(world), 3))
        for i, x in enumerate(world):
            v = x - points
            d2 = np.einsum("ni,ni->n", v, v)
            w = v / np.sqrt(d2)[:, None]
            g = np.maximum(w @ light.axis, 0.0) * np.maximum(-w[:, 1], 0.0) / d2 * d_area
            exact[i] = (g[:, None] * light.shaping_factor(w)).sum(axis=0) * light.radiance * light.diffuse
    rho = np.hypot(world[:, 0], world[:, 2])
    edge = np.radians(30.0)
    inside, across = rho < 1.2 * np.tan(0.5 * edge), (rho > 1.2 * np.tan(0.65 * edge)) & (rho < 1.2 * np.tan(edge))
    outside = rho > 1.2 * np.tan(edge) + 0.1
    assert inside.sum() > 20 and across.sum() > 20 and outside.sum() > 20
    peak = exact[:, 0].max()
    np.testing.assert_allclose(got[inside | across], exact[inside | across], rtol=0.03, atol=0.01 * peak)
    assert got[outside].max() < 0.01 * peak  # the cone cuts
    assert (exact[across, 0] < 0.5 * peak).sum() > 5  # the soft edge itself is compared


def test_an_ies_profile_weighs_each_receiver(device, commands, tmp_path):
    """A treatAsPoint downlight with an IES profile (tests/usd/ies_files.downlight: its
    width varies with the azimuth, turned 30 degrees about its axis): the ground against
    numpy with usd_io's point intensity (radiance x pi r^2 x the profile's factor) towards
    each receiver. Before, the profile was a warning and the ground lit as by a bare
    point."""
    from rbvk.usd_io.lights import load_lights
    from tests.usd.ies_files import downlight, downlight_prim, write_ies

    write_ies(tmp_path / "down.ies", *downlight())
    path = scenes.write_stage(tmp_path / "t.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              downlight_prim("down.ies", 1.2, 0.05), scenes.camera_down())
    [light] = load_lights(str(path))
    assert light.shaping is not None and light.shaping.ies is not None
    [frame] = render(device, commands, path, 32, 32, light_samples=1)
    world, got = _ground_irradiance(frame)
    v = world - light.position
    d2 = np.einsum("ni,ni->n", v, v)
    w = v / np.sqrt(d2)[:, None]
    exact = light.point_intensity(w) * np.maximum(-w[:, 1], 0.0)[:, None] / d2[:, None]
    bare = light.point_intensity(w, shaped=False) * np.maximum(-w[:, 1], 0.0)[:, None] / d2[:, None]
    lit = exact[:, 0] > 0.05 * exact[:, 0].max()
    assert lit.sum() > 100
    np.testing.assert_allclose(got[lit], exact[lit], rtol=0.03, atol=0.01 * exact[:, 0].max())
    # the profile matters here: without it the ground would be far from this
    assert np.abs(bare[lit] / exact[lit] - 1).max() > 0.5
