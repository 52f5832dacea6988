"""SH L2 light maps against numpy: projections of known incident radiance (a sun, a
textured dome, a rect light) and the irradiance they reconstruct.

The numpy basis is written from the seed's definition (K_lm and the associated Legendre
functions, without the Condon-Shortley phase), not from the shader's constants.
"""
from __future__ import annotations

from math import factorial

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas, texel_points
from rbvk.bake.solver import DistantSource
from rbvk.bake.loop import bake_of
from tests.gpu.test_bake_transport import quad, rect_samples

pytestmark = pytest.mark.gpu

LM = [(0, 0), (1, -1), (1, 0), (1, 1), (2, -2), (2, -1), (2, 0), (2, 1), (2, 2)]  # Sloan order l(l+1)+m
A = np.array([np.pi] + [2 * np.pi / 3] * 3 + [np.pi / 4] * 5)  # cosine-lobe convolution per coefficient


def legendre(l: int, m: int, x: np.ndarray) -> np.ndarray:
    """Associated Legendre P_l^m(x), m >= 0, without the Condon-Shortley phase."""
    s = np.sqrt(np.maximum(1 - x * x, 0))
    return {(0, 0): np.ones_like(x), (1, 0): x, (1, 1): s, (2, 0): (3 * x * x - 1) / 2, (2, 1): 3 * x * s,
            (2, 2): 3 * s * s}[(l, m)]


def seed_sh(w: np.ndarray) -> np.ndarray:
    """(..., 9) real SH at unit directions w (..., 3), theta from +z, phi from +x."""
    theta, phi = np.arccos(np.clip(w[..., 2], -1, 1)), np.arctan2(w[..., 1], w[..., 0])
    out = []
    for l, m in LM:
        k = np.sqrt((2 * l + 1) / (4 * np.pi) * factorial(l - abs(m)) / factorial(l + abs(m)))
        p = legendre(l, abs(m), np.cos(theta))
        out.append(k * p if m == 0 else np.sqrt(2) * k * p * (np.cos(m * phi) if m > 0 else np.sin(-m * phi)))
    return np.stack(out, axis=-1)


def hemisphere_grid(normal, n=400):
    """Midpoint quadrature over the hemisphere around `normal`: directions (N, 3), solid angles (N,)."""
    from rbvk.bundle.frame import basis_for_direction

    u, v = basis_for_direction(np.asarray(normal, float))
    ct = (np.arange(n) + 0.5) / n  # uniform in cos theta: equal solid angles
    ph = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    ct, ph = np.meshgrid(ct, ph, indexing="ij")
    st = np.sqrt(1 - ct ** 2)
    w = (st * np.cos(ph))[..., None] * u + (st * np.sin(ph))[..., None] * v + ct[..., None] * np.asarray(normal)
    return w.reshape(-1, 3), np.full(w.shape[0] * w.shape[1], 2 * np.pi / (2 * n * n))


def irradiance_l2(c: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """sum_k A_k c_k Y_k(n) for coefficients c (9,) at normals (N, 3)."""
    return seed_sh(normals) @ (A * c)


def sphere_normals(n=2000):
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    phi = i * np.pi * (3 - np.sqrt(5))
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def test_numpy_basis_is_orthonormal():
    """The reference itself: int Y_i Y_j = delta_ij (the seed's K_lm normalisation)."""
    w, dw = hemisphere_grid([0, 0, 1], 300)
    w2 = np.concatenate([w, -w]), np.concatenate([dw, dw])
    y = seed_sh(w2[0])
    np.testing.assert_allclose((y * w2[1][:, None]).T @ y, np.eye(9), atol=1e-4)


def floor_plane():
    plane = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])  # normal +y
    return plane, build_atlas(plane, np.zeros(2, int), texel_size=0.25)


