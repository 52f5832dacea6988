"""Headless frames of the dynamic renderer against independent numpy answers, with the
validation layers on: Lambertian radiance under a DistantLight and a SphereLight, shadows
of a box by numpy ray casting, emission, tone mapping, an empty stage, a stage without
lights, an animated transform, and the CLI's numbered frames."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.render import scenes
from tests.render.frames import render
from tests.render.rays import first_hit, pixel_rays

pytestmark = pytest.mark.gpu
ALBEDO = 0.5


def _world(frame) -> tuple[np.ndarray, np.ndarray]:
    hit = frame.position[..., 3] > 0
    return frame.position[..., :3].astype(np.float64) + frame.centre, hit


def test_gbuffer_positions_are_the_camera_rays_meeting_the_ground(device, commands, tmp_path):
    """G-buffer positions and normals vs the numpy intersection of each pixel-centre ray
    with the plane y = 0."""
    path = scenes.write_stage(tmp_path / "g.usda", scenes.material("Grey"), scenes.ground(), scenes.camera_down())
    [f] = render(device, commands, path, 48, 40)
    origins, dirs = pixel_rays(f.world_to_clip, 48, 40)
    t = -origins[:, 1] / dirs[:, 1]
    expected = (origins + t[:, None] * dirs).reshape(40, 48, 3)
    world, hit = _world(f)
    inside = (np.abs(expected[..., 0]) < 1.95) & (np.abs(expected[..., 2]) < 1.95)
    assert hit[inside].all()
    np.testing.assert_allclose(world[inside], expected[inside], atol=2e-4)
    np.testing.assert_allclose(f.normal[inside][:, :3], np.tile([0.0, 1.0, 0.0], (inside.sum(), 1)), atol=1e-6)


@pytest.mark.parametrize("tilt", [0.0, 35.0])
def test_distant_light_radiance_is_albedo_over_pi_times_e_cos(device, commands, tmp_path, tilt):
    """Rotating -90 about X points the light down -Y; `tilt` more degrees tilt it."""
    path = scenes.write_stage(tmp_path / "d.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.distant_light(3.0, (-90.0 + tilt, 0, 0)), scenes.camera_down())
    [f] = render(device, commands, path)
    world, hit = _world(f)
    cos = math.cos(math.radians(tilt))
    expected = ALBEDO / math.pi * 3.0 * cos
    assert hit.mean() > 0.9
    np.testing.assert_allclose(f.radiance[hit][:, :3], expected, rtol=2e-3)
    assert np.all(f.radiance[~hit][:, :3] == 0)
    assert set(f.gpu_ms) == {"gbuffer", "direct", "compose", "tonemap"} and all(v >= 0 for v in f.gpu_ms.values())


def test_sphere_light_radiance_is_the_exact_sphere_irradiance(device, commands, tmp_path):
    """A sphere of radiance L and radius r above the horizon gives E = L pi r^2 cos / d^2."""
    c, r, intensity = np.array([0.3, 1.0, -0.2]), 0.2, 5.0
    path = scenes.write_stage(tmp_path / "s.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.sphere_light(intensity, r, c), scenes.camera_down())
    [f] = render(device, commands, path)
    world, hit = _world(f)
    v = c - world[hit]
    d2 = np.einsum("ni,ni->n", v, v)
    cos = v[:, 1] / np.sqrt(d2)
    expected = ALBEDO / math.pi * intensity * math.pi * r * r * cos / d2
    np.testing.assert_allclose(f.radiance[hit][:, 0], expected, rtol=2e-3)


def _shadow_reference(f, light_point=None, towards_light=None, box=None):
    world, hit = _world(f)
    ground = hit & (np.abs(world[..., 1]) < 1e-4)
    p = world[ground] + np.array([0.0, 1e-6, 0.0])
    if light_point is not None:
        d = light_point - p
        t = first_hit(p, d, box, t_max=1.0)
    else:
        t = first_hit(p, np.broadcast_to(towards_light, p.shape), box)
    lit = np.zeros(ground.shape, bool)
    lit[ground] = ~np.isfinite(t)
    shadow = np.zeros(ground.shape, bool)
    shadow[ground] = np.isfinite(t)
    return ground, lit, shadow


THIN = ((-0.4, 0.5, -0.4), (0.3, 0.501, 0.3))  # a 1 mm plate: thinner than the shadow bias


@pytest.mark.parametrize("light,shape", [("distant", "box"), ("sphere", "box"), ("distant", "thin"),
                                         ("sphere", "thin")])
def test_box_shadow_matches_numpy_ray_casting(device, commands, tmp_path, light, shape):
    lo, hi = ((-0.4, 0.3, -0.4), (0.3, 0.9, 0.3)) if shape == "box" else THIN
    if light == "distant":
        piece = scenes.distant_light(2.0, (-90.0 + 50.0, 30.0, 0))
    else:
        piece = scenes.sphere_light(20.0, 0.01, (0.6, 1.6, 0.5))
    path = scenes.write_stage(tmp_path / "b.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.box(lo, hi), piece, scenes.camera_down())
    [f] = render(device, commands, path, 96, 96)
    box = scenes.box_triangles(lo, hi)
    if light == "distant":
        from rbvk.usd_io.lights import load_lights

        [sun] = load_lights(str(path))
        ground, lit, shadow = _shadow_reference(f, towards_light=-sun.axis, box=box)
    else:
        ground, lit, shadow = _shadow_reference(f, light_point=np.array([0.6, 1.6, 0.5]), box=box)
    keep = ~scenes.near_edge(shadow)
    assert shadow[keep].sum() > 50 and lit[keep].sum() > 100, "the scene must show both"
    rendered_dark = f.radiance[..., 0] <= 1e-6
    assert not rendered_dark[lit & keep].any(), f"{(rendered_dark & lit & keep).sum()} lit pixels shadowed"
    assert rendered_dark[shadow & keep].all(), f"{(~rendered_dark & shadow & keep).sum()} shadowed pixels lit"


def test_emission_and_tone_mapping(device, commands, tmp_path):
    """An emissive ground with no lights shows its emission; the display image is the
    clamped sRGB encoding of the radiance (within one 8-bit step)."""
    path = scenes.write_stage(tmp_path / "e.usda", scenes.material("Grey", (ALBEDO,) * 3, (0.2, 0.05, 1.7)),
                              scenes.ground(), scenes.camera_down())
    [f] = render(device, commands, path)
    world, hit = _world(f)
    np.testing.assert_allclose(f.radiance[hit][:, :3], np.tile([0.2, 0.05, 1.7], (hit.sum(), 1)), rtol=1e-3)
    lin = np.clip(f.radiance[..., :3].astype(np.float64), 0, 1)
    srgb = np.where(lin <= 0.0031308, 12.92 * lin, 1.055 * lin ** (1 / 2.4) - 0.055) * 255
    assert np.abs(f.display[..., :3] - srgb).max() <= 0.51
    assert any("no UsdLux lights" in w for w in f.warnings)


def test_empty_stage_is_black_with_a_warning(device, commands, tmp_path):
    path = scenes.write_stage(tmp_path / "empty.usda", scenes.distant_light(1.0), scenes.camera_down())
    [f] = render(device, commands, path)
    assert np.isfinite(f.radiance).all() and np.all(f.radiance[..., :3] == 0)
    assert np.all(f.display[..., :3] == 0)
    assert any("no meshes" in w for w in f.warnings)


def test_stage_without_lights_is_black_with_a_warning(device, commands, tmp_path):
    path = scenes.write_stage(tmp_path / "dark.usda", scenes.material("Grey"), scenes.ground(), scenes.box(
        (-0.3, 0, -0.3), (0.3, 0.5, 0.3)), scenes.camera_down())
    [f] = render(device, commands, path)
    assert f.position[..., 3].mean() > 0.9
    assert np.isfinite(f.radiance).all() and np.all(f.radiance[..., :3] == 0)
    assert any("no UsdLux lights" in w for w in f.warnings)


def test_dome_light_is_unoccluded_ambient_with_a_warning(device, commands, tmp_path):
    dome = 'def DomeLight "Sky"\n{\n    float inputs:intensity = 0.8\n}\n'
    path = scenes.write_stage(tmp_path / "dome.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              dome, scenes.camera_down())
    [f] = render(device, commands, path)
    world, hit = _world(f)
    np.testing.assert_allclose(f.radiance[hit][:, :3], ALBEDO * 0.8, rtol=2e-3)  # rho / pi * (pi L)
    assert any("DomeLight lit as unoccluded ambient" in w for w in f.warnings)


def test_animated_box_moves_as_numpy_predicts(device, commands, tmp_path):
    """An emissive box translated by time samples: at each time its pixels are the pixels
    whose centre ray hits the moved box first (numpy), away from silhouette edges."""
    lo, hi = (-0.25, 0.0, -0.25), (0.25, 0.4, 0.25)
    moves = {1: (-0.8, 0.0, 0.3), 3: (0.9, 0.0, -0.5)}
    path = scenes.write_stage(tmp_path / "anim.usda", scenes.material("Grey", (ALBEDO,) * 3),
                              scenes.material("Glow", (0.0,) * 3, (1.0, 1.0, 1.0)), scenes.ground(),
                              scenes.box(lo, hi, "Glow", moves), scenes.camera_down(), time_range=(1, 3))
    frames = render(device, commands, path, 80, 80, times=(1.0, 2.0, 3.0))
    centroids = []
    for f, t in zip(frames, (1.0, 2.0, 3.0)):
        offset = np.array(moves[1]) + (np.array(moves[3]) - np.array(moves[1])) * (t - 1) / 2  # linear in time
        tris = scenes.box_triangles(lo, hi, offset)
        origins, dirs = pixel_rays(f.world_to_clip, 80, 80)
        expected = np.isfinite(first_hit(origins, dirs, tris)).reshape(80, 80)
        glowing = f.radiance[..., 0] > 0.5
        keep = ~scenes.near_edge(expected, 1)
        assert expected[keep].sum() > 30
        assert np.array_equal(glowing[keep], expected[keep]), f"time {t}"
        centroids.append(np.argwhere(glowing).mean(axis=0))
    assert np.linalg.norm(centroids[2] - centroids[0]) > 20  # it did move across the image


def test_cli_writes_numbered_frames(tmp_path):
    from click.testing import CliRunner

    from rbvk.cli.main import main
    from rbvk.bake.textures import read_exr

    path = scenes.write_stage(tmp_path / "c.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                              scenes.distant_light(3.0, (-90.0, 0, 0)), scenes.camera_down())
    out = tmp_path / "frames"
    result = CliRunner().invoke(main, ["render", str(path), "--frames", "2", "-o", str(out), "--width", "32",
                                       "--height", "24"])
    assert result.exit_code == 0, result.output
    files = sorted(out.iterdir())
    assert [p.name for p in files] == ["frame_0000.exr", "frame_0001.exr"]
    img = read_exr(files[1])
    assert img.shape[:2] == (24, 32)
    np.testing.assert_allclose(img[12, 16, :3], ALBEDO / math.pi * 3.0, rtol=2e-3)
    png = CliRunner().invoke(main, ["render", str(path), "--frames", "1", "-o", str(tmp_path / "png"), "--format",
                                    "png", "--width", "32", "--height", "24"])
    assert png.exit_code == 0, png.output
    import OpenImageIO as oiio

    pixels = oiio.ImageBuf(str(tmp_path / "png" / "frame_0000.png")).get_pixels(oiio.UINT8)
    lin = ALBEDO / math.pi * 3.0
    assert abs(int(pixels[12, 16, 0]) - round((1.055 * lin ** (1 / 2.4) - 0.055) * 255)) <= 1
    from unittest import mock

    with mock.patch("rbvk.render.gi_stage.gi_available", return_value=False):  # a build without the GI passes
        bad = CliRunner().invoke(main, ["render", str(path), "--frames", "1", "-o", str(out), "--estimator", "bidir"])
    assert bad.exit_code == 1 and "not in this build yet" in bad.output and "Traceback" not in bad.output


def test_rect_light_samples_converge_to_the_exact_polygon_irradiance(device, commands, tmp_path):
    """Stratified points on a RectLight (each with a cube shadow map) against the exact
    irradiance of a Lambertian polygon: 64 points within 1 %, and better than 4 points."""
    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    rect = scenes.rect_light(10.0, 0.8, 0.5, (0.2, 0.8, -0.1), (-90.0, 20.0, 0.0))
    path = scenes.write_stage(tmp_path / "r.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(), rect,
                              scenes.camera_down())
    [light] = load_lights(str(path))
    errors = []
    for n in (4, 64):
        [f] = render(device, commands, path, 24, 24, light_samples=n)
        world, hit = _world(f)
        exact = np.array([rect_irradiance_exact(light, p, np.array([0.0, 1.0, 0.0]))[0] for p in world[hit]])
        got = f.radiance[hit][:, 0] * math.pi / ALBEDO
        lit = exact > 0.05 * exact.max()
        errors.append(np.abs(got[lit] - exact[lit]).max() / exact.max())
    assert errors[1] < 0.01 and errors[1] < errors[0], errors


def test_a_fast_moving_light_lights_each_frame_where_it_is(device, commands, tmp_path):
    """A SphereLight jumping 1.5 m between time codes: each frame's radiance is the exact
    sphere irradiance from the light's position at that frame's time (no lag)."""
    r, intensity = 0.1, 8.0
    positions = {1: (-0.9, 0.8, 0.2), 2: (0.6, 0.8, -0.5)}
    path = scenes.jumping_sphere_light(tmp_path / "moving.usda", positions, intensity, r)
    for f, t in zip(render(device, commands, path, 32, 32, times=(1.0, 2.0)), (1, 2)):
        world, hit = _world(f)
        expected = scenes.sphere_radiance(world[hit], positions[t], intensity, r, ALBEDO)
        np.testing.assert_allclose(f.radiance[hit][:, 0], expected, rtol=2e-3, err_msg=f"time {t}")


def test_bake_layer_is_detected_and_gi_dynamic_overrides_it(tmp_path):
    """A root layer whose customLayerData carries rbvk:bake goes to the baked render (which
    here reports the missing light-map UVs); --gi dynamic lights it every frame instead."""
    from click.testing import CliRunner

    from rbvk.cli.main import main

    scenes.write_stage(tmp_path / "s.usda", scenes.material("Grey", (ALBEDO,) * 3), scenes.ground(),
                       scenes.distant_light(3.0, (-90.0, 0, 0)), scenes.camera_down())
    baked = tmp_path / "s.baked.usda"
    baked.write_text('#usda 1.0\n(\n    customLayerData = {\n        dictionary "rbvk:bake" = {\n'
                     '            string version = "test"\n        }\n    }\n    metersPerUnit = 1\n'
                     '    upAxis = "Y"\n    subLayers = [@./s.usda@]\n)\n')
    out = tmp_path / "o.exr"
    as_baked = CliRunner().invoke(main, ["render", str(baked), "-o", str(out), "--width", "16", "--height", "16"])
    assert as_baked.exit_code == 1 and "not baked (run rbvk bake)" in as_baked.output
    dynamic = CliRunner().invoke(main, ["render", str(baked), "-o", str(out), "--width", "16", "--height", "16",
                                        "--gi", "dynamic"])
    assert dynamic.exit_code == 0, dynamic.output
    assert out.exists() and "lit every frame" in dynamic.output


def test_aces_display_transform_matches_numpy(device, commands, tmp_path):
    """--tonemap aces: the GPU display image is the numpy mirror's ACES curve then sRGB;
    an emission above 1 keeps its hue instead of clipping channel by channel."""
    from rbvk.render.tonemap import srgb_encode, tonemap

    path = scenes.write_stage(tmp_path / "e.usda", scenes.material("Grey", (ALBEDO,) * 3, (0.2, 0.05, 1.7)),
                              scenes.ground(), scenes.camera_down())
    [f] = render(device, commands, path, tonemap="aces")
    _, hit = _world(f)
    expected = srgb_encode(tonemap(f.radiance[..., :3].astype(np.float64), "aces")) * 255
    assert np.abs(f.display[..., :3] - expected).max() <= 0.51
    assert np.all(f.display[hit][:, 2] < 255), "1.7 must roll off below white, not clip"
