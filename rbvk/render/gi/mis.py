"""Multiple importance sampling of the bidirectional estimator (Veach & Guibas 1995).

A one-bounce indirect path x <- y <- light (x a G-buffer point, y the bounce point) is
sampled two ways:

- **VPL** (light subpath): y is a VPL drawn from the reflective shadow map in proportion
  to flux. Per VPL its area density is p_vpl(y) = w_texel / (W A_texel(y)), with w the
  texel's (rgb-summed) flux, W the map's total and A_texel(y) the surface area the texel
  covers; since w = albedo x power onto that area, p_vpl(y) = |albedo(y) E_light(y)| / W,
  the reflected exitance of y over the total (`vpl_area_pdf`);
- **eye** (ray-bundles): y is the first hit from x along a bundle direction of solid-angle
  density p_w, so p_eye(y) = p_w cos(theta_y) / |x - y|^2 (`eye_area_pdf`); uniform
  sphere directions (the bundles' spherical Fibonacci set) have p_w = 1 / (4 pi).

With n_s samples of strategy s, the weight of a sample taken by s is
(n_s p_s)^beta / sum_t (n_t p_t)^beta: beta = 1 balance, beta = 2 power heuristic. Near a
VPL (|x - y| -> 0) p_eye grows as 1 / d^2, so the eye strategy takes over and the VPL
spike vanishes without a clamp. `glsl/include/mis.glsl` is the same for two strategies.

Multi-bounce eye paths (`--eye-bounces` K > 1) also sample paths x <- y_1 <- ... <- y_b
<- light with b >= 2 eye vertices (continued through the frame's kept bundles, each y_b
lit by the direct pass). The VPLs are only the light's first bounce, connected to x, so
they never sample those paths: their density there is 0 and the eye strategy's weight
is 1 (`path_strategy_pdfs`), and the weights of every path length still sum to one.
"""
from __future__ import annotations

import numpy as np

UNIFORM_SPHERE_PDF = 1.0 / (4.0 * np.pi)


def vpl_area_pdf(reflected_exitance_sum, total_weight) -> np.ndarray:
    """Area density of one VPL sample at y: (rgb sum of albedo x direct irradiance at y) / W."""
    return np.asarray(reflected_exitance_sum, np.float64) / float(total_weight)


def eye_area_pdf(direction_pdf, cos_y, distance) -> np.ndarray:
    """Area density at y of a direction sampled from x with solid-angle density
    `direction_pdf`: p_w |cos theta_y| / d^2 (infinite as d -> 0)."""
    d2 = np.asarray(distance, np.float64) ** 2
    with np.errstate(divide="ignore"):
        return np.asarray(direction_pdf, np.float64) * np.abs(cos_y) / d2


def mis_weights(counts, pdfs, beta: float = 2.0) -> np.ndarray:
    """Weights (..., S) of S strategies for samples at the same path: counts (S,) samples
    per strategy, pdfs (..., S) each strategy's density of that path (same measure).
    They sum to one wherever some strategy can sample the path; an infinite density takes
    all the weight (split evenly if several are infinite); all-zero densities give zeros."""
    q = np.asarray(counts, np.float64) * np.asarray(pdfs, np.float64)
    inf = np.isinf(q)
    any_inf = inf.any(axis=-1, keepdims=True)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        # scale by the largest term before the power: no overflow for huge densities
        top = np.where(any_inf, 1.0, q.max(axis=-1, keepdims=True))
        r = np.where(any_inf, inf.astype(np.float64), np.divide(q, top, out=np.zeros_like(q), where=top > 0))
        r = r ** beta
        total = r.sum(axis=-1, keepdims=True)
        return np.divide(r, total, out=np.zeros_like(r), where=total > 0)


def path_strategy_pdfs(eye_bounces, vpl_pdf, eye_pdf) -> np.ndarray:
    """(..., 2) densities [VPL, eye] of paths whose eye subpath has `eye_bounces` (...)
    vertices before the light: the VPL strategy's only for one bounce, 0 beyond."""
    one = np.asarray(eye_bounces) == 1
    return np.stack(np.broadcast_arrays(np.where(one, vpl_pdf, 0.0), np.asarray(eye_pdf, np.float64)), axis=-1)
