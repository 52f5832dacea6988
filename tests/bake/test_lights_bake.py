"""The bake's explicit light sampling for point, line, textured and shaped lights, and a
blinding small light, on a bare floor (nothing occludes, bounces off, so each texel
receives exactly the light's direct irradiance) against references computed here in
numpy, independently of the samplers: closed forms (a point's I cos / d^2, Lambert's
polygon formula per texture quadrant, the sphere's cap formula) and Gauss-Legendre
quadrature (the line, the shaped disk with usd_io's Shaping.factor). Each stage goes
through the whole loader (rbvk.bake.pipeline.load_scene)."""
from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.gpu

FLOOR = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
)

def Mesh "floor"
{{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = [(-{h}, 0, -{h}), (-{h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, -{h})]
    uniform token subdivisionScheme = "none"
}}

{light}
"""


def bake_floor(bake_device, tmp_path, light: str, half: float = 1.0, texel: float = 0.05,
               target_error: float = 0.004, seed: int = 0):
    """Bake the floor [-half, half]^2 (y = 0, facing +Y) under `light` (a prim's text):
    (result, texel sample points (K, 3), their irradiance (K, 3), the loaded Light, warnings)."""
    from rbvk.bake.atlas import build_atlas, texel_points
    from rbvk.bake.pipeline import load_scene
    from rbvk.bake.loop import bake_of
    from rbvk.usd_io.lights import load_lights

    device, commands = bake_device
    path = tmp_path / "floor.usda"
    path.write_text(FLOOR.format(h=half, light=light))
    scene = load_scene(path, None)
    atlas = build_atlas(scene.triangles, scene.groups, texel)
    r = bake_of(device, commands, scene.triangles, scene.albedo, scene.emission, atlas, 2, 0, 64, seed, scene.dome,
             tuple(scene.distant), tuple(scene.area), target_error=target_error)
    pts = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)
    inner = atlas.covered & (atlas.texel_area > 0.99 * texel ** 2)
    lights = load_lights(str(path), None)
    assert len(lights) == 1
    return r, pts[inner][:, 0, :3].astype(float), r.irradiance[inner], lights[0], scene.warnings


def lit(want):
    return want[:, 1] > 1e-3 * want[:, 1].max()


def test_point_light_gives_intensity_cos_over_d2(bake_device, tmp_path):
    """treatAsPoint: a point of intensity I = pi r^2 L (the sphere's projected area)."""
    light = """def SphereLight "light"
{
    float inputs:intensity = 40
    color3f inputs:color = (1, 0.5, 0.25)
    float inputs:radius = 0.05
    bool treatAsPoint = 1
    double3 xformOp:translate = (0.2, 0.5, -0.1)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}"""
    r, p, got, light, _ = bake_floor(bake_device, tmp_path, light)
    assert r.light_errors and r.light_errors[0][1] == 1  # one sample: nothing to average
    intensity = math.pi * 0.05 ** 2 * 40 * np.array([1, 0.5, 0.25])
    v = np.array([0.2, 0.5, -0.1]) - p
    d2 = np.einsum("ij,ij->i", v, v)
    want = intensity * (v[:, 1] / np.sqrt(d2) / d2)[:, None]
    np.testing.assert_allclose(got, want, rtol=0.01)


def test_line_light_matches_quadrature_along_the_line(bake_device, tmp_path):
    """treatAsLine: the cylinder's line limit, 2 r L sin(theta) per unit length towards a
    direction at theta from the axis (its side's projected width), integrated here."""
    light = """def CylinderLight "light"
{
    float inputs:intensity = 30
    float inputs:radius = 0.02
    float inputs:length = 1.2
    bool treatAsLine = 1
    float3 xformOp:rotateXYZ = (0, 30, 0)
    double3 xformOp:translate = (0, 0.4, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}"""
    r, p, got, light, _ = bake_floor(bake_device, tmp_path, light, target_error=0.003)
    c = np.array([0, 0.4, 0])
    a = np.array([math.cos(math.radians(30)), 0, -math.sin(math.radians(30))])  # local X after rotateY(30)
    z, wz = np.polynomial.legendre.leggauss(400)
    z, wz = 0.6 * z, 0.6 * wz
    d = p[:, None, :] - (c + z[:, None] * a)  # (K, nodes, 3) from the line to the texel
    d2 = np.einsum("kni,kni->kn", d, d)
    w = d / np.sqrt(d2)[..., None]
    sin_t = np.linalg.norm(np.cross(a, w), axis=-1)
    e = (2 * 0.02 * 30 * sin_t * -w[..., 1] / d2 * wz).sum(axis=1)
    want = e[:, None] * np.ones(3)
    sel = lit(want)
    np.testing.assert_allclose(got[sel], want[sel], rtol=0.01)


def test_textured_rect_light_matches_the_polygon_formula_per_quadrant(bake_device, tmp_path):
    """A two-colour texture (colour A in the image's top-left quadrant, B elsewhere): by the
    schema the image's min corner is at local (+X, +Y), so the local quadrant x > 0, y > 0
    emits A; each quadrant is a uniform rect, exact by Lambert's formula."""
    from rbvk.usd_io.light_field import polygon_irradiance
    from tests.unit.test_light_samples import write_texture

    a, b = np.array([3.0, 0.6, 0.1]), np.array([0.1, 0.4, 1.0])
    img = np.empty((4, 6, 3))
    img[:] = b
    img[:2, :3] = a
    write_texture(tmp_path / "two_colours.exr", img)
    light = """def RectLight "light"
{
    float inputs:intensity = 2
    float inputs:width = 0.8
    float inputs:height = 0.5
    asset inputs:texture:file = @two_colours.exr@
    float3 xformOp:rotateXYZ = (-90, 35, 10)
    double3 xformOp:translate = (0.1, 0.45, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}"""
    r, p, got, light, warnings = bake_floor(bake_device, tmp_path, light)
    assert not [w for w in warnings if "texture" in w], warnings
    w2, h2 = 0.4, 0.25
    want = np.zeros_like(got)
    for sx in (1, -1):
        for sy in (1, -1):
            quad = np.array([[0, 0, 0], [sx * w2, 0, 0], [sx * w2, sy * h2, 0], [0, sy * h2, 0]])
            world = quad @ light.linear + light.position
            colour = 2 * (a if sx > 0 and sy > 0 else b)
            want += np.array([polygon_irradiance(world, x, [0, 1, 0], colour) for x in p])
    want[(p - light.position) @ light.axis <= 0] = 0  # one-sided: nothing behind the light's plane
    sel = lit(want)
    np.testing.assert_allclose(got[sel], want[sel], rtol=0.01)
    # the quadrants differ in colour: a mirrored texture would fail the check above
    bright = want[:, 0] / want[:, 2]
    assert bright.max() > 3 * bright.min()


def disk_irradiance_shaped(light, points, n=96):
    """Gauss-Legendre (radius) x trapezoid (angle) over the disk, with the light's
    ShapingAPI factor (usd_io Shaping.factor) of each emission direction."""
    rho, wr = np.polynomial.legendre.leggauss(n)
    R = light.radius
    rho, wr = 0.5 * R * (rho + 1), 0.5 * R * wr
    phi = (np.arange(4 * n) + 0.5) * 2 * math.pi / (4 * n)
    wp = 2 * math.pi / (4 * n)
    local = np.stack([np.outer(rho, np.cos(phi)), np.outer(rho, np.sin(phi)), np.zeros((n, 4 * n))], axis=-1)
    y = (local.reshape(-1, 3) @ light.linear + light.position)
    weight = (np.outer(wr * rho, np.full(4 * n, wp))).reshape(-1)
    axis = light.axis
    out = []
    for x in points:
        d = x - y
        d2 = np.einsum("ij,ij->i", d, d)
        w = d / np.sqrt(d2)[:, None]
        g = np.maximum(w @ axis, 0) * w[:, 1].clip(max=0) * -1 / d2 * weight
        out.append((g[:, None] * light.shaping.factor(w @ axis)).sum(axis=0) * light.radiance)
    return np.array(out)


def test_shaped_spot_light_cone_edge_matches_shaping_factor(bake_device, tmp_path):
    """A downward DiskLight with a 30 degree cone, softness 0.3 and a tinted focus: floor
    points across the soft edge (radius 0.5 tan(21..30 degrees) and beyond) against
    quadrature with Shaping.factor."""
    light = """def DiskLight "light" (
    prepend apiSchemas = ["ShapingAPI"]
)
{
    float inputs:intensity = 20
    float inputs:radius = 0.05
    float inputs:shaping:cone:angle = 30
    float inputs:shaping:cone:softness = 0.3
    float inputs:shaping:focus = 2
    color3f inputs:shaping:focusTint = (1, 0.2, 0)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    double3 xformOp:translate = (0, 0.5, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}"""
    r, p, got, light, _ = bake_floor(bake_device, tmp_path, light, half=0.5, texel=0.02, target_error=0.003)
    assert light.shaping is not None
    rho = np.hypot(p[:, 0], p[:, 2])
    ring = (rho > 0.5 * math.tan(math.radians(15))) & (rho < 0.5 * math.tan(math.radians(34)))
    assert ring.sum() > 100
    want = disk_irradiance_shaped(light, p[ring])
    edge = want[:, 0] > 0.05 * want[:, 0].max()  # the edge, down to 5 % of the peak
    assert (want[edge, 0] < 0.5 * want[:, 0].max()).sum() > 20  # the soft edge is sampled
    np.testing.assert_allclose(got[ring][edge], want[edge], rtol=0.015, atol=0.002 * want.max())
    # beyond the cone (plus the disk's own width) nothing arrives
    outside = rho > 0.5 * math.tan(math.radians(30)) + 0.06
    assert np.abs(got[outside]).max() < 1e-4 * want.max()


BLINDING = """def SphereLight "light"
{{
    float inputs:intensity = 2e5
    float inputs:radius = 0.005
    double3 xformOp:translate = (0.003, 0.008, -0.002)
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}"""


def test_blinding_small_light_close_to_a_surface_converges_with_an_honest_error(bake_device, tmp_path):
    """A 5 mm sphere of 2e5 nits 3 mm above a floor: irradiance spans ~4 decades over the
    floor. Over six independent seeds the bake stays finite, its estimated error (the
    light map's lookup error over the mean, the headline metric's normalisation) tracks
    the true RMS error over the mean against the closed form (the pooled ratio within a
    factor of two, no run more than 3x off), and the error falls when the target does."""
    from rbvk.usd_io.light_field import sphere_irradiance_exact

    true, estimated = [], []
    for seed in range(6):
        r, p, got, light, _ = bake_floor(bake_device, tmp_path, BLINDING.format(), half=0.25, texel=0.01,
                                         target_error=0.02, seed=seed)
        assert np.isfinite(r.irradiance).all()
        want = np.array([sphere_irradiance_exact(light, x, [0, 1, 0]) for x in p])
        true.append(np.sqrt(np.mean((got - want) ** 2)) / np.mean(want))
        estimated.append(r.light_errors[0][2])
    true, estimated = np.array(true), np.array(estimated)
    assert np.all(estimated > 0)
    pooled = math.sqrt(np.mean(true ** 2) / np.mean(estimated ** 2))
    assert 0.5 < pooled < 2.0, (true, estimated)
    assert np.all(true < 3 * estimated), (true, estimated)
    # a five times looser target: fewer samples, a larger error (its estimate still honest)
    r, p, got, light, _ = bake_floor(bake_device, tmp_path, BLINDING.format(), half=0.25, texel=0.01,
                                     target_error=0.1, seed=7)
    want = np.array([sphere_irradiance_exact(light, x, [0, 1, 0]) for x in p])
    coarse = np.sqrt(np.mean((got - want) ** 2)) / np.mean(want)
    assert true.mean() < 0.5 * coarse, (coarse, true)
    assert coarse < 2 * r.light_errors[0][2] + 1e-3


def test_point_light_with_an_ies_profile_gives_candela_cos_over_d2(bake_device, tmp_path):
    """A treatAsPoint SphereLight aimed down (then turned about its axis) with a
    bilaterally symmetric downlight profile, angleScale 0.8 and normalize: each texel
    against E = I(theta, phi) cos / d^2, I = pi r^2 L x the profile's candela / its mean
    intensity, the profile read at theta / 0.8 and the azimuth in the light's frame.
    The point is one exact sample and nothing occludes the floor (no Monte Carlo noise,
    no shadow edge): what is left is float32 arithmetic (measured: 1.3e-5 relative at
    worst), so 1e-3."""
    from rbvk.usd_io.ies import parse_ies
    from tests.usd.ies_files import downlight, ies_text, write_ies

    profile = downlight(n_h=5, top=90)
    write_ies(tmp_path / "downlight.ies", *profile)
    light = """def SphereLight "light" (
    prepend apiSchemas = ["ShapingAPI"]
)
{
    float inputs:intensity = 40
    float inputs:radius = 0.05
    bool treatAsPoint = 1
    float inputs:shaping:cone:angle = 180
    asset inputs:shaping:ies:file = @downlight.ies@
    float inputs:shaping:ies:angleScale = 0.8
    bool inputs:shaping:ies:normalize = 1
    float3 xformOp:rotateZXY = (-90, 0, 35)
    double3 xformOp:translate = (0.1, 0.6, -0.05)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateZXY"]
}"""
    r, p, got, light, warnings = bake_floor(bake_device, tmp_path, light)
    assert not [w for w in warnings if "ies" in w.lower()], warnings
    frame = light.frame
    np.testing.assert_allclose(frame[2], [0, -1, 0], atol=1e-12)  # aimed down
    v = p - np.array([0.1, 0.6, -0.05])  # from the light to the texel
    d2 = np.einsum("ij,ij->i", v, v)
    w = v / np.sqrt(d2)[:, None]
    theta = np.degrees(np.arccos(w @ frame[2])) / 0.8
    phi = np.degrees(np.arctan2(-(w @ frame[1]), -(w @ frame[0])))
    table = parse_ies(ies_text(*profile))
    candela = table.candela_at(theta, phi) / table.mean_intensity()
    want = (math.pi * 0.05 ** 2 * 40 * candela * -w[:, 1] / d2)[:, None] * np.ones(3)
    assert theta.max() < 90 and np.ptp(phi) > 300  # the floor sees the whole profile's inside, all azimuths
    np.testing.assert_allclose(got, want, rtol=1e-3)
    # the azimuth matters here: the profile read 90 degrees round would be far off
    turned = table.candela_at(theta, phi + 90) / table.mean_intensity()
    assert np.max(np.abs(turned / candela - 1)) > 0.2


def test_a_rect_lights_estimated_error_is_its_true_error_over_seeds(bake_device, tmp_path):
    """A 1 x 1 m RectLight 0.7 m above a floor (a wall washer's geometry): at every seed
    the light's estimated error (the spread of its REPLICATES shifted Halton sets, at the
    first round below half the target) against the true RMS error of the texels over their mean (Lambert's
    polygon formula): each within [0.4, 2.5] of it and their geometric mean within
    [0.6, 1.6]. With two sets the estimate had one degree of freedom over the whole map
    and the stop came where the two happened to agree: up to 6x below the true error."""
    from rbvk.usd_io.light_field import polygon_irradiance

    light = """def RectLight "light"
{
    float inputs:intensity = 10
    float inputs:width = 1
    float inputs:height = 1
    float xformOp:rotateX = -90
    double3 xformOp:translate = (0.1, 0.7, 0.05)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateX"]
}"""
    ratios = []
    for seed in range(6):
        r, p, got, loaded, _ = bake_floor(bake_device, tmp_path, light, half=1.5, texel=0.045, target_error=0.01,
                                          seed=seed)
        quad = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0]]) @ loaded.linear \
            + loaded.position
        want = np.array([polygon_irradiance(quad, x, [0, 1, 0], 10.0) for x in p])
        want = want if want.ndim == 1 else want[:, 0]
        true = np.sqrt(np.mean((got[:, 0] - want) ** 2)) / np.mean(want)
        ratios.append(true / r.light_errors[0][2])
    ratios = np.array(ratios)
    assert np.all((ratios > 0.4) & (ratios < 2.5)), ratios
    assert 0.6 < np.exp(np.log(ratios).mean()) < 1.6, ratios
