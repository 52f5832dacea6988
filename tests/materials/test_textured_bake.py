"""Textured materials in the bake: per-texel albedo and emission in the transport and in
the preview `lit` map, against analytic and numpy answers."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("OpenImageIO")

from rbvk.bake.atlas import build_atlas, texel_points
from rbvk.bake.pipeline import load_scene, texel_materials
from rbvk.bake.solver import DistantSource
from rbvk.bake.loop import bake_of
from tests.materials.scenes import plain_mesh, stage, textured_mesh, write_image

pytestmark = pytest.mark.gpu

FLOOR = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]  # normal +y
FLOOR_ST = [(0, 0), (0, 1), (1, 1), (1, 0)]  # s = (x + 1) / 2, t = (z + 1) / 2
DOME = '''def DomeLight "Sky"
{
    float inputs:intensity = 1.5
}
'''


def srgb_decode(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def checker_bytes(n=64, square=8):
    i, j = np.meshgrid(np.arange(n) // square, np.arange(n) // square)
    dark = (i + j) % 2 == 0
    return np.where(dark[..., None], [40, 90, 200], [230, 200, 60])


def test_checker_floor_under_a_uniform_dome_is_albedo_times_L(tmp_path, bake_device):
    """E = pi L everywhere on a lone floor, so lit = albedo(st) L texel by texel: an 8-bit
    sRGB checker of 8 x 8 checks (0.25 m, 8 texture texels each) at 0.125 m light-map
    texels, against the decoded bytes."""
    write_image(tmp_path / "tex.png", checker_bytes(), "uint8")
    path = stage(tmp_path / "floor.usda", textured_mesh("Floor", FLOOR, FLOOR_ST), DOME)
    scene = load_scene(path, None)
    assert not [w for w in scene.warnings if "mean" in w], scene.warnings
    atlas = build_atlas(scene.triangles, scene.groups, 0.125)
    albedo, emission = texel_materials(scene, atlas)
    device, commands = bake_device
    r = bake_of(device, commands, scene.triangles, albedo, emission, atlas, 512, 2, 128, 0, scene.dome,
             target_error=None)
    lit = albedo * r.irradiance / np.pi + emission
    # texels whose footprint lies inside one check: its decoded colour, times L
    p = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    s, t = (p[..., 0] + 1) / 2, (p[..., 2] + 1) / 2
    col, row = np.floor(s * 8).astype(int), np.floor((1 - t) * 8).astype(int)
    margin = 0.0625 / 2 + 1 / 128 + 1e-3  # half a light-map texel and the bilinear blur, in st
    interior = atlas.covered & (atlas.texel_area > 0.99 * 0.125 ** 2) & \
        (np.abs(s * 8 - np.round(s * 8)) * 0.125 > margin) & (np.abs(t * 8 - np.round(t * 8)) * 0.125 > margin)
    assert interior.sum() > 50
    want = srgb_decode(checker_bytes()[8 * row[interior], 8 * col[interior]] / 255.0) * 1.5
    np.testing.assert_allclose(albedo[interior], want / 1.5, atol=1e-6)
    ratio = lit[interior] / want  # E / (pi L): 1 up to the gathering noise
    assert abs(ratio.mean() - 1) < 0.01, ratio.mean()
    np.testing.assert_allclose(ratio, 1, rtol=0.05)
    # both colours are present: per texel, not a mean
    assert len(np.unique(np.round(albedo[interior][:, 0], 4))) == 2


def test_textured_wall_bleeds_its_colours_onto_a_white_floor(tmp_path, bake_device):
    """A sun shines horizontally on a 2 x 1 m wall whose albedo texture is red on its
    -z half and green on its +z half; the floor (edge-on to the sun, so unlit directly)
    receives the wall's reflected light: E(x) = sum over the wall of
    L(y) cos cos / |x - y|^2 dA with L = a(y) E_sun / pi, by numpy midpoint quadrature."""
    red, green = np.array([0.8, 0.1, 0.1]), np.array([0.1, 0.7, 0.2])
    n = 64
    z_half = (np.arange(n) >= n // 2)[None, :].repeat(n, 0)  # image columns: s along +z
    write_image(tmp_path / "wall.exr", np.where(z_half[..., None], green, red))
    wall = [(0, 0, -1), (0, 1, -1), (0, 1, 1), (0, 0, 1)]  # x = 0, normal +x
    wall_st = [(0, 0), (0, 1), (1, 1), (1, 0)]  # s = (z + 1) / 2, t = y
    floor = [(0, 0, -1), (0, 0, 1), (2, 0, 1), (2, 0, -1)]  # normal +y
    path = stage(tmp_path / "bleed.usda", textured_mesh("Wall", wall, wall_st, file="wall.exr"),
                 plain_mesh("Floor", floor, "            color3f inputs:diffuseColor = (1, 1, 1)"))
    scene = load_scene(path, None)
    atlas = build_atlas(scene.triangles, scene.groups, 0.1)
    albedo, emission = texel_materials(scene, atlas)
    e_sun = 4.0
    sun = DistantSource(np.array([1.0, 0.0, 0.0]), np.full(3, e_sun), angle_deg=0.0)
    device, commands = bake_device
    r = bake_of(device, commands, scene.triangles, albedo, emission, atlas, 4096, 1, 192, 0, np.zeros(3),
             distant=(sun,), target_error=None)
    p = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    on_floor = atlas.covered & (scene.groups[np.maximum(atlas.texel_triangle, 0)] == 1) & \
        (atlas.texel_area > 0.99 * 0.01) & (p[..., 0] > 0.35) & (p[..., 0] < 1.6) & (np.abs(p[..., 2]) < 0.8)
    # numpy: the wall as 200 x 100 patches
    zs = (np.arange(200) + 0.5) / 200 * 2 - 1
    ys = (np.arange(100) + 0.5) / 100
    Z, Y = np.meshgrid(zs, ys)
    a = np.where((Z >= 0)[..., None], green, red)
    L = a * e_sun / np.pi
    dA = (2 / 200) * (1 / 100)
    x = p[on_floor]
    d = np.stack([np.zeros_like(Z), Y, Z], axis=-1)[None] - x[:, None, None, :]  # floor point -> wall
    r2 = (d ** 2).sum(-1)
    cos_floor = d[..., 1] / np.sqrt(r2)
    cos_wall = -d[..., 0] / np.sqrt(r2)
    want = np.einsum("nij,ijc->nc", cos_floor * cos_wall / r2 * dA, L)
    got = r.irradiance[on_floor]
    assert abs(got.sum() / want.sum() - 1) < 0.03
    np.testing.assert_allclose(got, want, rtol=0.1, atol=0.02 * want.max())
    # the red/green ratio follows the wall's halves: near z = -0.6 red dominates, near +0.6 green
    for side, channel in ((-1, 0), (1, 1)):
        sel = np.sign(x[:, 2]) == side
        ratio_got = got[sel, 0].sum() / got[sel, 1].sum()
        ratio_want = want[sel, 0].sum() / want[sel, 1].sum()
        assert abs(ratio_got / ratio_want - 1) < 0.05, (side, ratio_got, ratio_want)
    assert want[x[:, 2] < -0.3, 0].mean() > 1.5 * want[x[:, 2] < -0.3, 1].mean()


def test_emissive_texture_lights_the_floor_per_texel(tmp_path, bake_device):
    """A ceiling whose emissiveColor texture is bright on one half only: the floor under
    the bright half receives more, as numpy quadrature of the emitting half says."""
    n = 32
    half = (np.arange(n) < n // 2)[None, :].repeat(n, 0)  # s < 0.5 emits
    write_image(tmp_path / "glow.exr", np.where(half[..., None], [2.0, 2.0, 2.0], [0.0, 0.0, 0.0]))
    ceiling = [(-1, 1, -1), (1, 1, -1), (1, 1, 1), (-1, 1, 1)]  # normal -y
    ceiling_st = [(0, 0), (1, 0), (1, 1), (0, 1)]  # s = (x + 1) / 2
    path = stage(tmp_path / "glow.usda",
                 textured_mesh("Ceiling", ceiling, ceiling_st, input_name="emissiveColor", file="glow.exr",
                               surface="            color3f inputs:diffuseColor = (0, 0, 0)"),
                 plain_mesh("Floor", FLOOR, "            color3f inputs:diffuseColor = (0, 0, 0)"))
    scene = load_scene(path, None)
    atlas = build_atlas(scene.triangles, scene.groups, 0.125)
    albedo, emission = texel_materials(scene, atlas)
    device, commands = bake_device
    r = bake_of(device, commands, scene.triangles, albedo, emission, atlas, 2048, 1, 128, 0, np.zeros(3),
             target_error=None)
    p = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    floor = atlas.covered & (scene.groups[np.maximum(atlas.texel_triangle, 0)] == 1) & \
        (atlas.texel_area > 0.99 * 0.125 ** 2)
    x = p[floor]
    xs = (np.arange(100) + 0.5) / 100 - 1  # the emitting half x in [-1, 0]
    zs = (np.arange(200) + 0.5) / 100 - 1
    X, Z = np.meshgrid(xs, zs)
    d = np.stack([X, np.ones_like(X), Z], -1)[None] - x[:, None, None]
    r2 = (d ** 2).sum(-1)
    want = 2.0 * ((d[..., 1] / np.sqrt(r2)) ** 2 / r2).sum(axis=(1, 2)) * 0.01 * 0.01
    got = r.irradiance[floor][:, 0]
    np.testing.assert_allclose(got, want, rtol=0.08, atol=0.02 * want.max())
    assert got[x[:, 0] < -0.5].mean() > 2 * got[x[:, 0] > 0.5].mean()
