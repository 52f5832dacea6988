"""The dynamic renderer's accumulated reference (`--estimator reference`) against Mitsuba 3
on the bundled Cornell box, from its /Camera at 64 x 64, headless with validation on.

The Mitsuba images are stored (`tests/data/cornell_box_mitsuba_64.npz`, float16, 16384
spp each, relative noise <= 0.5 %): path tracings of the same stage through
benchmarks/references/usd_to_mitsuba.py at max_depth 2 (direct light) and 3 (direct +
one indirect bounce, the integral the dynamic estimators estimate), made by
`python benchmarks/bench_reference_mode.py --width 64 --height 64 --test-data
tests/data/cornell_box_mitsuba_64.npz`. Compared over the pixels whose footprint is one
plane (tests/render/reference_images.py). What the checks catch: a camera off by a
fraction of a pixel or with another field of view (relative RMSE: at 128 x 128 a
quarter-pixel shift raises the direct light's from 2.3 % to 3.7-5.9 %), any radiometric
factor or colour slip (per-channel mean ratios: the direct-only mean is within 0.2 % and
the reference within 1.2 % of Mitsuba's; BENCHMARKS.md section 17);
`test_the_check_fails_on_a_shifted_camera_or_a_radiometric_slip` shows they would.

Each quantity is rendered as two independent runs (frame indices from 0 and from 10^6,
so light points and VPL sets differ); half their relative RMS difference is the noise
of their mean. Bounds are the bias measured at this size widened by three times that
noise: on the mean ratios an upper bound of it (Cauchy-Schwarz over the pixels, loose
where pixels' noise is independent), on the RMSE added in quadrature.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tests.render.reference_images import channel_ratios, compared_pixels, relative_rmse

pytestmark = pytest.mark.gpu
ROOT = Path(__file__).resolve().parent.parent.parent
STAGE = ROOT / "examples" / "cornell_box.usda"
DATA = ROOT / "tests" / "data" / "cornell_box_mitsuba_64.npz"
SIZE = 64
SECOND_RUN = 10 ** 6


def accumulate(device, commands, estimator: str, frames: int, first_index: int):
    """The running mean of `frames` re-randomised frames (the reference mode's own for
    `reference`, a host mean for `direct`) and the compared-pixel mask."""
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    opts = RenderOptions(SIZE, SIZE, estimator=estimator, resample=True, temporal=False)  # the host mean of raw frames
    scene = load_dynamic_scene(STAGE)
    renderer = DynamicRenderer(device, commands, scene, opts)
    try:
        renderer.frame_index = first_index
        view = frame_view(scene, opts, None, set())
        total = np.zeros((SIZE, SIZE, 3))
        for _ in range(frames):
            renderer.render(view, frame_lights(scene, opts, renderer))
            total += renderer.read_radiance()[..., :3]
        image = renderer.read_radiance()[..., :3].astype(np.float64) if estimator == "reference" else total / frames
        mask = compared_pixels(renderer.gbuffer.position.read(commands), renderer.gbuffer.normal.read(commands),
                               view.eye - scene.centre, scene.lights, view.world_to_clip(np.zeros(3)))
    finally:
        renderer.destroy()
    return image, mask


@pytest.fixture(scope="module")
def mitsuba():
    data = np.load(DATA)
    return {d: data[f"depth{d}"].astype(np.float64) for d in (2, 3)}


def two_runs(device, commands, estimator, frames):
    """(run a, run b, mask): two independent accumulations."""
    (a, mask), (b, _) = (accumulate(device, commands, estimator, frames, i) for i in (0, SECOND_RUN))
    return a, b, mask


def noise_of_means(a, b, reference, mask):
    """Per channel, the RMS over pixels of half the runs' difference (the noise of their
    mean) over the reference's mean: by Cauchy-Schwarz it bounds the noise of the mean
    ratio, and, times RMS/mean, of the relative RMSE."""
    d = (a - b)[mask] / 2
    return np.sqrt(np.mean(d * d, axis=0)) / reference[mask].mean(0)


@pytest.fixture(scope="module")
def direct(device, commands):
    return two_runs(device, commands, "direct", 256)


@pytest.fixture(scope="module")
def reference(device, commands):
    return two_runs(device, commands, "reference", 32)


def test_mask_keeps_most_of_the_box(direct):
    mask = direct[2]
    assert 0.6 * SIZE * SIZE < mask.sum() < 0.95 * SIZE * SIZE


def check(a, b, mask, target, ratio_range, rmse_bias):
    """Mean ratios per channel in `ratio_range` (the benchmark's measured bias) widened by
    3 x the noise bound, and the relative RMSE below `rmse_bias` and 3 x its noise added
    in quadrature (RMSE^2 = bias^2 + noise^2)."""
    image = (a + b) / 2
    noise = noise_of_means(a, b, target, mask)
    ratios = channel_ratios(image, target, mask)
    assert np.all(ratios > ratio_range[0] - 3 * noise) and np.all(ratios < ratio_range[1] + 3 * noise), \
        (ratios, noise)
    rmse, rmse_noise = relative_rmse(image, target, mask), relative_rmse(a, b, mask) / 2
    assert rmse < np.hypot(rmse_bias, 3 * rmse_noise), (rmse, rmse_noise)
    return noise


def test_direct_light_matches_mitsuba_depth_2(direct, mitsuba):
    """Exact area-light irradiance (4 jittered points a frame, 2 x 256 frames) with the
    stage's camera: ratios measured 0.9985-1.0016, RMSE 1.9 % (noise 0.3 %; the rest is
    shadow-map penumbrae and pixel-centre against pixel-area shading)."""
    noise = check(*direct, mitsuba[2], (0.995, 1.005), 0.025)
    assert np.all(noise < 0.006)


def test_reference_matches_mitsuba_depth_3(reference, mitsuba):
    """Direct + one VPL bounce (2 x 32 frames): ratios measured 0.989-0.994, RMSE 4.1 %
    (noise 1.6 %)."""
    noise = check(*reference, mitsuba[3], (0.98, 1.005), 0.045)
    assert np.all(noise < 0.03)


def test_reference_indirect_part_matches_mitsuba(reference, direct, mitsuba):
    """The reference minus the direct-only mean against Mitsuba's depth 3 - depth 2: the
    imperfect shadow maps' false occlusion takes about 3 % off, nothing else: ratios
    measured 0.968-0.975, RMSE 12 % (noise 5.5 %)."""
    (ra, rb, mask), (da, db, _) = reference, direct
    check(ra - da, rb - db, mask, mitsuba[3] - mitsuba[2], (0.95, 1.01), 0.12)


def test_the_check_fails_on_a_shifted_camera_or_a_radiometric_slip(direct, mitsuba):
    a, b, mask = direct
    for slip in (lambda x: np.roll(x, 1, axis=1),  # one pixel to the right
                 lambda x: x * np.array([1.0, 1.0, 1.03])):  # 3 % more blue
        with pytest.raises(AssertionError):
            check(slip(a), slip(b), mask, mitsuba[2], (0.995, 1.005), 0.025)
