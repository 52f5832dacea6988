"""Per-pixel material textures on the GPU: material_texture.glsl against the host's
sample_texture, and `rbvk render` of a textured bake against numpy."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("OpenImageIO")

from rbvk.bake.texel_materials import _decoded, record_of, sample_texture, texture_pixels
from rbvk.usd_io.materials import Texture
from tests.materials.scenes import stage, textured_mesh, write_image

pytestmark = pytest.mark.gpu


def texture(path, pixels, **kw):
    write_image(path, pixels)
    h, w, c = pixels.shape
    return Texture(file=str(path), asset=path.name, color_space="raw", source_color_space="raw", output="rgb",
                   width=w, height=h, channels=c, pixel_format="float", **kw)


def test_glsl_lookup_matches_the_host_sampler(tmp_path, device, commands):
    from rbvk.layouts import MATERIAL_TEXTURE
    from tests.gpu.kernels import run_kernel

    _decoded.cache_clear()
    rng = np.random.default_rng(8)
    a = texture(tmp_path / "a.exr", rng.uniform(size=(5, 7, 4)), wrap_s="repeat", wrap_t="mirror",
                scale=(2.0, 1.0, 0.5, 1.0), bias=(0.1, -0.1, 0.0, 0.0))
    b = texture(tmp_path / "b.exr", rng.uniform(size=(4, 3, 3)), wrap_s="black", wrap_t="clamp")
    textures = [a, b, replace(a, output="g"), replace(b, wrap_s="mirror", wrap_t="black", output="a")]
    texels, records, offset = [], [], 0
    for tex in textures[:2]:
        px = texture_pixels(tex)
        texels.append(px.reshape(-1, 4))
        offset += px.shape[0] * px.shape[1]
    starts = [0, len(texels[0]), 0, len(texels[0])]
    records = np.concatenate([record_of(t, s)[None] for t, s in zip(textures, starts)])
    n = 2000
    st = rng.uniform(-1.5, 2.5, size=(n, 2))
    which = rng.integers(0, len(textures), size=n)
    lookups = np.zeros((n, 4), np.float32)
    lookups[:, :2] = st
    lookups[:, 2] = which.astype(np.uint32).view(np.float32)
    record_vec4 = records.view(np.float32).reshape(-1, 4)
    header = np.zeros((1, 4), np.float32)
    header[0, :3] = np.array([n, 1 + n, 1 + n + len(record_vec4)], np.uint32).view(np.float32)
    data = np.concatenate([header, lookups, record_vec4, np.concatenate(texels).astype(np.float32)])
    assert MATERIAL_TEXTURE.size == 64
    push = np.array([n], np.uint32)
    out = run_kernel(device, commands, "tests/material_texture_probe.comp", data, np.dtype((np.float32, 4)), n, push,
                     groups=-(-n // 64))
    want = np.zeros((n, 3))
    for k, tex in enumerate(textures):
        sel = which == k
        want[sel] = sample_texture(tex, st[sel])
    np.testing.assert_allclose(out[:, :3], want, atol=2e-4)


CAMERA = '''def Camera "Cam"
{
    float focalLength = 10
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 1.25, 0)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
def DomeLight "Sky"
{
    float inputs:intensity = 1.5
}
'''


def bake_and_render(tmp_path, name, image_path, size=96, **texture_kw):
    """Bake a floor textured with `image_path` under a uniform dome (E = pi L, L = 1.5)
    and render it from 1.25 m above with a 90-degree view. Returns (image, the floor's
    st at each pixel centre (size, size, 2), the texture)."""
    from click.testing import CliRunner

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main
    from rbvk.usd_io.materials import load_materials

    floor = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]
    src = stage(tmp_path / f"{name}.usda",
                textured_mesh("Floor", floor, [(0, 0), (0, 1), (1, 1), (1, 0)], file=image_path, **texture_kw), CAMERA)
    out = tmp_path / f"{name}.baked.usda"
    runner = CliRunner()
    result = runner.invoke(main, ["bake", str(src), "-o", str(out), "--bounces", "1", "--texel-size", "0.1",
                                  "--target-error", "0.01"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "mean colour" not in result.output
    result = runner.invoke(main, ["render", str(out), "--camera", "/Cam", "--width", str(size), "--height", str(size),
                                  "-o", str(tmp_path / f"{name}.exr")], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    image = read_exr(tmp_path / f"{name}.exr")
    # pixel centre -> floor point: camera right = +x, image down = +z, half-width 1.25 m
    ndc = (np.arange(size) + 0.5) / size * 2 - 1
    X, Z = np.meshgrid(1.25 * ndc, 1.25 * ndc)
    st = np.stack([(X + 1) / 2, (Z + 1) / 2], axis=-1)
    return image, st, load_materials(str(src), ["/Floor"])["/Floor"].diffuse_color.texture


def test_render_shows_the_albedo_texture_per_pixel(tmp_path):
    """An sRGB checker of 8 x 8 checks: every floor pixel whose footprint lies inside one
    check is albedo(st of the pixel) L, the texture looked up at the pixel's own st (a
    per-triangle mean would leave the checker's factor-of-five contrast in the ratio)."""
    i, j = np.meshgrid(np.arange(64) // 8, np.arange(64) // 8)
    bytes_ = np.where(((i + j) % 2 == 0)[..., None], [40, 90, 200], [230, 200, 60])
    write_image(tmp_path / "tex.png", bytes_, "uint8")
    image, st, tex = bake_and_render(tmp_path, "checker", "tex.png")
    pixel_st = 1.25 * 2 / 96 / 2  # a pixel's width in st
    to_edge = np.abs(st * 8 - np.round(st * 8)).min(axis=-1) / 8  # st distance to a check boundary
    inside = (np.abs(st - 0.5) < 0.475).all(axis=-1) & (to_edge > 1.5 * pixel_st)
    albedo = sample_texture(tex, st[inside])
    ratio = image[..., :3][inside] / albedo  # E / pi = L up to the bake's noise
    assert abs(ratio.mean() / 1.5 - 1) < 0.02, ratio.mean()
    np.testing.assert_allclose(ratio, 1.5, rtol=0.06)
    assert albedo[:, 0].max() / albedo[:, 0].min() > 5  # the ratio test would see a mean colour
    assert image[2, 2, 3] == 0 and image[48, 48, 3] == 1


def test_render_filters_a_minified_texture(tmp_path):
    """A 256 x 256 checker of one-texel checks (0.2 / 0.8), about 3.3 texture texels a
    pixel: each pixel shows the mean over its footprint, 0.5 L, where point sampling at
    the pixel centres (numpy, bilinear) swings between about 0.37 and 0.63."""
    i, j = np.meshgrid(np.arange(256), np.arange(256))
    grey = np.where((i + j) % 2 == 0, 0.2, 0.8)
    write_image(tmp_path / "fine.exr", np.repeat(grey[..., None], 3, axis=2))
    image, st, tex = bake_and_render(tmp_path, "fine", "fine.exr")
    inside = (np.abs(st - 0.5) < 0.475).all(axis=-1)
    albedo = image[..., 0][inside] / 1.5
    np.testing.assert_allclose(albedo, 0.5, atol=0.04)  # measured 0.013 on lavapipe
    assert np.abs(sample_texture(tex, st[inside])[:, 0] - 0.5).max() > 0.12  # what no filtering would show
