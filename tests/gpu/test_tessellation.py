"""tessellation.glsl against numpy, and the tessellated bundle against analytic surfaces."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.geometry import Displacement
from tests.gpu.bundle_lists import trace_gpu
from tests.gpu.kernels import run_kernel
from tests.reference.raycast import closed_mesh_icosphere

pytestmark = pytest.mark.gpu


def phong_reference(p, n, b, alpha):
    """Boubekeur & Alexa 2008, written independently of the GLSL."""
    lin = np.einsum("ki,kij->kj", b, p)
    proj = lin[:, None, :] - np.einsum("kij,kij->ki", lin[:, None, :] - p, n)[..., None] * n
    return (1 - alpha)[:, None] * lin + alpha[:, None] * np.einsum("ki,kij->kj", b, proj)


def test_phong_and_displacement_module_matches_numpy(device, commands):
    rng = np.random.default_rng(0)
    k = 1000
    p = rng.normal(size=(k, 3, 3))
    n = rng.normal(size=(k, 3, 3))
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    b = rng.dirichlet([1, 1, 1], size=k)
    alpha = rng.uniform(0, 1, k)
    height, scale = rng.uniform(0, 1, k), rng.uniform(-0.5, 0.5, k)
    data = np.zeros((k, 8, 4), np.float32)
    data[:, 0:3, :3], data[:, 3:6, :3] = p, n
    data[:, 6, :3], data[:, 6, 3] = b, alpha
    data[:, 7, 0], data[:, 7, 1] = height, scale
    out = run_kernel(device, commands, "tests/tessellation_probe.comp", data, np.float32, k * 8,
                     np.array([k], np.uint32), groups=-(-k // 64)).reshape(k, 2, 4)
    expected = phong_reference(p, n, b, alpha)
    normal = np.einsum("ki,kij->kj", b, n)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(out[:, 0, :3], expected, atol=2e-5)
    np.testing.assert_allclose(out[:, 1, :3], expected + normal * (height * scale)[:, None], atol=2e-5)


def height_field(u, v):
    return 0.5 + 0.25 * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * v)


def displaced_quad(tex=512, scale=0.2, level=64.0):
    quad = np.array([[[-1, -1, 0], [1, -1, 0], [1, 1, 0]], [[-1, -1, 0], [1, 1, 0], [-1, 1, 0]]], float)
    uvs = (quad[..., :2] + 1) / 2
    normals = np.broadcast_to([0.0, 0.0, 1.0], quad.shape).copy()
    centres = (np.arange(tex) + 0.5) / tex  # texel centres, as Vulkan samples them
    hmap = height_field(centres[None, :], centres[:, None])  # [row = v, col = u]
    return quad, Displacement(normals, uvs, hmap, scale=scale, tess_level=level)


def displaced_heights(device, commands, level):
    quad, disp = displaced_quad(level=level)
    gpu = trace_gpu(device, commands, quad, np.array([0.0, 0.0, -1.0]), 128, displacement=disp)
    f = gpu.frame
    s = -f.radius + (gpu.x + 0.5) * f.pixel_size
    t = -f.radius + (gpu.y + 0.5) * f.pixel_size
    world = f.center + s[:, None] * f.u + t[:, None] * f.v  # on the plane through the centre
    z = f.center[2] - gpu.depth  # d = -z: depth = -(z - c_z)
    inside = (np.abs(world[:, 0]) < 0.99) & (np.abs(world[:, 1]) < 0.99)
    expected = disp.scale * height_field((world[:, 0] + 1) / 2, (world[:, 1] + 1) / 2)
    assert inside.sum() > 0.9 * (1.98 / f.pixel_size) ** 2  # the whole quad was covered
    assert gpu.counts.max() == 1  # a height field seen from above: one surface per ray
    return np.abs(z - expected)[inside].max()


def test_displaced_plane_matches_the_height_field(device, commands):
    """GPU tessellation + height-map displacement in the bundle: fragments lie on
    z = scale * h(u, v) within linear interpolation's bound, and the error falls as the
    square of the segment length (second order), so the stages really refine."""
    errors = {level: displaced_heights(device, commands, level) for level in (1.0, 16.0, 64.0)}
    # Linear interpolation on triangles of longest edge sqrt(2)/level (uv) with
    # |D^2 h| <= 2 * 0.25 * (2 pi)^2: err <= 0.5 * 4.93 * 2 / level^2 * scale = 9.6e-4 at 64.
    assert errors[64.0] < 9.6e-4
    assert errors[16.0] / errors[64.0] > 8, errors
    assert errors[1.0] > 0.02, "without refinement the flat quad misses the height field"


def test_phong_tessellation_rounds_a_coarse_sphere(device, commands):
    """Phong tessellation with vertex normals pulls a 80-face icosphere towards the true
    sphere: fragments' radial error shrinks against the flat tessellation."""
    sphere = closed_mesh_icosphere(1)
    normals = sphere / np.linalg.norm(sphere, axis=2, keepdims=True)
    uvs = np.zeros(sphere.shape[:2] + (2,))
    errors = {}
    for alpha in (0.0, 0.75):
        disp = Displacement(normals, uvs, np.zeros((1, 1)), scale=0.0, tess_level=16.0, phong_alpha=alpha)
        d = np.array([0.3, 0.5, 0.81])
        d /= np.linalg.norm(d)
        gpu = trace_gpu(device, commands, sphere, d, 96, displacement=disp)
        f = gpu.frame
        s = -f.radius + (gpu.x + 0.5) * f.pixel_size
        t = -f.radius + (gpu.y + 0.5) * f.pixel_size
        points = f.center + s[:, None] * f.u + t[:, None] * f.v + gpu.depth[:, None] * f.direction
        errors[alpha] = np.abs(np.linalg.norm(points, axis=1) - 1.0).mean()
        assert np.all(gpu.counts % 2 == 0), "tessellated closed mesh must stay watertight"
    assert errors[0.75] < 0.4 * errors[0.0], errors
