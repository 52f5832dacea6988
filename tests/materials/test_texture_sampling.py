"""UsdUVTexture evaluation on the CPU (rbvk.bake.texel_materials) against scipy's bilinear
interpolation, the sRGB formula, and footprint means of a texture finer than a texel."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("OpenImageIO")
ndimage = pytest.importorskip("scipy.ndimage")

from rbvk.bake.texel_materials import _decoded, sample_texture, texel_material_maps
from rbvk.usd_io.materials import Texture, UVTransform, load_materials
from tests.materials.scenes import stage, textured_mesh, write_image

FLOOR = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]  # normal +y
FLOOR_ST = [(0, 0), (0, 1), (1, 1), (1, 0)]  # s = (x + 1) / 2, t = (z + 1) / 2


def srgb_decode(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def float_texture(tmp_path, pixels, **kw) -> Texture:
    path = write_image(tmp_path / "t.exr", pixels)
    _decoded.cache_clear()
    h, w, c = pixels.shape
    return Texture(file=str(path), asset="t.exr", color_space="raw", source_color_space="raw",
                   output="rgb", width=w, height=h, channels=c, pixel_format="float", **kw)


SCIPY_MODE = {"repeat": "grid-wrap", "clamp": "nearest", "mirror": "reflect", "black": "grid-constant"}


def scipy_lookup(pixels, st, wrap):
    """Bilinear between texel centres, row (1 - t) h, scipy's boundary modes."""
    h, w = pixels.shape[:2]
    x, y = st[:, 0] * w - 0.5, (1 - st[:, 1]) * h - 0.5
    return np.stack([ndimage.map_coordinates(pixels[..., c], [y, x], order=1, mode=SCIPY_MODE[wrap], cval=0.0)
                     for c in range(pixels.shape[2])], axis=1)


@pytest.mark.parametrize("wrap", ["repeat", "clamp", "mirror", "black"])
def test_bilinear_lookup_and_wrap_modes_match_scipy(tmp_path, wrap):
    rng = np.random.default_rng(3)
    pixels = rng.uniform(size=(5, 7, 3))
    tex = float_texture(tmp_path, pixels, wrap_s=wrap, wrap_t=wrap)
    st = rng.uniform(-1.5, 2.5, size=(4000, 2))
    np.testing.assert_allclose(sample_texture(tex, st), scipy_lookup(pixels, st, wrap), atol=1e-6)


def test_scale_bias_transform_and_single_channel_output(tmp_path):
    rng = np.random.default_rng(4)
    pixels = rng.uniform(size=(6, 4, 4))
    xf = UVTransform(scale=(2.0, 0.5), rotation=30.0, translation=(0.1, -0.2))
    tex = float_texture(tmp_path, pixels, wrap_s="repeat", wrap_t="repeat", uv_transform=xf,
                        scale=(2.0, 0.5, 1.0, 3.0), bias=(0.1, 0.0, -0.2, 0.05))
    st = rng.uniform(0, 1, size=(500, 2))
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    scaled = st * [2.0, 0.5]
    moved = np.stack([scaled[:, 0] * c - scaled[:, 1] * s, scaled[:, 0] * s + scaled[:, 1] * c], 1) + [0.1, -0.2]
    raw = np.concatenate([scipy_lookup(pixels, moved, "repeat")], axis=1)
    want = raw * [2.0, 0.5, 1.0, 3.0] + [0.1, 0.0, -0.2, 0.05]
    np.testing.assert_allclose(sample_texture(tex, st), want[:, :3], atol=1e-6)
    np.testing.assert_allclose(sample_texture(replace(tex, output="a"), st), np.repeat(want[:, 3:], 3, 1), atol=1e-6)


def test_srgb_and_raw_decoding_of_an_8_bit_texture(tmp_path):
    """auto is sRGB for an 8-bit RGBA image (alpha stays linear); raw reads byte / 255."""
    rng = np.random.default_rng(5)
    data = rng.integers(0, 256, size=(4, 4, 4))
    write_image(tmp_path / "tex.png", data, "uint8")
    path = None
    for cs, extra in (("auto", ""), ("sRGB", '            token inputs:sourceColorSpace = "sRGB"'),
                      ("raw", '            token inputs:sourceColorSpace = "raw"')):
        path = stage(tmp_path / f"{cs}.usda", textured_mesh("Floor", FLOOR, FLOOR_ST, extra_texture=extra))
        tex = load_materials(str(path), ["/Floor"])["/Floor"].diffuse_color.texture
        assert tex.color_space == ("raw" if cs == "raw" else "sRGB")
        # texel centres: exact texel values
        st = np.array([[(1 + 0.5) / 4, 1 - (2 + 0.5) / 4]])  # column 1, row 2
        got = sample_texture(tex, st)[0]
        byte = data[2, 1, :3] / 255.0
        np.testing.assert_allclose(got, byte if cs == "raw" else srgb_decode(byte), atol=1e-6)
        alpha = sample_texture(replace(tex, output="a"), st)[0, 0]
        assert alpha == pytest.approx(data[2, 1, 3] / 255.0, abs=1e-6)


