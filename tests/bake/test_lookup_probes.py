"""The area lights' lookup error measured at probes (rbvk.bake.lookup_probes): the
estimator against a dense numerical integral of the same lookup's error, with noise
that it must take off; the probes drawn by weight and only where the texel is open; and
the area-light pass lighting probes with the texels' own samples (GPU)."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import SUPERSAMPLE, rasterize_atlas
from rbvk.bake.lookup_probes import bilinear, draw_probes, lookup_square

SIDE = 16  # texels across the square chart


def square_atlas():
    """A 1 x 1 m square (two triangles, z = 0) filling a SIDE^2 atlas but for a
    one-texel gutter, and its triangles."""
    tris = np.array([[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]], float)
    inner = (SIDE - 2) / SIDE
    uvs = tris[..., :2] * inner + 1 / SIDE
    return rasterize_atlas(tris, uvs, SIDE, SIDE), tris


def shadow_edge(x: np.ndarray) -> np.ndarray:
    """A contact shadow's edge: dark, then lit, from a line through the middle of a texel."""
    return np.where(x > 0.43, 1.0, 0.1)


def test_bilinear_is_exact_for_a_linear_field():
    ys, xs = np.mgrid[0:SIDE, 0:SIDE]
    image = np.stack([(xs + 0.5) * 2 + (ys + 0.5), np.ones_like(xs)], axis=-1).astype(float)
    uv = np.random.default_rng(1).uniform(1 / SIDE, 1 - 1 / SIDE, (200, 2))
    got = bilinear(image, uv)
    np.testing.assert_allclose(got[:, 0], uv[:, 0] * SIDE * 2 + uv[:, 1] * SIDE, rtol=1e-12)


def test_the_estimate_is_the_lookups_mean_square_error_with_the_noise_taken_off():
    """A shadow edge across the chart, its texels noisy in 4 replicates (as are the probes'
    own values): the probes' estimate of the lookup's mean square error, averaged over 16
    draws of 1024 probes, is the dense integral of (bilinear lookup - light)^2 over the
    chart within 15 % (one draw's spread is about 17 %), although the noise alone would add
    nearly three times the error."""
    atlas, tris = square_atlas()
    known = atlas.covered
    ys, xs = np.nonzero(known)
    # texel centres' world x: uv back to the square
    inner = (SIDE - 2) / SIDE
    centre_x = np.zeros(known.shape)
    centre_x[ys, xs] = ((xs + 0.5) / SIDE - 1 / SIDE) / inner
    clean = np.where(known, shadow_edge(centre_x), 0.0)[..., None].repeat(3, axis=2)
    albedo = np.full(clean.shape, np.pi)  # reflected radiance = irradiance
    sigma, k = 0.25, 4
    got = []
    for seed in range(16):
        rng = np.random.default_rng(seed)
        probes = draw_probes(atlas, tris, atlas.texel_area, known,
                             np.full(known.shape, (1 << SUPERSAMPLE ** 2) - 1), rng)
        assert probes is not None and len(probes.texel) >= 1024
        light = shadow_edge(probes.points[:, 0, 0])[:, None].repeat(3, axis=1)
        maps = clean + rng.normal(0, sigma, (k,) + clean.shape) * known[..., None]
        lit = light + rng.normal(0, sigma, (k,) + light.shape)
        got.append(lookup_square(maps, lit, probes, albedo))
    # the dense integral over the square of the clean map's lookup error
    g = (np.arange(400) + 0.5) / 400
    px, py = np.meshgrid(g, g)
    uv = np.stack([px.ravel(), py.ravel()], axis=1) * inner + 1 / SIDE
    want = float(((bilinear(clean, uv)[:, 0] - shadow_edge(px.ravel())) ** 2).mean())
    noise = sigma ** 2 * 2 / k  # about what a plain mean of squared differences would add
    assert noise > 2.5 * want
    assert np.mean(got) == pytest.approx(want, rel=0.15)


