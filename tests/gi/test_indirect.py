"""A whole indirect-light frame against numpy: a sunlit floor bouncing light onto a wall
(one bounce, closed scene geometry, no occluder), a stage with no lights, and lights
that cast no VPLs."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from rbvk.bundle.geometry import BundleGeometry
from rbvk.render.gi.indirect import IndirectLight
from rbvk.usd_io.lights import Light
from tests.gi.scenes import floor, quad
from tests.gi.test_gather import GBuffer

pytestmark = pytest.mark.gpu
SIZE = 64


def _sun(irradiance: float) -> Light:
    m = np.eye(4)
    m[1, :3], m[2, :3] = [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]  # local -z = world -y: straight down
    return Light("distant", "/Sun", "DistantLight", m, np.full(3, irradiance))


def _wall_gbuffer(center):
    """The wall z = -1 (x in [-1, 1], y in [0, 2]) head-on, centre-relative."""
    ys, xs = np.meshgrid((np.arange(SIZE) + 0.5) / SIZE * 2.0, (np.arange(SIZE) + 0.5) / SIZE * 2.0 - 1.0,
                         indexing="ij")
    world = np.stack([xs, ys, np.full_like(xs, -1.0)], -1)
    position = np.concatenate([world - center, np.ones((SIZE, SIZE, 1))], -1)
    normal = np.broadcast_to([0.0, 0.0, 1.0, 0.0], position.shape).copy()
    albedo = np.broadcast_to([0.8, 0.8, 0.8, 1.0], position.shape).copy()
    return world, position, normal, albedo


def _floor_bounce(world, radiosity):
    """Irradiance at wall points from the uniformly lit floor: B / pi x the integral of
    cos_floor cos_wall / d^2 over the floor (midpoint rule, 100 x 100: 2 cm, against heights from 0.3 m)."""
    c = (np.arange(100) + 0.5) / 100 * 2.0 - 1.0
    fx, fz = np.meshgrid(c, c)
    fp = np.stack([fx.ravel(), np.zeros(fx.size), fz.ravel()], 1)
    out = np.zeros(world.shape[:2])
    for i in range(world.shape[0]):
        d = world[i][:, None, :] - fp[None]  # floor -> wall
        d2 = np.einsum("wfk,wfk->wf", d, d)
        cos_f = d[..., 1] / np.sqrt(d2)
        cos_w = -d[..., 2] / np.sqrt(d2)
        out[i] = (np.clip(cos_f, 0, None) * np.clip(cos_w, 0, None) / d2).sum(1) * (4.0 / fp.shape[0])
    return radiosity / np.pi * out


@pytest.mark.parametrize("gpu_sampling", [True, False], ids=["gpu_vpls", "host_vpls"])
def test_sunlit_floor_bounces_onto_the_wall_as_numpy_integrates(device, commands, gpu_sampling):
    tris = np.concatenate([floor(), quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])])
    albedo = np.array([[0.5, 0.5, 0.5]] * 2 + [[0.8, 0.8, 0.8]] * 2)
    # a sphere of radius 2 about (0, 1, 0): the sun's 128^2 map has texels of 1/32 m with
    # edges on the floor's, so it covers the floor exactly (no partial texels)
    with BundleGeometry(device, commands, tris, bounds=(np.array([0.0, 1.0, 0.0]), 2.0)) as geometry:
        world, position, normal, gb_albedo = _wall_gbuffer(geometry.center)
        with GBuffer(device, commands, position, normal, gb_albedo) as gb, \
                IndirectLight(device, commands, geometry, tris, albedo, SIZE, SIZE, rsm_size=128, seed=4,
                              gpu_sampling=gpu_sampling) as gi:
            filtered, raw = [], []
            for _ in range(6):
                gi.frame([_sun(3.0)], gb.images["position"], gb.images["normal"], gb.images["albedo"])
                filtered.append(gi.gather.indirect.read(commands)[..., :3].mean(-1))
                raw.append(gi.gather.gathered.read(commands)[..., :3].mean(-1))
                assert len(gi.vpls) == 256 and set(gi.gpu_ms) >= {"rsm_raster", "ism_splat", "vpl_gather", "gi_filter"}
            # every VPL lies on the floor, carrying the floor's reflected flux 0.5 x 3 W/m^2 x 4 m^2
            np.testing.assert_allclose(gi.vpls["position"][:, 1] + geometry.center[1], 0.0, atol=1e-5)
            np.testing.assert_allclose(gi.vpls["flux"][:, :3].sum(0), 6.0, rtol=1e-4)
    expected = _floor_bounce(world, 0.5 * 3.0)
    got_raw = np.mean(raw, axis=0)
    got = np.mean(filtered, axis=0) * np.pi / gb.albedo[..., 0]  # back to irradiance
    # the filter averages 8 x 8 windows (shifted inside the frame): compare with the same
    # average of the reference; rows from 0.44 m up keep every window 0.3 m above the corner
    rows = slice(14, SIZE)
    box = _window_mean(expected, 8)
    ratio_raw = got_raw[rows].mean() / expected[rows].mean()
    ratio = got[rows].mean() / box[rows].mean()
    per_pixel = np.mean(np.abs(got[rows] / box[rows] - 1.0))
    print(f"wall irradiance (6 frames of 256 VPLs): gathered / numpy {ratio_raw:.4f}, filtered / filtered numpy "
          f"{ratio:.4f}, mean |rel err| per pixel {per_pixel:.4f}")
    assert abs(ratio_raw - 1.0) < 0.03 and abs(ratio - 1.0) < 0.03
    assert per_pixel < 0.05


def _window_mean(image, n):
    """The gi_filter window on a flat surface: the mean of the n x n window starting at
    clamp(p - n / 2, 0, size - n) on each axis."""
    h, w = image.shape
    ys = np.clip(np.arange(h) - n // 2, 0, h - n)
    xs = np.clip(np.arange(w) - n // 2, 0, w - n)
    rows = np.stack([image[y:y + n].mean(0) for y in ys])
    return np.stack([rows[:, x:x + n].mean(1) for x in xs], 1)


def test_no_lights_and_lights_without_rsm_give_no_indirect_light(device, commands, caplog):
    tris = floor()
    with BundleGeometry(device, commands, tris) as geometry:
        world, position, normal, gb_albedo = _wall_gbuffer(geometry.center)
        with GBuffer(device, commands, position, normal, gb_albedo) as gb, \
                IndirectLight(device, commands, geometry, tris, np.full((2, 3), 0.5), SIZE, SIZE, rsm_size=32) as gi:
            gi.frame([], gb.images["position"], gb.images["normal"], gb.images["albedo"])
            assert len(gi.vpls) == 0 and not gi.gather.indirect.read(commands)[..., :3].any()
            dome = Light("dome", "/World/Dome", "DomeLight", np.eye(4), np.ones(3), file="scene.usda")
            with caplog.at_level(logging.WARNING):
                gi.frame([dome], gb.images["position"], gb.images["normal"], gb.images["albedo"])
            assert "scene.usda: /World/Dome" in caplog.text
            assert len(gi.vpls) == 0


@pytest.mark.parametrize("gpu_sampling", [True, False], ids=["gpu_vpls", "host_vpls"])
def test_empty_scene_under_a_sun_gives_no_indirect_light(device, commands, gpu_sampling):
    empty = np.zeros((0, 3, 3))
    with BundleGeometry(device, commands, empty) as geometry:
        world, position, normal, gb_albedo = _wall_gbuffer(geometry.center)
        with GBuffer(device, commands, position, normal, gb_albedo) as gb, \
                IndirectLight(device, commands, geometry, empty, np.zeros((0, 3)), SIZE, SIZE, rsm_size=32,
                              gpu_sampling=gpu_sampling) as gi:
            gi.frame([_sun(3.0)], gb.images["position"], gb.images["normal"], gb.images["albedo"])
            assert not gi.gather.indirect.read(commands)[..., :3].any()
            assert not gi.vpls["flux"].any()
