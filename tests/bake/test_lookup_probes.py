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
    """Probes at the texels' own points get the texels' replicates to float precision:
    the same light samples, the same shadow tests (solver._area_light lights them after
    the texels in one pass)."""
    from types import SimpleNamespace

    from rbvk.bake.solver import AreaSource, _area_light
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
    with BundleGeometry(device, commands, tris) as geometry:
        points = np.zeros((64, 2, 4), np.float32)
        points[:, 0, :3] = receivers - geometry.center
        points[:, 1, :3], points[:, 1, 3] = [0.0, 1.0, 0.0], 1.0
        e, _, replicates, lit = _area_light(device, commands, geometry, atlas, points, (light,), 10.0,
                                            np.random.default_rng(0), probes=points[::-1].copy())
    assert e.max() > 0
    np.testing.assert_allclose(lit[:, ::-1], replicates.reshape(len(replicates), 64, 3), rtol=1e-5, atol=1e-7)
