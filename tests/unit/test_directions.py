"""Bundle direction sets: unit, reproducible, uniform, and better than i.i.d. sampling.

The two checkers (`chi_square_pvalue`, `worst_error_ratio`) are also run on sets that
must be rejected, so a broken checker cannot let a broken generator through.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from rbvk.bundle.directions import bundle_directions, random_rotation, spherical_fibonacci

N = 4096
SEEDS = [0, 1, 2, 12345]
# Required accuracy of stratified means, in units of the i.i.d. standard error. Spherical
# Fibonacci at n = 4096 reaches ~0.002; i.i.d. sampling is ~|N(0, 1)| per function.
MAX_ERROR_RATIO = 0.05


# -- checkers ---------------------------------------------------------------------


def chi_square_pvalue(dirs: np.ndarray, n_z: int = 8, n_phi: int = 16) -> float:
    """p-value of Pearson's chi-square test against uniform, on n_z x n_phi equal-area bins.

    Bins are equal area because on the unit sphere area is uniform in z and in phi.
    """
    z_bin = np.clip(((dirs[:, 2] + 1.0) / 2.0 * n_z).astype(int), 0, n_z - 1)
    phi = np.mod(np.arctan2(dirs[:, 1], dirs[:, 0]), 2.0 * np.pi)
    phi_bin = np.clip((phi / (2.0 * np.pi) * n_phi).astype(int), 0, n_phi - 1)
    counts = np.bincount(z_bin * n_phi + phi_bin, minlength=n_z * n_phi)
    return float(stats.chisquare(counts).pvalue)


def _real_sh_l123(n: np.ndarray) -> np.ndarray:
    """(15, N) real spherical harmonics of degree 1..3 (unnormalised; each has mean 0)."""
    x, y, z = n.T
    return np.stack(
        [
            x, y, z,  # l = 1
            x * y, y * z, z * x, x * x - y * y, 3 * z * z - 1,  # l = 2
            x * (x * x - 3 * y * y), y * (3 * x * x - y * y), x * y * z,  # l = 3
            x * (5 * z * z - 1), y * (5 * z * z - 1), z * (5 * z * z - 3), z * (x * x - y * y),
        ]
    )


_LOBE_AXES = np.array([[0.0, 0.0, 1.0], [0.6, -0.8, 0.0], [0.267, 0.534, -0.802]])
_LOBE_POWERS = (1, 2, 4, 8)


def _test_functions(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values (F, N) of smooth test functions and their exact means over the sphere (F,)."""
    axes = _LOBE_AXES / np.linalg.norm(_LOBE_AXES, axis=1, keepdims=True)
    cos = np.clip(axes @ n.T, 0.0, None)  # (3, N)
    lobes = np.concatenate([cos**k for k in _LOBE_POWERS])  # (4*3, N)
    # Mean of max(0, cos)^k over the sphere: (1/4pi) * 2pi * int_0^1 c^k dc = 1/(2(k+1)).
    lobe_means = np.repeat([1.0 / (2 * (k + 1)) for k in _LOBE_POWERS], len(axes))
    sh = _real_sh_l123(n)
    return np.concatenate([lobes, sh]), np.concatenate([lobe_means, np.zeros(len(sh))])


def _iid_standard_deviations() -> np.ndarray:
    """Per-function standard deviation under uniform sampling, from a large i.i.d. sample."""
    rng = np.random.default_rng(2024)
    big = rng.standard_normal((200_000, 3))
    big /= np.linalg.norm(big, axis=1, keepdims=True)
    values, _ = _test_functions(big)
    return values.std(axis=1)


_IID_STD = _iid_standard_deviations()


def worst_error_ratio(dirs: np.ndarray) -> float:
    """max over test functions of |sample mean - exact mean| / (i.i.d. standard error)."""
    values, exact = _test_functions(dirs)
    err = np.abs(values.mean(axis=1) - exact)
    return float(np.max(err / (_IID_STD / np.sqrt(len(dirs)))))


def _hemisphere_set(n: int) -> np.ndarray:
    """Stratified but wrong: every direction folded into z >= 0."""
    d = bundle_directions(n, seed=7)
    d[:, 2] = np.abs(d[:, 2])
    return d


def _latlong_set(n: int) -> np.ndarray:
    """Subtly wrong: uniform in polar angle instead of in z, so it clusters at the poles."""
    rng = np.random.default_rng(3)
    theta = rng.uniform(0.0, np.pi, n)
    phi = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.stack([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)], axis=1)


