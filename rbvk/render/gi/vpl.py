"""Virtual point lights sampled from a reflective shadow map in proportion to flux.

Here sampling runs on the host over the read-back RSM (numpy); rbvk/passes/vpl_sample.py
is the same estimator on the GPU (its uniforms are `gpu_uniforms`). N independent texels are drawn with probability p_i = w_i / W, where
w_i = sum of the texel's rgb flux and W = sum w_i, and each VPL carries
Phi_i / (N p_i), an unbiased estimate of the RSM's reflected flux. Its rgb sum is
exactly W / N, so the VPLs' total of that scalar is exactly the RSM's. A VPL's normal.w is
w_i / A_i (A_i the surface area of its texel, the map's flux.w): the reflected exitance,
from which MIS gets its area density p(y) = w_i / (W A_i).
"""
from __future__ import annotations

import numpy as np

from ...layouts import VPL


def flux_weights(flux: np.ndarray) -> np.ndarray:
    """Per-texel sampling weight: the sum of the texel's rgb flux (W)."""
    return np.asarray(flux, np.float64)[..., :3].sum(axis=-1)


def sample_vpls(rsm: dict[str, np.ndarray], count: int, rng: np.random.Generator, return_texels: bool = False):
    """`count` VPLs (a `layouts.VPL` structured array) from an RSM's position / normal /
    flux maps; none when the map reflects nothing. `return_texels` also returns the
    flat RSM texel index of each VPL."""
    weights = flux_weights(rsm["flux"]).reshape(-1)
    total = float(weights.sum())
    out = VPL.zeros(count if total > 0.0 else 0)
    if not len(out):
        return (out, np.zeros(0, np.int64)) if return_texels else out
    cdf = np.cumsum(weights)
    # searchsorted finds the first texel whose cumulative weight exceeds u: never a zero-weight one
    texels = np.minimum(np.searchsorted(cdf, rng.random(count) * cdf[-1], side="right"), len(weights) - 1)
    flux = rsm["flux"].reshape(-1, 4)[texels, :3].astype(np.float64)
    out["position"][:, :3] = rsm["position"].reshape(-1, 4)[texels, :3]
    out["position"][:, 3] = 1.0
    out["normal"][:, :3] = rsm["normal"].reshape(-1, 4)[texels, :3]
    out["normal"][:, 3] = weights[texels] / rsm["flux"].reshape(-1, 4)[texels, 3]
    out["flux"][:, :3] = flux * (total / (count * weights[texels]))[:, None]
    return (out, texels) if return_texels else out



def _pcg_hash(v: np.ndarray) -> np.ndarray:
    """glsl/include/vpl_sample.glsl's pcg_hash on uint32 arrays."""
    v = np.asarray(v, np.uint64) & 0xFFFFFFFF
    state = (v * 747796405 + 2891336453) & 0xFFFFFFFF
    word = (((state >> ((state >> 28) + 4)) ^ state) * 277803737) & 0xFFFFFFFF
    return ((word >> 22) ^ word) & 0xFFFFFFFF


def gpu_uniforms(count: int, seed: int) -> np.ndarray:
    """The uniforms in [0, 1) the GPU sampler draws for VPLs 0..count-1 with `seed`."""
    k = np.arange(count, dtype=np.uint64)
    return (_pcg_hash(k ^ _pcg_hash(np.uint64(seed & 0xFFFFFFFF))) >> 8).astype(np.float64) / 16777216.0
