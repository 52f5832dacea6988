"""The bake's light samplers (rbvk.bake.light_samples) against usd_io.light_field's
quadrature, with no GPU: the samples are summed in numpy with the shader's estimator
(weight x ShapingAPI factor x max(0, n.w) x cos_receiver / d^2, glsl/passes/area_light.comp)
over many stratified points, so a wrong Jacobian, normal, texture orientation or point /
line limit shows as a difference far above the quasi-Monte Carlo error."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.bake.light_samples import area_light_source
from rbvk.bake.solver import light_uv
from rbvk.usd_io import light_field as lf
from rbvk.usd_io.lights import Light, Shaping, rect_texture_pixel
from tests.usd.test_lights import _rot as rot


def mk(kind, transform=None, radiance=(1.0, 2.0, 3.0), **kw) -> Light:
    from rbvk.usd_io.lights import size_factor

    m = np.eye(4) if transform is None else np.asarray(transform, dtype=np.float64)
    sizes = {k: kw[k] for k in ("width", "height", "radius", "length") if k in kw}
    area = size_factor(kind, m[:3, :3], **sizes)
    return Light(kind=kind, path="/test", type_name="", transform=m, radiance=np.asarray(radiance, float),
                 world_area=area, **kw)


def at(m, position):
    m = np.array(m, float)
    m[3, :3] = position
    return m


def estimate(source, point, normal, n=1 << 16, seed=0):
    """The shader's estimator in numpy: (1/N) sum weight shaping max(0, n_y.w) cos_x / d^2."""
    uv = light_uv(0, n, np.random.default_rng(seed).uniform(size=2))
    y, ny, weight = source.sample(uv)
    d = point - y
    d2 = np.einsum("ij,ij->i", d, d)
    w = d / np.sqrt(d2)[:, None]
    emits_all_ways = ~ny.any(axis=1)
    cos_y = np.where(emits_all_ways, 1.0, np.maximum(np.einsum("ij,ij->i", ny, w), 0.0))
    g = cos_y * np.maximum(-(w @ normal), 0.0) / d2
    rgb = g[:, None] * weight
    if source.shaping is not None:
        rgb = rgb * source.shaping.factor(w @ source.axis)
    return rgb.sum(axis=0) / n


RECEIVERS = [((0.3, -1.2, 0.4), (0.0, 1.0, 0.0)), ((1.5, -0.4, -0.6), (-0.6, 0.8, 0.0)),
             ((-0.2, 2.0, 1.1), (0.1, -0.9, -0.3))]
SHEAR = np.array([[1.3, 0.2, 0, 0], [0, 0.7, 0.3, 0], [0, 0, 1.1, 0], [0, 0, 0, 1.0]])

LIGHTS = {
    "round cylinder": lambda: mk("cylinder", at(rot(1, 30), (0.1, 0.2, 0)), radius=0.15, length=0.8),
    "sheared cylinder": lambda: mk("cylinder", SHEAR @ rot(2, 25), radius=0.15, length=0.8),
    "line": lambda: mk("cylinder", at(rot(1, 30), (0.1, 0.2, 0)), radius=0.15, length=0.8, treat_as_line=True),
    "sheared line": lambda: mk("cylinder", SHEAR @ rot(2, 25), radius=0.15, length=0.8, treat_as_line=True),
    "ellipsoid": lambda: mk("sphere", np.diag([3.0, 1.0, 0.5, 1]) @ rot(2, 40), radius=0.1),
    "round point": lambda: mk("sphere", np.diag([2.0, 2.0, 2.0, 1]), radius=0.05, treat_as_point=True),
    "ellipsoid point": lambda: mk("sphere", np.diag([3.0, 1.0, 0.5, 1]) @ rot(2, 40), radius=0.1,
                                  treat_as_point=True),
    "shaped cylinder": lambda: mk("cylinder", rot(0, -90), radius=0.15, length=0.8,
                                  shaping=Shaping(60.0, 0.4, 2.0, (1.0, 0.2, 0.0))),
    "shaped sphere": lambda: mk("sphere", rot(0, -70), radius=0.2, shaping=Shaping(45.0, 0.0, 0.0, (0, 0, 0))),
    "shaped disk": lambda: mk("disk", rot(0, -90), radius=0.3, shaping=Shaping(30.0, 0.5, 1.5, (0.0, 0.5, 1.0))),
}


@pytest.mark.parametrize("name", sorted(LIGHTS))
def test_samples_integrate_to_the_light_field(name):
    light = LIGHTS[name]()
    source = area_light_source(light)
    for p, n in RECEIVERS:
        nrm = np.asarray(n, float) / np.linalg.norm(n)
        want = lf.irradiance(light, np.asarray(p, float), nrm, n=128)
        got = estimate(source, np.asarray(p, float), nrm)
        np.testing.assert_allclose(got, want, rtol=3e-3, atol=3e-4 * np.abs(want).max(), err_msg=f"{name} at {p}")


