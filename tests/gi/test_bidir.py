"""The bidirectional estimator (eye subpaths along ray-bundles + VPLs, MIS-combined)
against numpy on a sunlit floor bouncing onto a wall: the eye strategy alone (weights
forced to 1) and the MIS combination match numpy quadrature over frames, and next to
the floor (VPLs a centimetre from the receivers: the singularity) the combination has
no spike where VPL-only has one, with no clamp anywhere."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.geometry import BundleGeometry
from rbvk.render.gi.eye_paths import EyePaths
from rbvk.render.gi.indirect import IndirectLight
from tests.gi.scenes import floor, quad
from tests.gi.test_gather import GBuffer
from tests.gi.test_indirect import SIZE, _floor_bounce, _sun, _wall_gbuffer

pytestmark = pytest.mark.gpu
CENTRE, RADIUS = np.array([0.0, 1.0, 0.0]), 2.0
FLOOR_RADIOSITY = 0.5 * 3.0  # floor albedo x the sun's irradiance


def _scene():
    tris = np.concatenate([floor(), quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])])
    albedo = np.array([[0.5, 0.5, 0.5]] * 2 + [[0.8, 0.8, 0.8]] * 2)
    return tris, albedo


def _frames(device, commands, frames, *, mis, vpl_only=False, directions=16, resolution=256, seed=3, **eye_kw):
    """Per frame the gather's raw irradiance (rgb mean) and the eye half's, on the wall
    (`eye_kw`: more EyePaths options)."""
    tris, albedo = _scene()
    out = {"gathered": [], "eye": []}
    with BundleGeometry(device, commands, tris, bounds=(CENTRE, RADIUS)) as geometry:
        world, position, normal, gb_albedo = _wall_gbuffer(geometry.center)
        with GBuffer(device, commands, position, normal, gb_albedo) as gb, \
                EyePaths(device, commands, tris, albedo, geometry.center, geometry.radius, SIZE, SIZE,
                         directions=directions, resolution=resolution, seed=seed, **eye_kw) as eye, \
                IndirectLight(device, commands, geometry, tris, albedo, SIZE, SIZE, rsm_size=128, interleave=1,
                              seed=seed, mis_eye_density=eye.eye_density if mis and not vpl_only else 0.0) as gi:
            images = gb.images
            eye.add_into(gi.gather.gathered)
            for _ in range(frames):
                eye.trace([_sun(3.0)], images["position"], images["normal"])
                hook = None
                if not vpl_only:
                    def hook(cmd, ism, timer):
                        eye.record_shade(cmd, ism, 1, mis=mis, add_to_gathered=mis, timer=timer)
                gi.frame([_sun(3.0)], images["position"], images["normal"], images["albedo"], before_filter=hook)
                out["gathered"].append(gi.gather.gathered.read(commands)[..., :3].mean(-1))
                if not vpl_only:
                    out["eye"].append(eye.atlas.irradiance.read(commands)[..., :3].mean(-1))
            assert set(eye.gpu_ms) >= {"eye_trace", "eye_bundle", "eye_direct"}
    return world, {k: np.array(v) for k, v in out.items()}


def test_eye_strategy_alone_matches_numpy(device, commands):
    """Weights forced to 1: the bundle connection alone estimates the floor's bounce."""
    world, got = _frames(device, commands, 8, mis=False)
    expected = _floor_bounce(world, FLOOR_RADIOSITY)
    rows = slice(8, SIZE)  # from 0.25 m up: the bundle pixel's offset from x (1.6 cm) is small beside the height
    eye = got["eye"].mean(0)
    ratio = eye[rows].mean() / expected[rows].mean()
    # statistical tolerance: the spread of the frames' row-means
    frame_ratios = got["eye"][:, rows].mean((1, 2)) / expected[rows].mean()
    sigma = frame_ratios.std(ddof=1) / np.sqrt(len(frame_ratios))
    print(f"eye only / numpy {ratio:.4f} (frames {np.round(frame_ratios, 3)}, sigma of the mean {sigma:.4f})")
    assert abs(ratio - 1.0) < max(4 * sigma, 0.01) + 0.02  # + 2 %: the seed's half-pixel approximation


