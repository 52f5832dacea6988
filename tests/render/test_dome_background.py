"""`rbvk render` shows the DomeLight where the camera's ray meets nothing: a constant
dome's color x intensity x 2^exposure, a lat-long texture along the ray through the
light's transform. Checked against the camera rays of USD's own frustum (Gf) and a
texture whose values are known functions of (u, v), so neither side reuses rbvk's
camera, lookup or texel filtering."""
from __future__ import annotations

import math

import numpy as np
import pytest
from click.testing import CliRunner

from tests.render.scenes import camera, ground, material, write_stage

WIDTH, HEIGHT = 48, 32
COLOR, INTENSITY, EXPOSURE = (1.0, 0.8, 0.6), 2.0, 1.0
CAMERA = camera((0, 1, 3), (-20, 10, 0), focal=18, aperture=(36, 24))


def sky(u, v):
    """The texture's exact value at lat-long (u, v): periodic in u, smooth in v."""
    u, v = np.asarray(u, float), np.asarray(v, float)
    return np.stack([1 + 0.5 * np.sin(2 * np.pi * u), 1 + 0.5 * np.cos(2 * np.pi * u),
                     1 + 0.5 * np.cos(np.pi * v)], axis=-1)


def write_sky(path, width=256, height=128):
    import OpenImageIO as oiio

    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    pixels = sky(*np.meshgrid(u, v)).astype(np.float32)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), oiio.ImageSpec(width, height, 3, oiio.FLOAT)) and out.write_image(pixels)
    out.close()


def dome(texture: str | None) -> str:
    tex = f'    asset inputs:texture:file = @{texture}@\n    token inputs:texture:format = "latlong"\n' if texture else ""
    return f"""
def DomeLight "Sky"
{{
    color3f inputs:color = {COLOR}
    float inputs:intensity = {INTENSITY}
    float inputs:exposure = {EXPOSURE}
{tex}    float3 xformOp:rotateXYZ = (20, 40, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
"""


def expected_background(stage_path, pixels, textured: bool) -> np.ndarray:
    """(N, 3) the dome's radiance along the pixel-centre rays of `pixels` (rows, cols):
    rays from Gf.Frustum (window y up), into the light's frame by its USD transform."""
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.Open(str(stage_path))
    frustum = UsdGeom.Camera(stage.GetPrimAtPath("/Camera")).GetCamera(0).frustum
    to_light = UsdGeom.Xformable(stage.GetPrimAtPath("/Sky")).ComputeLocalToWorldTransform(0).GetInverse()
    radiance = np.asarray(COLOR) * INTENSITY * 2 ** EXPOSURE
    out = []
    for row, col in zip(*pixels):
        ray = frustum.ComputePickRay(Gf.Vec2d(2 * (col + 0.5) / WIDTH - 1, 1 - 2 * (row + 0.5) / HEIGHT))
        x, y, z = to_light.TransformDir(ray.direction).GetNormalized()
        u = (0.5 - math.atan2(x, z) / (2 * math.pi)) % 1.0  # +Z at the centre column, +X at u = 0.25
        v = math.acos(max(-1.0, min(1.0, y))) / math.pi  # +Y pole at the top row
        out.append(radiance * (sky(u, v) if textured else 1.0))
    return np.array(out)