def test_sh_l2_of_a_sun_is_its_irradiance_times_y_of_its_direction(bake_device):
    """A DistantLight of perpendicular irradiance E from l projects to c_k = E Y_k(l) on
    every lit texel (bounces = 0: all direct), all nine coefficients."""
    device, commands = bake_device
    plane, atlas = floor_plane()
    to_light = np.array([0.48, 0.8, -0.36])
    E = np.array([2.0, 1.0, 0.5])
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=2, bounces=0,
             resolution=64, distant=(DistantSource(to_light, E, angle_deg=0.0),), sh_order=2)
    assert r.sh.shape == (atlas.height, atlas.width, 9, 3)
    expected = seed_sh(to_light)[:, None] * E[None, :]  # (9, 3)
    got = r.sh[atlas.covered]
    np.testing.assert_allclose(np.median(got, axis=0), expected, atol=1e-3 * E.max())
    np.testing.assert_allclose(got.mean(axis=0), expected, rtol=0.01, atol=2e-3 * E.max())


def test_sun_irradiance_from_l2_against_the_numpy_reconstruction_and_the_exact_cosine(bake_device):
    """Irradiance reconstructed from the GPU's L2 coefficients of a sun, for normals all
    over the sphere: (a) equals numpy's L2 reconstruction of the exact coefficients
    E Y(l) to float precision; (b) differs from the exact E max(0, n.l) by no more than
    the L2 truncation bound 3/32 E (attained at the terminator, n.l = 0), overshoots by
    E / 16 facing the sun and rings down to -19/480 E behind it (the kernel
    3/32 + t/2 + 15/32 t^2 of t = n.l)."""
    device, commands = bake_device
    plane, atlas = floor_plane()
    to_light = np.array([0.0, 0.6, 0.8])
    E = 3.0
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=2, bounces=0,
             resolution=64, distant=(DistantSource(to_light, np.full(3, E), angle_deg=0.0),), sh_order=2)
    c_gpu = np.median(r.sh[atlas.covered][..., 0], axis=0)
    normals = sphere_normals()
    got = irradiance_l2(c_gpu, normals)
    reference = irradiance_l2(E * seed_sh(to_light), normals)
    np.testing.assert_allclose(got, reference, atol=1e-3 * E)
    t = normals @ to_light
    np.testing.assert_allclose(reference, E * (3 / 32 + t / 2 + 15 / 32 * t * t), atol=1e-5 * E)
    error = got - E * np.maximum(t, 0)
    assert np.abs(error).max() <= 3 / 32 * E * (1 + 1e-3) + 1e-3 * E
    assert np.abs(error).max() >= 0.09 * E  # the bound is reached: it is not loose
    assert abs(got[np.argmax(t)] - 17 / 16 * E) < 2e-3 * E
    assert got.min() >= -19 / 480 * E - 2e-3 * E and got.min() < -0.035 * E


def latlong_gradient(h=32, w=64):
    """A lat-long texture (rows: +Y pole at the top) with an elevation gradient in red,
    an azimuthal one in green; and the same functions of a world direction."""
    def radiance(d):
        u = np.mod(0.5 - np.arctan2(d[..., 0], d[..., 2]) / (2 * np.pi), 1.0)
        v = np.arccos(np.clip(d[..., 1], -1, 1)) / np.pi
        return np.stack([1 + 0.5 * np.cos(2 * np.pi * v), 1 + 0.4 * np.cos(2 * np.pi * u),
                         np.ones_like(u)], axis=-1)

    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    u, v = np.meshgrid(u, v)
    tex = np.stack([1 + 0.5 * np.cos(2 * np.pi * v), 1 + 0.4 * np.cos(2 * np.pi * u), np.ones_like(u)], axis=-1)
    return tex, radiance