def test_mis_combination_is_unbiased_and_removes_the_spike_next_to_vpls(device, commands):
    world, bidir = _frames(device, commands, 8, mis=True)
    _, vpl = _frames(device, commands, 8, mis=False, vpl_only=True)
    expected = _floor_bounce(world, FLOOR_RADIOSITY)
    rows = slice(8, SIZE)
    for name, got in (("bidir", bidir["gathered"]), ("vpl", vpl["gathered"])):
        ratios = got[:, rows].mean((1, 2)) / expected[rows].mean()
        sigma = ratios.std(ddof=1) / np.sqrt(len(ratios))
        print(f"{name} / numpy {ratios.mean():.4f} (sigma of the mean {sigma:.4f})")
        assert abs(ratios.mean() - 1.0) < max(4 * sigma, 0.01) + 0.02
    # The singularity: the wall's lowest rows (1.6 to 11 cm above the floor, VPLs on the
    # floor as close): per frame, the brightest pixel over the reference.
    low = slice(0, 4)
    spike = {name: (got[:, low] / expected[low]).max((1, 2)) for name, got in
             (("bidir", bidir["gathered"]), ("vpl", vpl["gathered"]))}
    mean = {name: (got[:, low] / expected[low]).mean() for name, got in
            (("bidir", bidir["gathered"]), ("vpl", vpl["gathered"]))}
    print("max/reference per frame near the floor: vpl", np.round(spike["vpl"], 2), "bidir",
          np.round(spike["bidir"], 2), "mean/reference vpl", round(mean["vpl"], 3), "bidir", round(mean["bidir"], 3))
    assert np.median(spike["vpl"]) > 4.0  # VPL-only spikes there
    assert spike["bidir"].max() < 0.5 * np.median(spike["vpl"])
    assert np.median(spike["bidir"]) < 3.0


def test_no_lights_and_lights_without_vpls_give_no_eye_light(device, commands, caplog):
    """A stage with no lights, and one whose only light casts no VPLs (a DomeLight: the
    eye strategy lights its bounce points with the VPL lights only, so both estimate the
    same integral): the eye half is zero, not stale or NaN; that it casts no VPLs is said
    once, not every frame."""
    from rbvk.usd_io.lights import Light

    tris, albedo = _scene()
    with BundleGeometry(device, commands, tris, bounds=(CENTRE, RADIUS)) as geometry:
        world, position, normal, gb_albedo = _wall_gbuffer(geometry.center)
        with GBuffer(device, commands, position, normal, gb_albedo) as gb, \
                EyePaths(device, commands, tris, albedo, geometry.center, geometry.radius, SIZE, SIZE,
                         directions=4, resolution=64) as eye, \
                IndirectLight(device, commands, geometry, tris, albedo, SIZE, SIZE, rsm_size=32, interleave=1,
                              mis_eye_density=eye.eye_density) as gi:
            eye.add_into(gi.gather.gathered)
            dome = Light("dome", "/World/Dome", "DomeLight", np.eye(4), np.ones(3), file="no_vpls.usda")
            caplog.set_level("WARNING", logger="rbvk.render.gi.rsm_light")
            for lights in ([], [dome], [dome]):
                eye.trace(lights, gb.images["position"], gb.images["normal"])
                gi.frame(lights, gb.images["position"], gb.images["normal"], gb.images["albedo"],
                         before_filter=lambda cmd, ism, timer: eye.record_shade(cmd, ism, 1, timer=timer))
                atlas = eye.read()
                assert (atlas["position"][..., 3] > 0).any()  # bounce points found, just unlit
                assert not atlas["direct"].any() and not atlas["irradiance"][..., :3].any()
                assert not gi.gather.gathered.read(commands)[..., :3].any()
    said = [r for r in caplog.records if "no_vpls.usda: /World/Dome" in r.getMessage()]
    assert len(said) == 1 and "casts no VPLs" in said[0].getMessage()
