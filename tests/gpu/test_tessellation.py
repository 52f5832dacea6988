"""tessellation.glsl against numpy, and the tessellated bundle against analytic surfaces."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle import tessellation as cpu
from rbvk.bundle.geometry import BundleGeometry, Displacement
from rbvk.bundle.tracer import RayBundleTracer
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
    # the numpy mirror the bake uses for its texel points gives the GPU's points
    for i in range(0, k, 97):
        disp = Displacement(n[i:i + 1], np.zeros((1, 3, 2)), np.full((1, 1), height[i]), scale=scale[i],
                            phong_alpha=alpha[i])
        mirror = cpu.surface_points(p[i:i + 1], n[i:i + 1], np.zeros((1, 3, 2)), b[i:i + 1], disp)
        np.testing.assert_allclose(out[i, 1, :3], mirror[0], atol=2e-5)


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


def test_gpu_displaced_surface_matches_the_numpy_mirror(device, commands):
    """A coarse random height map (bilinear between 6 x 6 texels) on a quad seen from
    above: every fragment's height is the numpy mirror's surface point (same Phong,
    same displacement, same linear clamp-to-edge sampling) at that pixel, within the
    micro-triangles' linear interpolation of the bilinear surface."""
    rng = np.random.default_rng(3)
    hmap = rng.uniform(0, 1, (6, 6))
    quad, _ = displaced_quad()
    uvs = (quad[..., :2] + 1) / 2
    normals = np.broadcast_to([0.0, 0.0, 1.0], quad.shape).copy()
    disp = Displacement(normals, uvs, hmap, scale=0.1, tess_level=64.0)
    gpu = trace_gpu(device, commands, quad, np.array([0.0, 0.0, -1.0]), 128, displacement=disp)
    f = gpu.frame
    s = -f.radius + (gpu.x + 0.5) * f.pixel_size
    t = -f.radius + (gpu.y + 0.5) * f.pixel_size
    world = f.center + s[:, None] * f.u + t[:, None] * f.v
    z = f.center[2] - gpu.depth
    inside = (np.abs(world[:, 0]) < 0.99) & (np.abs(world[:, 1]) < 0.99)
    uv = (world[inside, :2] + 1) / 2
    # barycentrics of (u, v) in triangle 0 (u > v) or 1 of the quad
    tri = np.where(uv[:, 0] >= uv[:, 1], 0, 1)
    e0, e1 = uvs[tri, 1] - uvs[tri, 0], uvs[tri, 2] - uvs[tri, 0]
    ep = uv - uvs[tri, 0]
    det = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    w1 = (ep[:, 0] * e1[:, 1] - ep[:, 1] * e1[:, 0]) / det
    w2 = (e0[:, 0] * ep[:, 1] - e0[:, 1] * ep[:, 0]) / det
    b = np.stack([1 - w1 - w2, w1, w2], axis=1)
    expected = cpu.surface_points(quad[tri], normals[tri], uvs[tri], b, disp)[:, 2]
    # A micro-edge of 2 sqrt(2) / 64 across a kink of the bilinear map (slope change at
    # most 2 * 6 * 0.1 per unit) leaves at most 1/4 edge x slope change: 0.013.
    err = np.abs(z[inside] - expected)
    assert err.max() < 0.013 and err.mean() < 0.002, (err.max(), err.mean())


def test_a_scene_without_displacement_builds_no_tessellation_pipeline(device, commands):
    quad, disp = displaced_quad()
    with BundleGeometry(device, commands, quad) as flat, RayBundleTracer(device, flat, 32) as tracer:
        assert set(tracer.raster.pipelines) == {(v, False) for v in ("append", "count", "counter_only")}
        assert flat.height_image is None and len(flat.buffers) == 1 and tracer.tess_level == 0.0
    with BundleGeometry(device, commands, quad, displacement=disp) as shaped, \
            RayBundleTracer(device, shaped, 32) as tracer:
        assert set(tracer.raster.pipelines) == {(v, True) for v in ("append", "count", "counter_only")}


def test_mixed_scene_tessellates_only_the_displaced_triangles_and_keeps_ids(device, commands):
    """Two displaced quads around a flat one: fragments of every triangle keep its input
    id, the flat quad stays at z = 0 and the displaced ones at the height field."""
    quad, disp = displaced_quad(tex=64, level=16.0)
    tris = np.concatenate([quad + [-2.5, 0, 0], quad, quad + [2.5, 0, 0]])
    mask = np.array([True, True, False, False, True, True])
    uvs = np.concatenate([disp.uvs] * 3)
    normals = np.concatenate([disp.normals] * 3)
    mixed = Displacement(normals, uvs, disp.height_map, scale=0.2, tess_level=16.0, displaced=mask)
    gpu = trace_gpu(device, commands, tris, np.array([0.0, 0.0, -1.0]), 192, displacement=mixed)
    f = gpu.frame
    s = -f.radius + (gpu.x + 0.5) * f.pixel_size
    t = -f.radius + (gpu.y + 0.5) * f.pixel_size
    x = (f.center + s[:, None] * f.u + t[:, None] * f.v)[:, 0]
    z = f.center[2] - gpu.depth
    assert set(np.unique(gpu.tri_id)) == set(range(6))
    centre_quad = np.abs(x) < 0.95
    assert np.all((gpu.tri_id[centre_quad] == 2) | (gpu.tri_id[centre_quad] == 3))
    assert np.abs(z[centre_quad]).max() < 1e-5
    sides = np.abs(x) > 1.6
    assert np.all(mask[gpu.tri_id[sides]]) and z[sides].min() > 0.2 * 0.2
