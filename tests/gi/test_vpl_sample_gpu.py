"""The GPU VPL sampler against numpy: its prefix sum, its draws (same uniforms, same
texels), chi-square against flux, and total flux."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.layouts import VPL
from rbvk.passes.vpl_sample import VplSampler
from rbvk.render.gi.vpl import flux_weights, gpu_uniforms
from rbvk.vk import buffer as buf
from rbvk.vk.buffer import Buffer
from tests.gi.test_vpl_sampling import _chi_square, _corner_rsm_pass

pytestmark = pytest.mark.gpu


def _gpu_draw(device, commands, rsm, count, seed):
    with Buffer(device, VPL.size * count, buf.STORAGE | buf.TRANSFER_SRC, "test/vpls") as vpls, \
            VplSampler(device, commands, rsm, vpls) as sampler:
        with commands.one_shot("test/sample") as cmd:
            sampler.record(cmd, count, seed)
        return vpls.read(commands, VPL.dtype, count), sampler.read_cdf()


def test_gpu_sampler_draws_the_texels_numpy_draws_with_its_uniforms(device, commands):
    with _corner_rsm_pass(device, commands, [0.2, 0.4, 0.9]) as rsm:
        maps = rsm.read()
        vpls, cdf = _gpu_draw(device, commands, rsm, 4096, seed=12345)
    weights = flux_weights(maps["flux"]).reshape(-1)
    np.testing.assert_allclose(cdf, np.cumsum(weights), rtol=2e-5)
    assert np.all(np.diff(cdf) >= 0)
    # numpy's choice with the GPU's own prefix sums and the GPU's uniforms: the same texels
    u = gpu_uniforms(4096, 12345)
    target = np.minimum((u * cdf[-1]).astype(np.float32), np.nextafter(cdf[-1], np.float32(0)))
    texels = np.searchsorted(cdf, target, side="right")
    assert weights[texels].min() > 0
    flat = {name: maps[name].reshape(-1, 4) for name in maps}
    np.testing.assert_array_equal(vpls["position"][:, :3], flat["position"][texels, :3])
    np.testing.assert_array_equal(vpls["normal"][:, :3], flat["normal"][texels, :3])
    np.testing.assert_allclose(vpls["normal"][:, 3], weights[texels] / flat["flux"][texels, 3], rtol=1e-6)
    expected_flux = flat["flux"][texels, :3] * (cdf[-1] / (4096 * weights[texels]))[:, None]
    np.testing.assert_allclose(vpls["flux"][:, :3], expected_flux, rtol=1e-5)
    # each VPL's rgb sum is W / N: the total is exactly the map's
    np.testing.assert_allclose(vpls["flux"][:, :3].sum(), weights.sum(), rtol=1e-4)


def test_gpu_sampler_follows_flux_chi_square(device, commands):
    with _corner_rsm_pass(device, commands, [0.2, 0.4, 0.9]) as rsm:
        maps = rsm.read()
        vpls, _ = _gpu_draw(device, commands, rsm, 40000, seed=7)
    weights = flux_weights(maps["flux"])
    index = {tuple(p): i for i, p in enumerate(maps["position"].reshape(-1, 4)[:, :3])}
    texels = np.array([index[tuple(p)] for p in vpls["position"][:, :3]])
    drawn = np.bincount(texels, minlength=weights.size).astype(float)
    block = lambda a: a.reshape(8, 8, 48, 8).sum(axis=(1, 3)).reshape(-1)
    chi2, dof, p = _chi_square(block(weights) / weights.sum() * 40000, block(drawn.reshape(weights.shape)))
    assert p > 1e-3, f"chi2 = {chi2:.1f} over {dof} degrees of freedom, p = {p:.2g}"


def test_gpu_sampler_of_a_dark_map_gives_dark_vpls(device, commands):
    with _corner_rsm_pass(device, commands, [0.2, 0.4, 0.9], power=0.0) as rsm:
        vpls, cdf = _gpu_draw(device, commands, rsm, 16, seed=1)
    assert cdf[-1] == 0.0 and not vpls["flux"].any()