def test_probes_follow_the_weights_and_keep_to_open_cells():
    """Weights 3 on the left half, 1 on the right: three times the probes on the left
    (within 5 sigma); none in a texel of zero weight; none in a closed sub-cell."""
    atlas, tris = square_atlas()
    known = atlas.covered
    weight = np.where(known, 1.0, 0.0)
    weight[:, : SIDE // 2] *= 3
    weight[5, 5] = 0.0
    mask = np.full(known.shape, (1 << SUPERSAMPLE ** 2) - 1)
    mask[8, 8] = 1  # only sub-cell 0 open
    probes = draw_probes(atlas, tris, weight, known, mask, np.random.default_rng(0))
    ys, xs = np.divmod(probes.texel, SIDE)
    left = np.count_nonzero(xs < SIDE // 2)
    n = len(probes.texel)
    p = 3 * weight[:, : SIDE // 2].sum() / 3 / (weight.sum())  # the left's share of the weight
    assert abs(left - n * p) < 5 * np.sqrt(n * p * (1 - p))
    assert not np.any((ys == 5) & (xs == 5))
    in_88 = (ys == 8) & (xs == 8)
    cell = probes.uv[in_88] * SIDE - [8, 8]  # position within the texel
    assert np.all(cell < 1.0 / SUPERSAMPLE + 1e-9)


@pytest.mark.gpu
def test_probes_are_lit_by_the_texels_own_samples(bake_device):
    """Probes at the texels' own points, lit by replaying the texels' pass's samples
    (solver._probe_light), get the texels' replicates to float precision: the same light
    samples, the same shadow tests; the adaptive pass stopped where its error said."""
    from types import SimpleNamespace

    from rbvk.bake.solver import AreaSource, LightSamples, _area_light, _probe_light
    from rbvk.bundle.geometry import BundleGeometry
    from tests.bake.test_area_light_shadows import box_on_floor

    device, commands = bake_device
    tris, (corner, e0, e1) = box_on_floor()
    normal = np.array([0.0, -1.0, 0.0])

    def draw(uv):
        pts = np.asarray(corner) + uv[:, :1] * np.asarray(e0) + uv[:, 1:] * np.asarray(e1)
        return pts, np.broadcast_to(normal, pts.shape).copy()

    light = AreaSource(draw, np.full(3, 5.0 * 0.24), batch=32)
    rng = np.random.default_rng(2)
    receivers = np.stack([rng.uniform(-0.9, 0.9, 64), np.zeros(64), rng.uniform(-0.9, 0.9, 64)], axis=1)
    atlas = SimpleNamespace(covered=np.ones((1, 64), bool), texel_area=np.full((1, 64), 4e-4), height=1, width=64)
    taken = LightSamples()
    with BundleGeometry(device, commands, tris) as geometry:
        points = np.zeros((64, 2, 4), np.float32)
        points[:, 0, :3] = receivers - geometry.center
        points[:, 1, :3], points[:, 1, 3] = [0.0, 1.0, 0.0], 1.0
        e, _, replicates = _area_light(device, commands, geometry, atlas, points, (light,), 0.02,
                                       np.random.default_rng(0), record=taken)
        lit = _probe_light(device, commands, geometry, points[::-1].copy(), (light,), taken)
    assert e.max() > 0 and taken.counts[0] > 0 and len(taken.shifts) == 1
    np.testing.assert_allclose(lit[:, ::-1], replicates.reshape(len(replicates), 64, 3), rtol=1e-5, atol=1e-7)


def test_pixel_probes_lie_where_their_lookups_read_and_average_like_a_pixel():
    """Probes drawn from camera pixels (rbvk.bake.view_weights.View): each point lies on
    the square where its lookup position maps (world x, y = the chart's uv, unscaled); a
    pixel with a lookup off the charts is never drawn; and a probe's error is its pixel's
    mean: a lookup error that changes sign within each pixel averages out, as the
    rendered pixel does, where single points would count it."""
    from rbvk.bake.lookup_probes import LookupProbes, pixel_probes, probe_squares

    atlas, tris = square_atlas()
    known = atlas.covered
    inner = (SIDE - 2) / SIDE
    rng = np.random.default_rng(5)
    centres = rng.uniform(1.5, SIDE - 2.5, (300, 2))  # texel coordinates, inside the chart
    offsets = np.array([[-0.25, -0.25], [0.25, -0.25], [-0.25, 0.25], [0.25, 0.25]])
    pixels = centres[:, None, :] + offsets
    pixels[0, 0] = [-0.4, -0.4]  # off the chart (the gutter's corner)
    probes = pixel_probes(atlas, tris, pixels, np.ones(len(pixels)), known, rng)
    assert probes.per == 4 and probes.count >= 1024
    chosen = probes.uv.reshape(-1, 4, 2)
    world = (probes.uv - 1 / SIDE) / inner
    np.testing.assert_allclose(probes.points[:, 0, :2], world, atol=1e-9)
    first = (pixels[0] + 0.5) / SIDE
    assert not np.any(np.all(np.isclose(chosen, first), axis=(1, 2)))
    # light +d and -d at a pixel's two halves, the map flat: each point misses by d, the pixel by 0
    k, d = 4, 0.2
    sign = np.tile([1.0, -1.0, 1.0, -1.0], probes.count)[:, None]
    light = np.broadcast_to(1.0 + d * sign, (k, len(probes.texel), 3))
    maps = np.ones((k, SIDE, SIDE, 3))
    albedo = np.full((SIDE, SIDE, 3), np.pi)
    np.testing.assert_allclose(probe_squares(maps, light, probes, albedo), 0.0, atol=1e-12)
    single = LookupProbes(probes.texel, probes.uv, probes.points, 1)
    np.testing.assert_allclose(probe_squares(maps, light, single, albedo), 3 * d * d, rtol=1e-9)


def test_pixels_drawn_by_importance_keep_the_estimate_unbiased():
    """Half the pixels drawn where the light jumps between texels (`jumps`): the column of
    texels with the jump gets far more probes than its share, and the factors make up
    for it: their mean is 1 (E_q[w / q] = 1) and the weighted share of the jump's column
    is its share of the weights."""
    from rbvk.bake.lookup_probes import jumps, pixel_probes

    atlas, tris = square_atlas()
    known = atlas.covered
    radiance = np.where(np.arange(SIDE)[None, :, None] >= 7, 1.0, 0.0) * np.ones((SIDE, SIDE, 3))
    importance = jumps(radiance, atlas.covered)
    assert importance.reshape(SIDE, SIDE)[5, 6] > 0 and importance.reshape(SIDE, SIDE)[5, 3] == 0
    rng = np.random.default_rng(9)
    centres = np.stack(np.meshgrid(np.linspace(1.6, SIDE - 2.6, 60), np.linspace(1.6, SIDE - 2.6, 60)), -1)
    pixels = centres.reshape(-1, 1, 2) + np.array([[-0.2, -0.2], [0.2, -0.2], [-0.2, 0.2], [0.2, 0.2]])
    probes = pixel_probes(atlas, tris, pixels, np.ones(len(pixels)), known, rng, importance=importance)
    home = probes.home % SIDE
    at_jump = (home == 6) | (home == 7)
    assert at_jump.mean() > 0.4  # about 0.5 + 0.5 * (2 / 14): drawn far above its share
    assert probes.factor.mean() == pytest.approx(1.0, abs=0.05)
    share = (probes.factor * at_jump).sum() / probes.factor.sum()
    assert share == pytest.approx(np.mean((np.floor(pixels[:, 0, 0] + 0.5) % SIDE == 6) |
                                          (np.floor(pixels[:, 0, 0] + 0.5) % SIDE == 7)), abs=0.03)