def test_texel_footprint_filters_a_texture_finer_than_a_texel(tmp_path):
    """A 64 x 64 checker of one-texture-texel squares on a 2 m floor baked at 0.25 m
    texels (8 x 8 checks a light-map texel): every texel's albedo is the checker's mean,
    0.5 (0.2 + 0.8), not whichever check the texel centre hits; a coarse checker (squares
    of 16 texture texels, 2 light-map texels) keeps its checks (footprint means against
    dense numpy sampling)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.pipeline import load_scene

    for square, label in ((1, "fine"), (16, "coarse")):
        i, j = np.meshgrid(np.arange(64) // square, np.arange(64) // square)
        grey = np.where((i + j) % 2 == 0, 0.2, 0.8)
        write_image(tmp_path / f"{label}.exr", np.repeat(grey[..., None], 3, axis=2))
        path = stage(tmp_path / f"{label}.usda", textured_mesh("Floor", FLOOR, FLOOR_ST, file=f"{label}.exr",
                                                               extra_texture='            token inputs:wrapS = "repeat"\n'
                                                                             '            token inputs:wrapT = "repeat"'))
        scene = load_scene(path, None)
        atlas = build_atlas(scene.triangles, scene.groups, 0.25)
        warnings = []
        albedo, _, textured = texel_material_maps(atlas, scene.meshes, scene.materials, scene.stage, scene.albedo,
                                                  scene.emission, warnings)
        assert textured and not warnings
        got = albedo[atlas.covered][:, 0]
        want = reference_footprint_means(atlas, scene.triangles, grey)[atlas.covered]
        if label == "fine":
            np.testing.assert_allclose(got, 0.5, atol=0.03)
        else:
            assert got.min() < 0.3 and got.max() > 0.7  # the checks survive
        # the sub-sample grid resolves a sliver of surface in a border texel only coarsely
        full = atlas.texel_area[atlas.covered] > 0.2 * 0.25 ** 2
        np.testing.assert_allclose(got[full], want[full], atol=0.02)
        np.testing.assert_allclose(got, want, atol=0.05)


def _s(x, z):
    # corners: (-1,-1)->s0, (-1,1)->s0, (1,1)->s1, (1,-1)->s1: s = (x + 1) / 2
    return (x + 1) / 2


def _t(x, z):
    # corners: (-1,-1)->t0, (-1,1)->t1, (1,1)->t1, (1,-1)->t0: t = (z + 1) / 2
    return (z + 1) / 2


def reference_footprint_means(atlas, triangles, grey, per_side=32):
    """Mean of the bilinear texture over each texel's square in the atlas, sampled densely
    on the texel's owner triangle's plane (the floor: st linear in position)."""
    h, w = atlas.height, atlas.width
    # the floor's two triangles must share one affine uv -> world map (one chart), so the
    # owner's plane extended past its edge is the other triangle
    uv, p = atlas.uvs[0], triangles[0]
    m = np.array([uv[1] - uv[0], uv[2] - uv[0]]).T
    b12 = np.linalg.solve(m, (atlas.uvs[1] - uv[0]).T).T
    np.testing.assert_allclose(p[0] + b12[:, :1] * (p[1] - p[0]) + b12[:, 1:] * (p[2] - p[0]), triangles[1],
                               atol=1e-6)
    out = np.zeros((h, w))
    ys, xs = np.nonzero(atlas.covered)
    off = (np.arange(per_side) + 0.5) / per_side
    ox, oy = (a.ravel() for a in np.meshgrid(off, off))
    for y, x in zip(ys, xs):
        t = atlas.texel_triangle[y, x]
        uv, p = atlas.uvs[t], triangles[t]
        m = np.array([uv[1] - uv[0], uv[2] - uv[0]]).T
        q = np.stack([(x + ox) / w, (y + oy) / h], axis=1) - uv[0]
        b12 = np.linalg.solve(m, q.T).T
        world = p[0] + b12[:, :1] * (p[1] - p[0]) + b12[:, 1:] * (p[2] - p[0])
        on_floor = np.all(np.abs(world[:, [0, 2]]) <= 1, axis=1)  # the part of the texel on the surface
        world = world[on_floor]
        st = np.stack([_s(world[:, 0], world[:, 2]), _t(world[:, 0], world[:, 2])], axis=1)
        out[y, x] = scipy_lookup(grey[..., None], st, "repeat")[:, 0].mean()
    return out
