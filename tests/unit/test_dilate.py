"""rbvk.bake.textures.dilate, which reads only each ring's frontier, against the plain
whole-image rings it replaced (written out here, as the reference): the same texels
filled with the same values, in every mode the bake uses (gutter means, the continued
gutter with and without a floor, the light-leak fill's darkest neighbour in a region)."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.textures import EXTRAPOLATED_RINGS, STEPS, dilate, neighbour


def whole_image_dilate(image, covered, texels=4, region=None, darkest=False, extrapolate=False, lowest=0.0):
    out, known = image.copy(), covered.copy()
    for ring in range(texels):
        acc = np.zeros_like(out)
        cnt = np.zeros(known.shape, np.int64)
        best = np.full(known.shape, np.inf)
        for dy, dx in STEPS:
            k1 = neighbour(known, dy, dx, False)
            v1 = neighbour(out, dy, dx)
            if extrapolate and ring < EXTRAPOLATED_RINGS:
                both = k1 & neighbour(known, 2 * dy, 2 * dx, False)
                acc += np.where(both[..., None], 2 * v1 - neighbour(out, 2 * dy, 2 * dx), 0.0)
                cnt += both
            elif darkest:
                key = np.where(k1, v1[..., :3].sum(axis=-1), np.inf)
                better = key < best
                acc[better], best[better] = v1[better], key[better]
                cnt += k1
            else:
                acc += np.where(k1[..., None], v1, 0.0)
                cnt += k1
        grow = ~known & (cnt > 0)
        if region is not None:
            grow &= region
        if extrapolate and ring < EXTRAPOLATED_RINGS:
            value = acc[grow] / cnt[grow][:, None]
            out[grow] = value if lowest is None else np.maximum(value, lowest)
        elif darkest:
            out[grow] = acc[grow]
        else:
            out[grow] = acc[grow] / cnt[grow][:, None]
        known = known | grow
    return out


def charts(rng, h=40, w=53):
    """Rectangles and thin strips (one texel wide: no line to continue) on a background."""
    covered = np.zeros((h, w), bool)
    for _ in range(9):
        y, x = rng.integers(0, h - 3), rng.integers(0, w - 3)
        covered[y:y + rng.integers(1, 9), x:x + rng.integers(1, 12)] = True
    return covered


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("mode", [dict(), dict(texels=60), dict(extrapolate=True), dict(extrapolate=True, lowest=None),
                                  dict(darkest=True, texels=60, region="half")])
def test_frontier_rings_fill_what_whole_image_rings_fill(seed, mode):
    rng = np.random.default_rng(seed)
    covered = charts(rng)
    image = np.where(covered[..., None], rng.uniform(-0.2, 1.0, covered.shape + (5,)), 0.0)
    mode = dict(mode)
    if mode.get("region") == "half":
        mode["region"] = rng.uniform(size=covered.shape) < 0.7
    got = dilate(image, covered, **mode)
    want = whole_image_dilate(image, covered, **mode)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert not np.array_equal(got, image)  # something was filled