def test_sh_l2_of_a_textured_dome_matches_numpy_quadrature(bake_device):
    """A plane (normal +y) under a lat-long DomeLight with gradients: the exchange's L2
    projection, averaged over texels, against numpy quadrature of
    int L(w) Y_k(w) min(1, cos / 0.01) dw over the upper hemisphere (the estimator's
    documented grazing clamp, sh_sample_weight), for all nine coefficients and channels."""
    device, commands = bake_device
    plane, atlas = floor_plane()
    tex, radiance = latlong_gradient()
    r = bake_of(device, commands, plane, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=4096, bounces=1,
             resolution=64, dome_radiance=(1.0, 1.0, 1.0), dome_texture=tex, dome_world_to_texture=np.eye(3),
             sh_order=2)
    w, dw = hemisphere_grid([0, 1, 0])
    clamp = np.minimum(1.0, w[:, 1] / 0.01)
    expected = (seed_sh(w) * (dw * clamp)[:, None]).T @ radiance(w)  # (9, 3)
    got = r.sh[atlas.covered].mean(axis=0)
    scale = expected[0]  # c00 per channel
    np.testing.assert_allclose(got, expected, atol=0.015 * scale.max())  # seen: 0.5 - 1 % (direction noise)
    # The red gradient has a y-dependence only: the x / z odd terms vanish, while the
    # green azimuthal cos(2 pi u) term shows in L22 and L20 differently from red.
    assert abs(expected[8, 1] - expected[8, 0]) > 0.05 * scale.max()


def test_sh_l2_of_a_rect_light_matches_numpy_quadrature(bake_device):
    """The explicit area-light pass: a 1 x 1 m light 1.5 m above a floor; per texel, the L2
    projection of its incident radiance against numpy quadrature over the light's
    solid angle (int L Y_k dw), and the L2 irradiance at the floor's normal against
    the pass's own irradiance within the rigorous L2 bound 3/32 int L dw."""
    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    atlas = build_atlas(floor, np.zeros(2, int), texel_size=0.2)
    corners = np.array([[-0.5, 1.5, -0.5], [0.5, 1.5, -0.5], [0.5, 1.5, 0.5], [-0.5, 1.5, 0.5]])
    L = 2.0
    light = rect_samples(corners[0], corners[1] - corners[0], corners[3] - corners[0], [0, -1, 0], [L] * 3)
    r = bake_of(device, commands, floor, np.zeros((2, 3)), np.zeros((2, 3)), atlas, directions=2, bounces=0,
             resolution=64, area_lights=(light,), target_error=0.005, sh_order=2)
    pts = texel_points(atlas, floor).reshape(atlas.height, atlas.width, 2, 4)
    full = atlas.covered & (atlas.texel_area > 0.99 * 0.04)
    p = pts[full][:, 0, :3]
    n = 100
    g = (np.arange(n) + 0.5) / n
    q = corners[0] + g[:, None, None] * (corners[1] - corners[0]) + g[None, :, None] * (corners[3] - corners[0])
    q = q.reshape(-1, 3)
    rel = q[None] - p[:, None]  # (texels, samples, 3) towards the light
    d2 = (rel ** 2).sum(-1)
    w = rel / np.sqrt(d2)[..., None]
    solid = w[..., 1] / d2 / n ** 2  # cos at the light (normal -y) dA / d^2, light area 1
    expected = L * np.einsum("tsk,ts->tk", seed_sh(w), solid)  # (texels, 9)
    got = r.sh[full][..., 0]
    np.testing.assert_allclose(got, expected, atol=0.02 * expected[:, 0].max())
    e_l2 = np.einsum("tk,tk->t", seed_sh(np.array([0.0, 1.0, 0.0]))[None] * A, got)
    bound = 3 / 32 * got[:, 0] / seed_sh(np.array([0.0, 0.0, 1.0]))[0]
    assert np.all(np.abs(e_l2 - r.irradiance[full][:, 0]) <= bound * 1.02)


def rotation(axis, degrees):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    t = np.radians(degrees)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(t) * k + (1 - np.cos(t)) * k @ k