def _iid_set(n: int) -> np.ndarray:
    d = np.random.default_rng(11).standard_normal((n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


# -- basic properties ---------------------------------------------------------------


@pytest.mark.parametrize("n", [1, 2, 17, N])
def test_directions_are_unit_float64(n: int) -> None:
    d = bundle_directions(n, seed=5)
    assert d.shape == (n, 3) and d.dtype == np.float64
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, rtol=0, atol=1e-14)


def test_zero_directions() -> None:
    assert bundle_directions(0, seed=0).shape == (0, 3)


@pytest.mark.parametrize("bad", [-1, 2.5, True])
def test_invalid_n_rejected(bad) -> None:
    with pytest.raises(ValueError):
        bundle_directions(bad, seed=0)


def test_same_seed_is_bit_identical() -> None:
    assert np.array_equal(bundle_directions(N, seed=42), bundle_directions(N, seed=42))


def test_different_seeds_differ() -> None:
    sets = [bundle_directions(256, seed=s) for s in SEEDS]
    for i in range(len(sets)):
        for j in range(i + 1, len(sets)):
            # A different rotation moves the points by a macroscopic amount, not by rounding.
            assert np.max(np.abs(sets[i] - sets[j])) > 0.1


def test_directions_are_distinct() -> None:
    n = 1024
    d = bundle_directions(n, seed=3)
    nearest = np.sort(d @ d.T, axis=1)[:, -2]  # largest cosine to another point
    # Spherical Fibonacci points are ~sqrt(4 pi / n) apart; none nearly coincide.
    assert np.max(nearest) < np.cos(0.3 * np.sqrt(4 * np.pi / n))


def test_random_rotation_is_proper_orthogonal() -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        q = random_rotation(rng)
        np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(q) == pytest.approx(1.0, abs=1e-14)


def test_random_rotation_is_uniform() -> None:
    # Under a Haar rotation the image of any fixed vector is uniform on the sphere.
    rng = np.random.default_rng(1)
    images = np.array([random_rotation(rng) @ np.array([0.0, 0.0, 1.0]) for _ in range(N)])
    assert chi_square_pvalue(images) > 1e-3


def test_rotation_preserves_the_point_set_shape() -> None:
    # bundle_directions must be a rotated spherical Fibonacci set: same Gram matrix.
    base = spherical_fibonacci(64)
    rotated = bundle_directions(64, seed=9)
    np.testing.assert_allclose(rotated @ rotated.T, base @ base.T, atol=1e-13)


# -- uniformity -----------------------------------------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_chi_square_accepts_bundle_directions(seed: int) -> None:
    assert chi_square_pvalue(bundle_directions(N, seed)) > 1e-3


@pytest.mark.parametrize("bad_set", [_hemisphere_set, _latlong_set])
def test_chi_square_rejects_non_uniform_sets(bad_set) -> None:
    assert chi_square_pvalue(bad_set(N)) < 1e-6


def test_chi_square_accepts_iid_uniform() -> None:
    # Sanity of the checker itself: a truly uniform i.i.d. set passes.
    assert chi_square_pvalue(_iid_set(N)) > 1e-3


# -- stratification -------------------------------------------------------------------


def test_exact_means_of_test_functions() -> None:
    # The analytic means used by the checker agree with a large i.i.d. estimate.
    rng = np.random.default_rng(99)
    big = rng.standard_normal((200_000, 3))
    big /= np.linalg.norm(big, axis=1, keepdims=True)
    values, exact = _test_functions(big)
    se = values.std(axis=1) / np.sqrt(big.shape[0])
    assert np.all(np.abs(values.mean(axis=1) - exact) < 5 * se)


@pytest.mark.parametrize("seed", SEEDS)
def test_stratification_beats_iid_sampling(seed: int) -> None:
    # Every test-function mean must be far more accurate than i.i.d. sampling's
    # standard error.
    assert worst_error_ratio(bundle_directions(N, seed)) < MAX_ERROR_RATIO


def test_stratification_checker_rejects_iid_sampling() -> None:
    # With 27 functions, P(all i.i.d. errors < 0.05 SE) ~ 0.04**27: the checker is not vacuous.
    assert worst_error_ratio(_iid_set(N)) > MAX_ERROR_RATIO


@pytest.mark.parametrize("bad_set", [_hemisphere_set, _latlong_set])
def test_stratification_checker_rejects_non_uniform_sets(bad_set) -> None:
    assert worst_error_ratio(bad_set(N)) > 5.0
