"""Multi-bounce eye subpaths through the frame's kept ray-bundles (--eye-bounces K)
against numpy and closed-form furnaces: inside a closed sphere of albedo a the K-bounce
eye estimate converges to the numpy (Nystrom) K-bounce irradiance, a geometric series
in a; each further bounce adds a times the one before; and in a closed box with a
zero-thickness plate 5 mm above its floor (eye vertices far closer to another surface
than a bundle pixel) the area means still follow the furnace law a^b 4 pi I / A, and the
paths from beneath the plate stay in the gap.
Tolerances are 4 standard errors of the per-frame means, plus the stated systematic part."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bundle.geometry import BundleGeometry
from rbvk.render.gi.eye_paths import EyePaths
from rbvk.render.gi.indirect import IndirectLight
from tests.gi.furnace import box_with_plate, icosphere, nystrom_bounces, point_light, surface_points
from tests.gi.test_gather import GBuffer

pytestmark = pytest.mark.gpu
ALBEDO = 0.6


def _gbuffer_images(position, normal, width):
    """Points as a G-buffer of `width` columns (the last row padded with empty pixels)."""
    n = len(position)
    height = -(-n // width)
    pos = np.zeros((height * width, 4))
    nrm = np.zeros((height * width, 4))
    pos[:n, :3], pos[:n, 3] = position, 1.0
    nrm[:n, :3] = normal
    alb = np.zeros((height * width, 4))
    alb[:n] = [ALBEDO, ALBEDO, ALBEDO, 1.0]
    return pos.reshape(height, width, 4), nrm.reshape(height, width, 4), alb.reshape(height, width, 4)


def _eye_frames(device, commands, tris, centre, radius, position, normal, light, bounces, frames, *,
                directions=16, resolution=128, mis=False, seed=5, width=64):
    """Per frame the eye irradiance at every point (the gather's when `mis`: VPLs + eye)."""
    albedo = np.full((len(tris), 3), ALBEDO)
    gpos, gnrm, galb = _gbuffer_images(position - centre, normal, width)
    h, w = gpos.shape[:2]
    out = []
    with BundleGeometry(device, commands, tris, bounds=(centre, radius)) as geometry, \
            GBuffer(device, commands, gpos, gnrm, galb) as gb, \
            EyePaths(device, commands, tris, albedo, geometry.center, geometry.radius, w, h, directions=directions,
                     resolution=resolution, seed=seed, bounces=bounces) as eye, \
            IndirectLight(device, commands, geometry, tris, albedo, w, h, rsm_size=128, interleave=1, seed=seed,
                          mis_eye_density=eye.eye_density if mis else 0.0) as gi:
        eye.add_into(gi.gather.gathered)
        images = gb.images
        for _ in range(frames):
            eye.trace([light], images["position"], images["normal"])

            def hook(cmd, ism, timer):
                eye.record_shade(cmd, ism, 1, mis=mis, add_to_gathered=mis, timer=timer)
            gi.frame([light], images["position"], images["normal"], images["albedo"], before_filter=hook)
            image = gi.gather.gathered if mis else eye.atlas.irradiance
            out.append(image.read(commands)[..., :3].mean(-1).reshape(-1)[: len(position)])
        if bounces > 1:
            assert "eye_bounce" in eye.gpu_ms
            fragments = eye.tracer.capacity
            assert eye.archive.bytes == directions * (resolution ** 2 * 4 + fragments * 12)
        else:
            assert eye.archive is None and eye.bounce is None  # K = 1 keeps no bundle
    return np.array(out)


def _check(name, got, expected, systematic):
    """`got` (frames,) per-frame means against `expected`: 4 standard errors + systematic."""
    ratio = got / expected
    sigma = ratio.std(ddof=1) / np.sqrt(len(ratio))
    print(f"{name}: GPU / reference {ratio.mean():.4f} +- {sigma:.4f} (frames {np.round(ratio, 3)})")
    assert abs(ratio.mean() - 1.0) < 4 * sigma + systematic, (name, ratio.mean(), sigma)
    return ratio.mean()


@pytest.fixture(scope="module")
def sphere():
    tris = icosphere(3)
    position, normal, weight = surface_points(tris, 3, np.random.default_rng(0), np.zeros(3))
    light, intensity = point_light([0.3, 0.2, -0.1], 2.0)
    reference = nystrom_bounces(position, normal, weight, light.position, intensity, ALBEDO, 3)
    return tris, position, normal, light, intensity, reference


def test_sphere_furnace_converges_to_the_k_bounce_series(device, commands, sphere):
    tris, position, normal, light, intensity, reference = sphere
    for k in (1, 3):
        got = _eye_frames(device, commands, tris, np.zeros(3), 1.0, position, normal, light, k, 6)
        expected = reference[1:k + 1].sum(0)
        # closed form of the smooth sphere, for the record: the tessellation moves it 0.5 %
        smooth = intensity * sum(ALBEDO ** b for b in range(1, k + 1))
        print(f"K={k}: numpy {expected.mean():.4f}, smooth sphere {smooth:.4f}")
        _check(f"sphere K={k}", got.mean(1), expected.mean(), 0.02)  # 2 %: the seed's half-pixel offset
        # uniform over the sphere, as the reference is: the half towards the light and the far half agree
        near = (position @ light.position) > 0
        halves = got[:, near].mean(1) / got[:, ~near].mean(1)
        assert abs(halves.mean() - 1.0) < 4 * halves.std(ddof=1) / np.sqrt(len(halves)) + 0.03


def test_each_bounce_adds_albedo_times_the_one_before(device, commands, sphere):
    """Same seeds, so K = 1, 2, 3 share their first bounces: E_2 - E_1 = a E_1, E_3 - E_2 = a^2 E_1."""
    tris, position, normal, light, _, reference = sphere
    e = {k: _eye_frames(device, commands, tris, np.zeros(3), 1.0, position, normal, light, k, 6).mean(1)
         for k in (1, 2, 3)}
    for k in (2, 3):
        added = (e[k] - e[k - 1]) / e[1]
        expected = reference[k].mean() / reference[1].mean()  # a^(k-1), as numpy has it
        _check(f"bounce {k} / bounce 1", added, expected, 0.02)
        assert abs(expected - ALBEDO ** (k - 1)) < 0.01


def test_mis_combination_with_vpls_adds_the_longer_paths_with_weight_one(device, commands, sphere):
    """VPLs + eye paths with MIS: bounce 1 is split between the two strategies as before
    (K = 1 is today's estimator), bounces 2..K are the eye paths' alone, weight 1: the
    MIS estimate grows from K = 1 to K = 3 by exactly the reference's bounces 2 and 3."""
    tris, position, normal, light, _, reference = sphere
    got = {k: _eye_frames(device, commands, tris, np.zeros(3), 1.0, position, normal, light, k, 6, mis=True).mean(1)
           for k in (1, 3)}
    print(f"MIS K=1 / numpy bounce 1: {got[1].mean() / reference[1].mean():.4f} (the one-bounce estimator's own)")
    _check("MIS: K=3 - K=1", got[3] - got[1], reference[2:4].sum(0).mean(), 0.02)


def test_plate_millimetres_above_the_floor_keeps_the_furnace_law(device, commands):
    tris = box_with_plate(1.0, 0.005)
    plate = {len(tris) - 2, len(tris) - 1}
    position, normal, weight = surface_points(tris, 96, np.random.default_rng(1), np.zeros(3), two_sided=plate)
    light, intensity = point_light([-0.3, 0.5, 0.2], 2.0)
    area = weight.sum()
    flux_mean = 4 * np.pi * intensity / area  # the furnace law's a^0 term
    e = {k: _eye_frames(device, commands, tris, np.zeros(3), np.sqrt(3.0), position, normal, light, k, 8,
                        width=48) for k in (1, 2, 3)}
    for b in (1, 2, 3):
        got = np.average(e[b] - (e[b - 1] if b > 1 else 0.0), weights=weight, axis=1)  # the area mean
        # 3 %: the seed's half-pixel approximation at the box's twelve concave edges
        _check(f"box + plate, bounce {b}", got, ALBEDO ** b * flux_mean, 0.03)


def test_paths_from_under_the_plate_stay_in_the_5_mm_gap(device, commands):
    """The hard case itself, vertex by vertex: from the floor beneath the plate (more than
    10 cm inside its edges; a bundle pixel is 2.7 cm, the gap 5 mm) every first bounce
    lands on the plate's underside or leaves through the slit (below 5 mm / 10 cm of
    elevation: it then meets a wall outside the plate's footprint, below -0.85 m), and every
    second bounce from the underside, through a kept bundle, on the floor beneath or out
    through the slit likewise: none passes through the plate or the floor, and only
    grazing first directions lose paths. (The light there is not checked: the direct
    pass's shadow-map bias, two cube texels, exceeds the gap, so the floor beneath is lit.)"""
    tris = box_with_plate(1.0, 0.005)
    position, normal, _ = surface_points(tris, 96, np.random.default_rng(1), np.zeros(3))
    rel = np.abs(position[:, [0, 2]] - [0.2, 0.1])
    under = (np.abs(position[:, 1] + 1.0) < 1e-9) & (normal[:, 1] > 0) & np.all(rel < 0.3, axis=1)
    position, normal = position[under], normal[under]
    gpos, gnrm, _ = _gbuffer_images(position, normal, 8)
    light, _ = point_light([-0.3, 0.5, 0.2], 2.0)
    h, w = gpos.shape[:2]
    escaped, lost = [], []
    with BundleGeometry(device, commands, tris, bounds=(np.zeros(3), np.sqrt(3.0))) as geometry, \
            GBuffer(device, commands, gpos, gnrm, gpos) as gb, \
            EyePaths(device, commands, tris, np.full((len(tris), 3), ALBEDO), geometry.center, geometry.radius, w, h,
                     directions=16, resolution=128, seed=7, bounces=2) as eye:
        valid = np.tile(np.arange(h * w).reshape(h, w) < len(position), (eye.atlas.rows, eye.atlas.columns))
        rows, cols = np.indices(valid.shape)
        tile_of = ((rows // h) * eye.atlas.columns + cols // w)[valid]  # each path's first direction
        for _ in range(3):
            eye.trace([light], gb.images["position"], gb.images["normal"])
            first, second = eye.read()["position"][valid], eye.bounce.read()["position"][valid]
            # first vertices lost: only along grazing directions (the bundle pixel's ray,
            # up to 0.71 pixel beside x, then runs outside the box), which carry no light
            assert np.all(np.abs(eye.directions[tile_of, 1])[first[:, 3] == 0] < 0.05)
            in_gap = np.all(np.abs(first[:, [0, 2]] - [0.2, 0.1]) <= 0.4 + 1e-4, axis=1) & (first[:, 3] != 0)
            for name, v, height in (("first", first, -0.995), ("second", second[in_gap], -1.0)):
                found = v[:, 3] != 0
                lost.append(1.0 - found.mean())
                v = v[found]
                inside = np.all(np.abs(v[:, [0, 2]] - [0.2, 0.1]) <= 0.4 + 1e-4, axis=1)
                np.testing.assert_allclose(v[inside, 1], height, atol=2e-4, err_msg=f"{name} vertex through a surface")
                assert np.all(v[~inside, 1] < -0.85), f"{name} vertex outside the slit's reach"
                escaped.append((~inside).mean())
    print(f"paths out through the slit per bounce: {np.round(escaped, 3)}, lost: {np.round(lost, 4)}")
    assert max(escaped) < 0.1
    assert max(lost[1::2]) < 0.02  # second vertices: cosine-selected, hardly ever grazing


def test_multi_bounce_paths_release_everything(device, commands, sphere):
    """The kept lists (grown by the count during the trace), the path atlas and its sets go
    back with EyePaths.destroy(): every live-object count and allocated byte returns."""
    from tests.mem.test_leaks import snapshot

    tris, position, normal, light, _, _ = sphere
    gpos, gnrm, _ = _gbuffer_images(position[:64], normal[:64], 8)
    with GBuffer(device, commands, gpos, gnrm, gpos) as gb:
        device.wait_idle()
        before = snapshot()
        eye = EyePaths(device, commands, tris, np.full((len(tris), 3), ALBEDO), np.zeros(3), 1.0, 8, 8,
                       directions=4, resolution=64, bounces=3)
        eye.trace([light], gb.images["position"], gb.images["normal"])
        assert eye.archive.node_stride == eye.tracer.capacity > 1  # grown from the count
        eye.destroy()
        device.wait_idle()
        assert snapshot() == before
