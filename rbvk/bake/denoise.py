"""`rbvk bake --denoise`: Intel Open Image Denoise's RTLightmap filter, through the
optional `pyoidn` package (CPU), on each chart of a light map by itself.

Chart by chart, because the filter's receptive field spans many texels and atlas
neighbours are unrelated surfaces: denoising the atlas whole would carry one chart's
light into another's texels across the gutter between them. Each chart (a 4-connected
component of covered texels; xatlas leaves at least two gutter texels between charts)
is cut out with a margin, everything in the cut-out that is not the chart is filled by
continuing the chart outward with the bake's own gutter fill (rbvk.bake.textures.dilate),
the cut-out is denoised, and only the chart's texels are kept. The gutter of the written
maps is then made from the denoised texels, as for any bake (textures.with_gutter).

No auxiliary images: OIDN's RTLightmap filter takes the colour alone (pyoidn refuses an
albedo or normal for it), and the albedo multiplies irradiance only in the lit map,
which is made from the denoised irradiance. Of SH maps only L0 (non-negative, an
irradiance-like quantity) is denoised; the signed L1/L2 coefficients are left as baked
and the log says so.
"""
from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from ..vk.errors import RbvkError

log = logging.getLogger("rbvk.bake")

FILTER = "RTLightmap"
MARGIN = 16  # texels of continued chart the denoiser sees around each chart
INSTALL_HINT = "pip install 'rbvk[denoise]' (or pip install pyoidn)"


class DenoiserMissing(RbvkError):
    """--denoise without the optional pyoidn package."""


def load_denoiser():
    """The `pyoidn` module, or DenoiserMissing with how to install it."""
    try:
        import pyoidn
    except (ImportError, OSError) as exc:  # OSError: the package is there but its OIDN library does not load
        raise DenoiserMissing(f"--denoise needs the optional package pyoidn (Intel Open Image Denoise), which "
                              f"cannot be imported ({exc}): {INSTALL_HINT}") from None
    return pyoidn


def denoiser_name() -> str:
    """What denoised the maps, for the summary, the layer and the EXRs' metadata."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"OIDN {FILTER} (pyoidn {version('pyoidn')})"
    except PackageNotFoundError:
        return f"OIDN {FILTER} (pyoidn)"


def chart_labels(covered: np.ndarray) -> np.ndarray:
    """(H, W) int64: for each covered texel the flat index of the first texel of its
    4-connected component, -1 where uncovered. Minimum-label propagation with pointer
    jumping, so a long chart takes a few dozen sweeps, not one per texel of its length."""
    h, w = covered.shape
    big = h * w
    labels = np.where(covered, np.arange(big).reshape(h, w), big)
    while True:
        new = labels.copy()
        for axis in (0, 1):
            for shift in (1, -1):
                rolled = np.roll(labels, shift, axis=axis)
                edge = [slice(None)] * 2
                edge[axis] = 0 if shift == 1 else -1  # np.roll wraps: the wrapped row/column is no neighbour
                rolled[tuple(edge)] = big
                new = np.minimum(new, np.where(covered, rolled, big))
        flat = new.ravel()
        for _ in range(2):  # pointer jumping: a label's own label is in the same chart and no larger
            flat = np.where(flat < big, np.append(flat, big)[np.minimum(flat, big)], big)
        new = flat.reshape(h, w)
        if np.array_equal(new, labels):
            return np.where(covered, labels, -1)
        labels = new


def denoise_map(image: np.ndarray, covered: np.ndarray, labels: np.ndarray | None = None,
                filter_image=None) -> np.ndarray:
    """`image` (H, W, 3), non-negative, denoised chart by chart (module docstring);
    uncovered texels are returned as they were. `filter_image` (float32 (h, w, 3) in,
    same out) defaults to pyoidn's RTLightmap filter; tests pass their own."""
    from .textures import dilate

    if filter_image is None:
        pyoidn = load_denoiser()

        def filter_image(x):
            return pyoidn.denoise(x, filter_type=FILTER)

    labels = chart_labels(covered) if labels is None else labels
    out = np.array(image, dtype=np.float64, copy=True)
    h, w = covered.shape
    for label, (y0, y1, x0, x1) in _chart_boxes(labels, covered).items():
        y0, y1, x0, x1 = max(y0 - MARGIN, 0), min(y1 + MARGIN, h), max(x0 - MARGIN, 0), min(x1 + MARGIN, w)
        crop_own = labels[y0:y1, x0:x1] == label
        region = out[y0:y1, x0:x1]
        # the chart's own exposure (irradiance in W m^-2 may be far from 1): nothing of
        # another chart, not even its brightness, reaches this one's filtering
        scale = float(np.mean(region[crop_own]))
        if not scale > 0:
            continue
        crop = dilate(np.where(crop_own[..., None], region / scale, 0.0), crop_own, texels=max(crop_own.shape))
        result = np.asarray(filter_image(np.ascontiguousarray(crop, dtype=np.float32)), np.float64)
        region[crop_own] = np.maximum(result[crop_own], 0.0) * scale
    return out


def _chart_boxes(labels: np.ndarray, covered: np.ndarray) -> dict[int, tuple[int, int, int, int]]:
    """{label: (first row, last row + 1, first column, last column + 1)} of every chart,
    in one pass over the atlas (not one per chart: a large atlas holds thousands)."""
    ys, xs = np.nonzero(covered)
    if not len(ys):
        return {}
    keys, inverse = np.unique(labels[ys, xs], return_inverse=True)
    boxes = np.empty((len(keys), 4), np.int64)
    boxes[:, 0], boxes[:, 2] = ys.max() + 1, xs.max() + 1
    boxes[:, 1], boxes[:, 3] = -1, -1
    np.minimum.at(boxes[:, 0], inverse, ys)
    np.maximum.at(boxes[:, 1], inverse, ys + 1)
    np.minimum.at(boxes[:, 2], inverse, xs)
    np.maximum.at(boxes[:, 3], inverse, xs + 1)
    return {int(k): tuple(int(v) for v in b) for k, b in zip(keys, boxes)}


def denoise_result(result, covered: np.ndarray):
    """The BakeResult with its irradiance (and SH L0) denoised and `denoised` naming the
    filter; the error estimate is left as the bake's, before denoising (the caller logs
    so). `radiance`, the exchange's state, which no output reads, is left as baked."""
    labels = chart_labels(covered)
    irradiance = denoise_map(result.irradiance, covered, labels)
    sh = result.sh
    if sh is not None:
        sh = sh.copy()
        sh[..., 0, :] = denoise_map(sh[..., 0, :], covered, labels)
        if sh.shape[2] > 1:
            log.info("denoise: SH L0 denoised; the L1%s coefficients are not (signed, left as baked)",
                     "/L2" if sh.shape[2] > 4 else "")
    return replace(result, irradiance=irradiance.astype(result.irradiance.dtype), sh=sh, denoised=denoiser_name())
