"""Virtual point lights sampled from a reflective shadow map in proportion to flux.

Sampling runs on the host over the read-back RSM (numpy; the maps are small: 6 x 256^2
texels): N independent texels are drawn with probability p_i = w_i / W, where
w_i = sum of the texel's rgb flux and W = sum w_i, and each VPL carries
Phi_i / (N p_i), an unbiased estimate of the RSM's reflected flux. Its rgb sum is
exactly W / N, so the VPLs' total of that scalar is exactly the RSM's.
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
    out["flux"][:, :3] = flux * (total / (count * weights[texels]))[:, None]
    return (out, texels) if return_texels else out