def bake_and_render(tmp_path, texture: str | None, samples: int):
    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    src = write_stage(tmp_path / "scene.usda", material("Grey"), ground(2.0), CAMERA, dome(texture))
    baked, image = tmp_path / "out" / "scene.baked.usda", tmp_path / "out" / "view.exr"
    runner = CliRunner()
    r = runner.invoke(main, ["bake", str(src), "-o", str(baked), "--texel-size", "0.25", "--directions", "64",
                             "--target-error", "0.2", "--error-camera", "none"], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    r = runner.invoke(main, ["render", str(baked), "--camera", "/Camera", "--width", str(WIDTH), "--height",
                             str(HEIGHT), "--samples", str(samples), "-o", str(image)], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    return src, read_exr(image)


@pytest.mark.gpu
@pytest.mark.parametrize("textured", [True, False], ids=["latlong", "constant"])
def test_the_dome_is_the_background_of_a_baked_render(tmp_path, textured):
    texture = None
    if textured:
        write_sky(tmp_path / "sky.exr")
        texture = "sky.exr"
    src, image = bake_and_render(tmp_path, texture, samples=1)
    alpha = image[..., 3]
    background = np.nonzero(alpha == 0)
    assert 0.2 * alpha.size < len(background[0]) < 0.8 * alpha.size, "the view holds both sky and ground"
    assert np.all(image[alpha == 1][:, :3].max(axis=-1) > 0), "the ground is drawn over the sky"
    rng = np.random.default_rng(3)
    pick = rng.choice(len(background[0]), 12, replace=False)
    pixels = (background[0][pick], background[1][pick])
    want = expected_background(src, pixels, textured)
    got = image[pixels][:, :3]
    # half-float EXR (1e-3) and a bilinear lookup of a smooth 256 x 128 image
    np.testing.assert_allclose(got, want, rtol=5e-3)
    if textured:
        assert np.ptp(got[:, 0]) > 0.2 and np.ptp(got[:, 2]) > 0.05, "the pixels see different parts of the sky"


@pytest.mark.gpu
def test_sampled_background_pixels_average_the_dome_over_the_pixel(tmp_path):
    """With 16 samples a background pixel is the dome's mean over its square: within the
    texture's variation across one pixel of the centre value, alpha still 0; a pixel on
    the ground's far edge is partly covered and blends the two."""
    write_sky(tmp_path / "sky.exr")
    src, image = bake_and_render(tmp_path, "sky.exr", samples=16)
    alpha = image[..., 3]
    background = np.nonzero(alpha == 0)
    pixels = (background[0][::40], background[1][::40])
    np.testing.assert_allclose(image[pixels][:, :3], expected_background(src, pixels, True), rtol=0.02)


def test_the_lookup_wraps_in_longitude_and_clamps_at_the_poles():
    from rbvk.render.dome_background import bilinear_latlong

    image = np.arange(4 * 8 * 3, dtype=float).reshape(4, 8, 3)
    seam = bilinear_latlong(image, np.array([0.0, 1.0]), np.array([0.5, 0.5]))
    np.testing.assert_allclose(seam[0], seam[1])
    np.testing.assert_allclose(seam[0], 0.5 * (image[1, 0] + image[1, 7]) * 0.5 + 0.5 * (image[2, 0] + image[2, 7]) * 0.5)
    poles = bilinear_latlong(image, np.array([1.5 / 8, 1.5 / 8]), np.array([0.0, 1.0]))
    np.testing.assert_allclose(poles, [image[0, 1], image[3, 1]])


@pytest.mark.gpu
@pytest.mark.parametrize("textured", [True, False], ids=["latlong", "constant"])
def test_the_dome_is_the_background_of_a_dynamic_render(tmp_path, textured):
    """An unbaked stage (lit every frame, glsl/passes/compose.comp): the pixels whose
    Gf pick ray points up (the ground lies below the camera) show the dome."""
    from pxr import Gf, Usd, UsdGeom

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    texture = None
    if textured:
        write_sky(tmp_path / "sky.exr")
        texture = "sky.exr"
    src = write_stage(tmp_path / "scene.usda", material("Grey"), ground(2.0), CAMERA, dome(texture))
    r = CliRunner().invoke(main, ["render", str(src), "--camera", "/Camera", "--width", str(WIDTH), "--height",
                                  str(HEIGHT), "--frames", "1", "--estimator", "direct", "-o", str(tmp_path / "f")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    image = read_exr(tmp_path / "f" / "frame_0000.exr")
    stage = Usd.Stage.Open(str(src))
    frustum = UsdGeom.Camera(stage.GetPrimAtPath("/Camera")).GetCamera(0).frustum
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    up = np.array([[frustum.ComputePickRay(Gf.Vec2d(2 * (c + 0.5) / WIDTH - 1, 1 - 2 * (y + 0.5) / HEIGHT))
                    .direction[1] > 0.05 for c in range(WIDTH)] for y in range(HEIGHT)])
    assert 0.1 * up.size < up.sum() < 0.9 * up.size
    pick = np.random.default_rng(5).choice(int(up.sum()), 12, replace=False)
    pixels = (rows[up][pick], cols[up][pick])
    np.testing.assert_allclose(image[pixels][:, :3], expected_background(src, pixels, textured), rtol=5e-3)


def test_an_unreadable_dome_texture_shows_the_constant_radiance(tmp_path, caplog):
    from types import SimpleNamespace

    from rbvk.render.dome_background import stage_dome

    (tmp_path / "broken.exr").write_bytes(b"not an image")
    light = SimpleNamespace(kind="dome", path="/Sky", radiance=np.array([1.0, 2.0, 3.0]), linear=np.eye(3),
                            texture_file=str(tmp_path / "broken.exr"), texture_format="latlong", dome_pole="Y")
    sky = stage_dome([SimpleNamespace(kind="distant"), light])
    assert sky.texture is None
    np.testing.assert_allclose(sky.along(np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])), [[1, 2, 3], [1, 2, 3]])
    assert any("/Sky: inputs:texture:file" in r.getMessage() for r in caplog.records)


@pytest.mark.gpu
def test_background_none_leaves_the_sky_black_and_the_ground_as_it_was(tmp_path):
    """`--background none` (compositing, or a reference that hides emitters): background
    pixels are 0 with alpha 0 in a baked and in a dynamic render; covered pixels are
    unchanged in the baked one."""
    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    src, with_sky = bake_and_render(tmp_path, None, samples=1)
    baked = tmp_path / "out" / "scene.baked.usda"
    common = ["--camera", "/Camera", "--width", str(WIDTH), "--height", str(HEIGHT), "--background", "none"]
    r = CliRunner().invoke(main, ["render", str(baked), *common, "--samples", "1", "-o", str(tmp_path / "b.exr")],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    plain = read_exr(tmp_path / "b.exr")
    sky = with_sky[..., 3] == 0
    assert sky.sum() > 0.2 * sky.size and with_sky[sky][:, :3].min() > 0
    assert np.all(plain[sky] == 0)
    np.testing.assert_array_equal(plain[~sky], with_sky[~sky])
    r = CliRunner().invoke(main, ["render", str(src), *common, "--frames", "1", "--estimator", "direct",
                                  "-o", str(tmp_path / "f")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    dynamic = read_exr(tmp_path / "f" / "frame_0000.exr")
    assert np.all(dynamic[sky][:, :3] == 0)
