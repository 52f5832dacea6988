"""VPLs sampled from a GPU reflective shadow map: in proportion to flux (chi-square over
RSM regions), and carrying exactly the RSM's reflected flux in total."""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pytest
from scipy import stats

from rbvk.bundle.geometry import BundleGeometry
from rbvk.layouts import CONSTANTS
from rbvk.passes.rsm import ReflectiveShadowMap
from rbvk.render.gi.rsm_light import RsmLight, orthonormal_frame
from rbvk.render.gi.vpl import flux_weights, sample_vpls
from tests.gi.scenes import floor, quad

pytestmark = pytest.mark.gpu


@contextmanager
def _corner_rsm_pass(device, commands, albedo_wall, power=1.0):
    """A floor and a back wall of another albedo under a sphere light: flux varies over
    the 64^2 cube map by distance, angle and albedo. Yields the rendered pass."""
    tris = np.concatenate([floor(), quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])])
    albedo = np.array([[0.7, 0.6, 0.5]] * 2 + [albedo_wall] * 2)
    light = RsmLight(CONSTANTS["RSM_ISOTROPIC"], orthonormal_frame([0.0, 1.0, 0.0]), np.array([0.3, 1.2, 0.2]),
                     power * np.array([5.0, 4.0, 3.0]))
    with BundleGeometry(device, commands, tris) as geometry, \
            ReflectiveShadowMap(device, commands, geometry, albedo, 64) as rsm:
        rsm.run(light)
        yield rsm


def _corner_rsm(device, commands, albedo_wall):
    with _corner_rsm_pass(device, commands, albedo_wall) as rsm:
        return rsm.read()


def _chi_square(expected, observed):
    """(statistic, degrees of freedom, p-value); regions expecting fewer than 5 draws are
    pooled into one, regions expecting none are left out."""
    small, large = (expected > 0) & (expected < 5), expected >= 5
    e, o = expected[large], observed[large]
    if small.any():
        e, o = np.append(e, expected[small].sum()), np.append(o, observed[small].sum())
    chi2 = float(((o - e) ** 2 / e).sum())
    return chi2, len(e) - 1, float(stats.chi2.sf(chi2, len(e) - 1))


def test_vpls_are_drawn_in_proportion_to_flux(device, commands):
    rsm = _corner_rsm(device, commands, [0.2, 0.4, 0.9])
    count = 40000
    vpls, texels = sample_vpls(rsm, count, np.random.default_rng(7), return_texels=True)
    weights = flux_weights(rsm["flux"])  # (64, 384)
    flat = rsm["flux"].reshape(-1, 4)
    np.testing.assert_allclose(vpls["normal"][:, 3], weights.reshape(-1)[texels] / flat[texels, 3], rtol=1e-6)
    np.testing.assert_allclose(vpls["position"][:, :3], rsm["position"].reshape(-1, 4)[texels, :3])
    # regions: 8 x 8 texel blocks; those expecting fewer than 5 draws are pooled
    block = lambda a: a.reshape(8, 8, 48, 8).sum(axis=(1, 3)).reshape(-1)
    expected = block(weights) / weights.sum() * count
    drawn = np.zeros(weights.size)
    np.add.at(drawn, texels, 1.0)
    observed = block(drawn.reshape(weights.shape))
    assert observed[expected == 0].sum() == 0  # never a texel that reflects nothing
    assert (expected >= 5).sum() > 50
    chi2, dof, p = _chi_square(expected, observed)
    assert p > 1e-3, f"chi2 = {chi2:.1f} over {dof} degrees of freedom, p = {p:.2g}"


def test_vpl_sampler_rejects_a_skewed_distribution(device, commands):
    """The chi-square test above can fail: it rejects draws proportional to flux squared."""
    rsm = _corner_rsm(device, commands, [0.2, 0.4, 0.9])
    skewed = dict(rsm, flux=rsm["flux"] ** 2)
    _, texels = sample_vpls(skewed, 40000, np.random.default_rng(7), return_texels=True)
    weights = flux_weights(rsm["flux"])
    expected = weights.reshape(-1) / weights.sum() * 40000
    drawn = np.bincount(texels, minlength=weights.size).astype(float)
    e, o = expected.reshape(8, 8, 48, 8).sum((1, 3)).ravel(), drawn.reshape(8, 8, 48, 8).sum((1, 3)).ravel()
    assert _chi_square(e, o)[2] < 1e-6


def test_total_vpl_flux_equals_the_rsm_reflected_flux(device, commands):
    rsm = _corner_rsm(device, commands, [0.7, 0.6, 0.5])  # one albedo: one colour everywhere
    total = rsm["flux"][..., :3].astype(np.float64).sum(axis=(0, 1))
    for count in (1, 7, 256):
        vpls = sample_vpls(rsm, count, np.random.default_rng(count))
        np.testing.assert_allclose(vpls["flux"][:, :3].astype(np.float64).sum(axis=0), total, rtol=1e-5)
    # two albedos: the rgb sum is exact, each channel unbiased (within 5 standard errors)
    rsm = _corner_rsm(device, commands, [0.1, 0.5, 0.9])
    total = rsm["flux"][..., :3].astype(np.float64).sum(axis=(0, 1))
    runs = np.array([sample_vpls(rsm, 256, np.random.default_rng(s))["flux"][:, :3].sum(axis=0) for s in range(64)])
    np.testing.assert_allclose(runs.sum(axis=1), total.sum(), rtol=1e-5)
    err = np.abs(runs.mean(axis=0) - total) / (runs.std(axis=0, ddof=1) / np.sqrt(len(runs)))
    assert np.all(err < 5.0), err
    assert len(sample_vpls(dict(rsm, flux=np.zeros_like(rsm["flux"])), 16, np.random.default_rng(0))) == 0
