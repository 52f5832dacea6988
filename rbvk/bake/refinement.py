"""Light-map resolution where the light needs it: finer texels on the meshes whose
direct light varies within a few texels (the wall beside a small bright light, the
floor under a lamp), the default elsewhere.

Unity and Bakery leave a mesh's texel density to the artist ("scale in lightmap"); here
the bake measures it. After the direct light on the default atlas, each mesh's share of
the resolution error (rbvk.bake.resolution: the bilinear lookup's error from the second
differences of the irradiance) is known. Texels s times finer on mesh g divide its
squared error S_g by s^4 (the error goes as h^2) and multiply its texels N_g by s^2, so
the fewest texels that bring the sum below the goal G take

    s_g = (lambda S_g / N_g)^(1/6),   clipped to [1, MAX_SCALE],

lambda the smallest for which sum_g S_g / s_g^4 <= G (bisection), within a texel budget.
Where the lookup probes (rbvk.bake.lookup_probes) measured more than the curvature sees,
the excess X_g (light varying within a texel: its squared error lies on a strip a texel
wide, so it goes as h) joins the sum as X_g / s_g, and each s_g is the root of
N_g s = lambda (2 S_g / s^5 + X_g / (2 s^2)) instead.
S_g is the curvature part only; the chart-border part (the curvature a linearly
continued gutter misses over half a texel) is reported, divided by s^5, but does not
decide.
The bake then starts again on an atlas with those densities (rbvk.bake.atlas:
group_scale); the default atlas's direct light was the measurement.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .patches import Patches
from .resolution import border_error, curvature_error
from .solver import mean_outgoing, reflecting

MAX_SCALE = 4.0  # at most 4x finer texels along a side (16x the texels) on any mesh


@dataclass
class Refinement:
    """What the bake needs to propose finer texels: each texel's patch of a mesh (H, W)
    (-1 for none; rbvk.bake.patches), the resolution error to reach and the most texels
    the new atlas may have. The scales it yields are per patch ("group" below); without
    `patches` a patch is a mesh."""
    texel_group: np.ndarray
    goal: float
    budget: int
    # meshes (G,) bool -> the finest texel scale that bundles aimed at them resolve at the
    # bake's cost a direction (None: no limit); the gathered light's refinement keeps to it
    focus_limit: Callable[[np.ndarray], float] | None = None
    # scales rounded to this many steps an octave (None: as solved), of the patches of
    # meshes cut into several (rbvk.bake.patches): those that round alike share their charts
    steps_per_octave: int | None = None
    patches: Patches | None = None


@dataclass
class MeshErrors:
    """Each mesh's share of the lookup error of one light (rbvk.bake.resolution), as
    squared-error sums over its texels: `curvature` (G,) (goes as h^4), `border` (G,)
    (chart borders, h^5), its texels `texels` (G,), and `scale` turning a sum into a
    squared relative error of the whole image (3 sum(w) mean^2)."""
    curvature: np.ndarray
    border: np.ndarray
    texels: np.ndarray
    scale: float
    # (G,) what the lookup probes measured beyond the curvature (rbvk.bake.lookup_probes):
    # light varying within a texel, a shadow edge or a contact, whose squared error lies on
    # a strip a texel wide and so goes as h
    excess: np.ndarray | None = None

    def predicted(self, scales: np.ndarray, meshes: np.ndarray | None = None) -> float:
        """The relative lookup error with texels `scales` (G,) times finer on each mesh,
        over the meshes where `meshes` (G,) bool holds (default all)."""
        if self.scale <= 0:
            return 0.0
        on = np.ones(len(scales), bool) if meshes is None else meshes
        excess = 0.0 if self.excess is None else self.excess / scales
        square = (self.curvature / scales ** 4 + self.border / scales ** 5 + excess)[on].sum()
        return float(np.sqrt(square / self.scale))


def mesh_errors(irradiance: np.ndarray, variance: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
                weight: np.ndarray, known: np.ndarray, groups: np.ndarray,
                total: np.ndarray | None = None, probed: np.ndarray | None = None) -> MeshErrors:
    """MeshErrors of the light `irradiance` (H, W, 3) with texel meshes `groups` (H, W)
    (-1 for none); of one part of the light when `total` (the whole) gives the scale
    (rbvk.bake.resolution.resolution_error's convention). `probed` (H*W,): the lookup
    probes' squared errors by texel (rbvk.bake.solver.SubTexel.texel_sums); a mesh's
    excess is what they sum to beyond its curvature sum."""
    n_groups = int(groups.max()) + 1 if groups.size and groups.max() >= 0 else 0
    whole = irradiance if total is None else total
    albedo = reflecting(albedo, whole, known)
    shade = (albedo / np.pi) ** 2
    border = (border_error(irradiance, variance, known) * shade).sum(axis=-1)
    square = (curvature_error(irradiance, variance, known) * shade).sum(axis=-1)
    w = np.where(known, weight, 0.0)
    on = groups >= 0
    mean = mean_outgoing(whole, albedo, emission, weight, known)
    curvature = np.maximum(np.bincount(groups[on], (w * square)[on], n_groups), 0.0)
    excess = None
    if probed is not None:
        excess = np.maximum(np.bincount(groups[on], probed.reshape(groups.shape)[on], n_groups) - curvature, 0.0)
    return MeshErrors(curvature, np.maximum(np.bincount(groups[on], (w * border)[on], n_groups), 0.0),
                      np.bincount(groups[on], minlength=n_groups).astype(float),
                      3 * w.sum() * mean ** 2 if mean > 0 and w.sum() > 0 else 0.0, excess)


def group_scales(irradiance: np.ndarray, variance: np.ndarray, albedo: np.ndarray, emission: np.ndarray,
                 weight: np.ndarray, known: np.ndarray, refinement: Refinement,
                 total: np.ndarray | None = None, probed: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(scales (G,) >= 1 per mesh, the resolution error predicted with them) of the light
    `irradiance`; of one part of it when `total` (the whole) gives the scale; `probed`
    as mesh_errors takes it."""
    return scales_meeting(mesh_errors(irradiance, variance, albedo, emission, weight, known, refinement.texel_group,
                                      total, probed), refinement)


def scales_meeting(errors: MeshErrors, refinement: Refinement) -> tuple[np.ndarray, float]:
    """(scales (G,), predicted error): the fewest texels whose curvature error and excess
    meet `refinement.goal` within its budget (see the module)."""
    error_sum, texels = errors.curvature, errors.texels
    excess = np.zeros_like(error_sum) if errors.excess is None else errors.excess
    n_groups = len(texels)
    scales = np.ones(n_groups)
    if not n_groups or errors.scale <= 0:
        return scales, 0.0
    goal_sum = refinement.goal ** 2 * errors.scale
    has_error = (error_sum + excess > 0) & (texels > 0)

    def scales_for(lam: float) -> np.ndarray:
        # the texels' cost N s^2 against lam times the error C / s^4 + X / s: stationary
        # where N s = lam (2 C / s^5 + X / (2 s^2)), one root, found by bisection (in log s)
        lo, hi = np.zeros(n_groups), np.full(n_groups, np.log(MAX_SCALE))
        for _ in range(50):
            mid = 0.5 * (lo + hi)
            s = np.exp(mid)
            above = texels * s >= lam * (2 * error_sum / s ** 5 + excess / (2 * s ** 2))
            lo, hi = np.where(above, lo, mid), np.where(above, mid, hi)
        return np.where(has_error, np.exp(hi), 1.0)

    def error(s: np.ndarray) -> float:
        return float((error_sum / s ** 4 + excess / s).sum())

    def cost(s: np.ndarray) -> float:
        return float((texels * s ** 2).sum())

    # Only the curvature part and the probes' excess decide: finer texels shrink them as
    # h^4 and h, as modelled; the border part (the curvature a linearly continued gutter
    # misses, on a strip of texels whose area goes as h: h^5) is predicted but does not decide.
    if error(scales) <= goal_sum:
        return scales, errors.predicted(scales)
    need = 2 * error_sum / MAX_SCALE ** 5 + excess / (2 * MAX_SCALE ** 2)
    top = float((texels * MAX_SCALE / np.maximum(need, 1e-300))[has_error].max()) * 1.01  # all at MAX_SCALE

    def smallest(ok) -> float:
        """The smallest lambda in (0, top] where ok(scales) holds (ok monotone in lambda)."""
        lo, hi = 0.0, top
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if ok(scales_for(mid)) else (mid, hi)
        return hi

    lam = smallest(lambda s: error(s) <= goal_sum)  # the goal, or all at MAX_SCALE
    if cost(scales_for(lam)) > refinement.budget:  # the budget binds: the finest that fits
        lam = smallest(lambda s: cost(s) > refinement.budget) * (1 - 1e-9)
    scales = scales_for(lam)
    if refinement.steps_per_octave and refinement.patches is not None:
        shared = refinement.patches.split()
        scales = rounded_scales(scales, refinement.steps_per_octave, lambda s: cost(s) <= refinement.budget, shared)
    return scales, errors.predicted(scales)


def rounded_scales(scales: np.ndarray, steps: int, fits: Callable[[np.ndarray], bool],
                   where: np.ndarray) -> np.ndarray:
    """`scales` rounded where `where` (G,) holds to the nearest of 2^(k / steps) (at least
    1), or down to one where the nearest would not fit the budget (`fits`)."""
    exponent = np.log2(np.maximum(scales, 1.0)) * steps
    nearest = np.where(where, 2.0 ** (np.round(exponent) / steps), scales)
    return nearest if fits(nearest) else np.where(where, 2.0 ** (np.floor(exponent + 1e-9) / steps), scales)


# The gathered light is baked again (the exchange on finer texels, bundles focused on
# those meshes: rbvk.bake.pipeline) only on meshes where it asks for at least this many
# times finer texels, a 16x smaller lookup error; below, carrying the default texels'
# gathered light over costs less than the exchange's second run would.
GATHERED_SCALE_MIN = 2.0


def gathered_scales(gathered: np.ndarray, variance: np.ndarray, total: np.ndarray, albedo: np.ndarray,
                    emission: np.ndarray, weight: np.ndarray, known: np.ndarray,
                    refinement: Refinement) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The gathered (indirect) light's own refinement, after the exchange: (again (G,)
    bool, the meshes whose gathered light is baked again; scales (G,) their texel
    scales; the gathered light's lookup error over the other meshes, which keep the
    default texels' gathered light; its lookup error over all at the default texels).
    `total` the whole irradiance (the scale)."""
    errors = mesh_errors(gathered, variance, albedo, emission, weight, known, refinement.texel_group, total)
    scales, _ = scales_meeting(errors, refinement)
    again = scales >= GATHERED_SCALE_MIN
    if again.any() and refinement.focus_limit is not None:
        # Each finer texel must still receive a bundle pixel or so a direction, or its gathered
        # light is noisier than the default texels' was: a mesh as large as the scene cannot
        # be refined this way at the default bundles' cost, a small one can (the bundles aimed
        # at it are denser).
        scales = np.where(again, np.minimum(scales, refinement.focus_limit(again)), scales)
        again &= scales >= GATHERED_SCALE_MIN
    default = np.ones_like(scales)
    return again, scales, errors.predicted(default, ~again), errors.predicted(default)


def resample(image: np.ndarray, source, target) -> np.ndarray:
    """(H1, W1, C) `image` (H0, W0, C) of atlas `source` looked up at the texel centres of
    atlas `target` (same triangles): each target texel's point on its triangle, at the
    same barycentrics in the source's chart, bilinear over the source's covered texels
    (weights renormalised, so a chart's border does not blend in the gutter)."""
    from .atlas import barycentrics

    out = np.zeros((target.height, target.width) + image.shape[2:])
    ys, xs = np.nonzero(target.covered)
    tri = target.texel_triangle[ys, xs]
    uv = np.stack([(xs + 0.5) / target.width, (ys + 0.5) / target.height], axis=1)
    b = barycentrics(target.uvs[tri], uv)
    at = np.einsum("ni,nij->nj", b, source.uvs[tri]) * [source.width, source.height] - 0.5
    x0, y0 = np.floor(at[:, 0]).astype(np.int64), np.floor(at[:, 1]).astype(np.int64)
    fx, fy = at[:, 0] - x0, at[:, 1] - y0
    total = np.zeros((len(tri),) + image.shape[2:])
    weight = np.zeros(len(tri))
    for dx, dy, w in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        x = np.clip(x0 + dx, 0, source.width - 1)
        y = np.clip(y0 + dy, 0, source.height - 1)
        w = w * source.covered[y, x]
        total += w[:, None] * image[y, x]
        weight += w
    # no covered source texel among the four (a sliver): the nearest texel of the point
    nx = np.clip(np.rint(at[:, 0]).astype(np.int64), 0, source.width - 1)
    ny = np.clip(np.rint(at[:, 1]).astype(np.int64), 0, source.height - 1)
    out[ys, xs] = np.where(weight[:, None] > 0, total / np.maximum(weight, 1e-30)[:, None], image[ny, nx])
    return out


def compose(coarse, coarse_atlas, direct, fine_atlas, albedo: np.ndarray, direct_share=None):
    """The bake on `fine_atlas`: its direct light `direct` (a bounces=0 BakeResult there)
    plus the gathered light of `coarse` (on `coarse_atlas`) resampled onto it; `albedo`
    (H1, W1, 3) the fine texels'. The estimate: the coarse exchange's own part (noise
    and burn-in bias, and the gathered light's resolution on the coarse texels it keeps)
    and the fine direct light's (its noise and resolution). `direct` estimates its terms
    over its own mean; `direct_share(irradiance)` (the direct light's mean over that of the
    composed `irradiance`, weighed as the estimate weighs them) takes them to the whole
    light's. None: 1, the terms as `direct` has them."""
    indirect = resample(coarse.gathered, coarse_atlas, fine_atlas)
    irradiance = np.where(fine_atlas.covered[..., None], direct.irradiance + indirect, 0.0)
    radiance = direct.radiance + albedo / np.pi * indirect
    d = coarse.details or {}
    exchange = math.hypot(math.sqrt(max(d.get("noise", 0.0) ** 2 - d.get("direct_noise", 0.0) ** 2, 0.0)),
                          d.get("bias", 0.0))
    gpu = summed_gpu_ms(coarse, direct)
    share = 1.0 if direct_share is None else direct_share(irradiance)
    direct_noise = direct.details.get("direct_noise", 0.0) * share
    resolution = math.hypot(direct.details.get("resolution", 0.0) * share, d.get("gathered_resolution", 0.0))
    details = {**d, "refined": coarse.refine, "direct_noise": direct_noise, "resolution": resolution,
               "direct_share": share}
    error = math.hypot(exchange, direct_noise, resolution)
    return dataclasses.replace(coarse, irradiance=irradiance, radiance=radiance, error=error,
                               seconds=coarse.seconds + direct.seconds, gpu_ms=gpu, light_errors=direct.light_errors,
                               details=details, refine=None, gathered=None)


def summed_gpu_ms(*results) -> dict[str, float]:
    """The GPU milliseconds of several BakeResults' passes, added pass by pass."""
    out: dict[str, float] = {}
    for r in results:
        for k, v in r.gpu_ms.items():
            out[k] = out.get(k, 0.0) + v
    return out
