"""The area-light pass's runs (rbvk.passes.area_light): recorded once per batch size, each
sample's record read from a buffer. Every sample of a run is drawn, however many a run
holds, and a run's sums are those of its samples one at a time against numpy."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas, texel_points
from rbvk.bundle.geometry import BundleGeometry
from rbvk.passes.area_light import SAMPLE_CHUNK, AreaLightPass
from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu


def _scene():
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])  # normal +y
    blocker = quad([-0.25, 0.75, -0.25], [0.5, 0, 0], [0, 0, 0.5])  # normal -y
    tris = np.concatenate([floor, blocker])
    return tris, build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)


def _sums(bake_device, samples, splits):
    """The (2, texels, 3) half sums after running `samples` (n, 3) in runs of `splits`."""
    device, commands = bake_device
    tris, atlas = _scene()
    with BundleGeometry(device, commands, tris) as geometry:
        points = texel_points(atlas, tris)
        points[:, 0, :3] -= geometry.center
        normals = np.tile([0.0, -1.0, 0.0], (len(samples), 1))
        with AreaLightPass(device, commands, geometry, points, face=64) as shadow:
            shadow.clear()
            start, sums = 0, None
            for size in splits:
                part = samples[start:start + size] - geometry.center
                sums = shadow.run(part, normals[start:start + size], [1.0, 1.0, 1.0], bias=1e-4, near=1e-4,
                                  far=20.0, half=0)
                start += size
            return sums, points, geometry.center


def test_a_run_longer_than_a_submission_draws_every_sample(bake_device):
    rng = np.random.default_rng(3)
    n = SAMPLE_CHUNK + 37
    samples = np.column_stack([rng.uniform(-0.5, 0.5, n), np.full(n, 1.5), rng.uniform(-0.5, 0.5, n)])
    whole, points, centre = _sums(bake_device, samples, [n])
    pieces, _, _ = _sums(bake_device, samples, [5, SAMPLE_CHUNK - 9, 40, n - SAMPLE_CHUNK - 36])
    np.testing.assert_allclose(whole, pieces, rtol=1e-5, atol=1e-7)
    assert not whole[1].any()  # every run went to half 0

    # numpy: sum over samples of cos_x cos_y / d^2 where the segment misses the blocker
    covered = points[:, 1, 3] > 0
    x = points[covered, 0, :3] + centre
    nx = points[covered, 1, :3]
    rel = x[:, None, :] - samples[None]  # (texels, n, 3) from the sample to the receiver
    d2 = (rel ** 2).sum(-1)
    w = rel / np.sqrt(d2)[..., None]
    cos_x, cos_y = np.clip(-(w * nx[:, None]).sum(-1), 0, None), np.clip(-w[..., 1], 0, None)
    t = (0.75 - samples[None, :, 1]) / rel[..., 1]  # where the segment is at the blocker's height
    at = samples[None] + t[..., None] * rel
    blocked = (t > 0) & (t < 1) & (np.abs(at[..., 0]) < 0.25) & (np.abs(at[..., 2]) < 0.25)
    floor = np.abs(x[:, 1]) < 1e-6
    want = np.where(blocked, 0.0, cos_x * cos_y / d2).sum(axis=1)
    got = whole[0][covered][:, 0]
    # floor texels away from the blocker's shadow edges (the texel point against a few
    # grazing samples); the blocker's own texels face away from every sample
    square = np.abs(at[..., [0, 2]]).max(axis=-1)  # the segment's reach at the blocker's height
    grazing = (t > 0) & (t < 1) & (np.abs(square - 0.25) < 0.005)
    clear = floor & ~grazing.any(axis=1)
    assert clear.sum() > 100 and (blocked.any(axis=1) & clear).sum() > 10
    np.testing.assert_allclose(got[clear], want[clear], rtol=2e-3)