def test_a_round_point_light_is_one_sample_of_intensity_pi_r2_l():
    light = LIGHTS["round point"]()
    source = area_light_source(light)
    assert source.batch == 1
    y, normals, weight = source.sample(np.array([[0.3, 0.9]]))
    np.testing.assert_allclose(y[0], light.position)
    assert not normals.any()
    np.testing.assert_allclose(weight[0], light.radiance * math.pi * 0.1 ** 2, rtol=1e-12)  # R = 2 x 0.05


def test_cylinder_samples_are_on_the_side_and_emit_outward():
    light = LIGHTS["sheared cylinder"]()
    y, normals, weight = area_light_source(light).sample(light_uv(0, 4096, np.zeros(2)))
    local = (y - light.position) @ np.linalg.inv(light.linear)
    np.testing.assert_allclose(np.hypot(local[:, 1], local[:, 2]), 0.15, rtol=1e-9)  # no end caps
    assert np.all(np.abs(local[:, 0]) <= 0.4 + 1e-12)
    outward = (y + 1e-4 * normals - light.position) @ np.linalg.inv(light.linear)
    assert np.all(np.hypot(outward[:, 1], outward[:, 2]) > 0.15)
    assert np.all(weight > 0)


def write_texture(path, image):
    import OpenImageIO as oiio

    spec = oiio.ImageSpec(image.shape[1], image.shape[0], 3, "float")
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(np.ascontiguousarray(image, np.float32))
    out.close()


def quadrant_texture(a, b, rows=6, cols=8):
    """Colour a in the image's top-left quadrant (row 0 = top), b elsewhere."""
    img = np.empty((rows, cols, 3))
    img[:] = b
    img[: rows // 2, : cols // 2] = a
    return img


def test_textured_rect_samples_follow_the_spec_orientation_and_integrate_exactly(tmp_path):
    """The schema: "a texture file's min coordinates should be at (+X, +Y) and max
    coordinates at (-X, -Y)": the image's top-left quadrant lies at local x > 0, y > 0.
    The reference is Lambert's polygon formula per quadrant (two colours, exact)."""
    a, b = np.array([4.0, 0.5, 0.0]), np.array([0.0, 0.2, 0.1])
    path = tmp_path / "quad.exr"
    write_texture(path, quadrant_texture(a, b))
    w, h = 1.2, 0.8
    m = at(rot(0, -90) @ rot(1, 20), (0.2, 1.0, -0.1))
    light = mk("rect", m, radiance=(1.5, 1.0, 2.0), width=w, height=h, texture_file=str(path))
    source = area_light_source(light)
    y, normals, weight = source.sample(light_uv(0, 2048, np.zeros(2)))
    local = (y - light.position) @ np.linalg.inv(light.linear)
    corner = (local[:, 0] > 0) & (local[:, 1] > 0)
    col, row = rect_texture_pixel(local[:, 0], local[:, 1], w, h)
    assert np.all((col[corner] < 0.5) & (row[corner] < 0.5))  # the lookup agrees with the drawing
    np.testing.assert_allclose(weight[corner], np.broadcast_to(weight[corner][0], weight[corner].shape), rtol=1e-12)
    texel = weight / source.power  # the texel's colour over its pdf ratio
    np.testing.assert_allclose(texel[~corner] / texel[~corner][:, 1:2], np.broadcast_to(b / b[1], texel[~corner].shape),
                               rtol=1e-12)
    # importance: the quadrant gets samples in proportion to its mean RGB, 1.5 x 1/4 against 0.1 x 3/4
    assert abs(corner.mean() - 1.5 / (1.5 + 3 * 0.1)) < 0.01
    np.testing.assert_allclose(np.abs(local[:, 2]), 0, atol=1e-12)
    for p, n in RECEIVERS[:2]:
        p, n = np.asarray(p, float), np.asarray(n, float) / np.linalg.norm(n)
        want = np.zeros(3)
        for sx in (1, -1):
            for sy in (1, -1):
                quad = np.array([[0, 0, 0], [sx * w / 2, 0, 0], [sx * w / 2, sy * h / 2, 0], [0, sy * h / 2, 0]])
                colour = a if (sx > 0 and sy > 0) else b
                if float((p - light.position) @ light.axis) > 0:
                    want += lf.polygon_irradiance(quad @ light.linear + light.position, p, n, light.radiance * colour)
        np.testing.assert_allclose(estimate(source, p, n), want, rtol=3e-3, atol=1e-4 * want.max())


def test_a_black_texture_emits_nothing(tmp_path):
    path = tmp_path / "black.exr"
    write_texture(path, np.zeros((2, 2, 3)))
    assert area_light_source(mk("rect", width=1.0, height=1.0, texture_file=str(path))) is None
