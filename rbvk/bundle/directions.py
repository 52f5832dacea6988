"""Bundle direction sets: stratified, randomly rotated points on the unit sphere.

Global illumination by ray bundles estimates an integral over all directions by an
average over the bundle directions. With ``n`` i.i.d. uniform directions the error
of that average falls like ``n**-0.5``. A stratified low-discrepancy set (spherical
Fibonacci points: equal-area bands in ``z``, golden-angle steps in ``phi``) covers the
sphere evenly, so for the smooth or piecewise-smooth integrands of lighting the error
falls much faster (roughly ``n**-0.75`` to ``n**-1``); at a few thousand directions it is
an order of magnitude below i.i.d. sampling.

A fixed point set would give the same directional bias in every bake, visible as
structured artefacts. Applying a uniformly random rotation keeps the stratification
(rotations preserve distances and areas) while making the estimator unbiased over
bakes; seeding the rotation makes each bake reproducible.
"""

from __future__ import annotations

import numpy as np

__all__ = ["bundle_directions", "random_rotation", "spherical_fibonacci"]

_GOLDEN_RATIO = (1.0 + 5.0**0.5) / 2.0


def spherical_fibonacci(n: int) -> np.ndarray:
    """(n, 3) spherical Fibonacci points: unrotated, deterministic, stratified in ``z``.

    Point ``i`` sits in the middle of the ``i``-th of ``n`` equal-area ``z`` bands
    (``z = 1 - (2i + 1)/n``, equal area because area is linear in ``z`` on a sphere) at
    azimuth ``2 pi frac(i / golden ratio)``, the most irrational rotation, so that
    neighbouring bands never line up.
    """
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    i = np.arange(n, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / max(n, 1)  # max(): n == 0 gives an empty set, not a 0/0
    phi = 2.0 * np.pi * np.mod(i / _GOLDEN_RATIO, 1.0)
    rho = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """(3, 3) rotation matrix drawn from the uniform (Haar) distribution on SO(3).

    A 4D standard normal vector, normalised, is uniform on the unit 3-sphere of
    quaternions, and the double cover S^3 -> SO(3) maps that to the Haar measure.
    """
    q = rng.standard_normal(4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def bundle_directions(n: int, seed: int) -> np.ndarray:
    """(n, 3) float64 unit bundle directions: spherical Fibonacci points under a random rotation.

    The same ``seed`` gives bit-identical output; different seeds give different
    rotations. See the module docstring for why stratify and why rotate.
    """
    if isinstance(n, bool) or int(n) != n or n < 0:
        raise ValueError(f"n must be a non-negative integer, got {n!r}")
    rotation = random_rotation(np.random.default_rng(seed))
    dirs = spherical_fibonacci(int(n)) @ rotation.T
    # Renormalise: the rotation is orthogonal only to rounding, and callers (the GPU frame
    # builder) check |d| = 1.
    return dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