RENDER_STAGE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
%s
    def Camera "cam"
    {
        float focalLength = 18
        float horizontalAperture = 24
        float verticalAperture = 18
        float2 clippingRange = (0.1, 100)
        double3 xformOp:translate = (0, 0, 5)
        uniform token[] xformOpOrder = ["xformOp:translate"]
    }
}
"""


def test_render_evaluates_l2_and_l1_irradiance_at_each_face_normal(bake_device, tmp_path):
    """`rbvk render` of a hand-written bake whose SH maps are constant: four quads facing
    the camera with different normals, two with L2 maps, one with L1, one with only an
    irradiance map; every covered pixel must be albedo / pi * max(0, E(n)) with E the
    numpy cosine-lobe reconstruction from the stored (half-float) coefficients, or the
    irradiance map for the L0 quad (per covered fraction: an edge pixel's samples see
    one quad or the background)."""
    from rbvk.bake.textures import read_exr, write_exr
    from rbvk.render.offline import render_baked
    from rbvk.usd_io.bake_layer import BakedMesh, write_bake_layer

    device, commands = bake_device
    rng = np.random.default_rng(7)
    c = rng.uniform(-0.6, 0.6, (9, 3))
    c[0] = [2.0, 1.5, 1.0]
    names = ["L00", "L1m1", "L10", "L11", "L2m2", "L2m1", "L20", "L21", "L22"]
    tex = tmp_path / "textures"
    files = {}
    for k, name in enumerate(names):
        write_exr(tex / f"b.sh.{name}.exr", np.broadcast_to(c[k], (8, 8, 3)), {})
        files[name] = f"textures/b.sh.{name}.exr"
    irradiance = np.array([7.0, 5.0, 3.0])
    write_exr(tex / "b.irradiance.exr", np.concatenate([np.broadcast_to(irradiance, (8, 8, 3)),
                                                        np.ones((8, 8, 1))], axis=2), {})
    stored = np.stack([read_exr(tex / f"b.sh.{n}.exr")[0, 0, :3] for n in names])  # as half floats
    local = np.array([[-0.35, -0.35, 0], [0.35, -0.35, 0], [0.35, 0.35, 0], [-0.35, 0.35, 0]])
    quads = {"a": ([-1.5, 0, 0], np.eye(3), 2), "b": ([-0.5, 0, 0], rotation([0, 1, 0], 55), 2),
             "c": ([0.5, 0, 0], rotation([1, 0, 0], -60), 1), "d": ([1.5, 0, 0], rotation([1, 1, 0], 40), 0)}
    prims = ""
    for name, (centre, rot, _) in quads.items():
        pts = ", ".join("(%.9g, %.9g, %.9g)" % tuple(p) for p in (local @ rot.T + centre))
        prims += (f'    def Mesh "{name}"\n    {{\n        int[] faceVertexCounts = [4]\n'
                  f'        int[] faceVertexIndices = [0, 1, 2, 3]\n        point3f[] points = [{pts}]\n'
                  '        uniform token subdivisionScheme = "none"\n    }\n')
    src = tmp_path / "scene.usda"
    src.write_text(RENDER_STAGE % prims)
    st1 = np.array([[0.3, 0.3], [0.7, 0.3], [0.7, 0.7], [0.3, 0.7]])
    out = tmp_path / "b.usda"
    write_bake_layer(src, out, [BakedMesh(f"/World/{n}", st1, sh_order=order) for n, (_, _, order) in quads.items()],
                     "textures/b.irradiance.exr", "textures/b.irradiance.exr", {}, files)
    rgba = render_baked(device, commands, out, "/World/cam", 160, 120).astype(np.float64)
    albedo = 0.18  # the spec's fallback: no material bound
    covered = rgba[..., 3] > 0  # the covered fraction: edge pixels are part quad, part background
    image = rgba[..., :3] / np.where(covered, rgba[..., 3], 1.0)[..., None]
    matched = np.zeros(covered.shape, bool)
    for name, (_, rot, order) in quads.items():
        normal = rot @ [0.0, 0.0, 1.0]
        n = (order + 1) ** 2
        e = irradiance if order == 0 else np.maximum(0.0, (seed_sh(normal)[:n] * A[:n]) @ stored[:n])
        expected = albedo / np.pi * e
        hit = np.all(np.abs(image - expected) <= 1e-4 * np.abs(expected).max(), axis=2)
        assert expected.min() > 0.01 and hit.sum() > 100, (name, expected, hit.sum())
        matched |= hit
    assert np.array_equal(matched, covered)
