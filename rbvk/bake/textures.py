"""Light-map textures: gutter dilation and atomic EXR writing through OpenImageIO
(scanline EXRs, or with `--texture-format tx` tiled MIP-mapped ones made the way
`maketx` makes them), and the tone-mapped PNG preview of the lit map."""
from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from .staging import place


def neighbour(a: np.ndarray, dy: int, dx: int, fill=0) -> np.ndarray:
    """out[y, x] = a[y + dy, x + dx], `fill` where that falls outside the image."""
    out = np.full_like(a, fill)
    h, w = a.shape[:2]
    out[max(-dy, 0):h - max(dy, 0), max(-dx, 0):w - max(dx, 0)] = a[max(dy, 0):h + min(dy, 0), max(dx, 0):w + min(dx, 0)]
    return out


STEPS = ((1, 0), (-1, 0), (0, 1), (0, -1))
EXTRAPOLATED_RINGS = 2  # the edges' ring, then the corners' (a bilinear lookup inside a chart reaches no further)


def dilate(image: np.ndarray, covered: np.ndarray, texels: int = 4, region: np.ndarray | None = None,
           darkest: bool = False, extrapolate: bool = False, lowest: float | None = 0.0) -> np.ndarray:
    """Fill `texels` rings of uncovered texels around charts with the mean of their
    covered (or already filled) 4-neighbours, so bilinear lookups near chart borders
    never blend in the black background. With `region`, only texels inside it grow;
    with `darkest`, each takes its darkest known neighbour (smallest sum of the first
    three channels) instead of the mean: the light-leak fill (rbvk.bake.texel_validity),
    which must never carry light across the geometry that made a texel invalid.

    With `extrapolate`, the first rings continue each chart's border linearly instead,
    2 E[border] - E[inside] (the mean over the directions that have both, no lower than
    `lowest`): a lookup between the outer texel centre and the chart's edge then follows
    the light's slope instead of holding the border value, a first-order error over half
    a texel that a lightmap's gutter otherwise adds (rbvk.bake.resolution.border_error).
    The second ring fills the corners from the first, so a linear field is continued
    exactly there too.

    Each ring reads only its frontier (the unknown texels beside known ones), every
    texel of a ring from the values before it, so the cost goes with the texels filled,
    not with the atlas (a bake fills a few thousand of a few hundred thousand, many times)."""
    h, w = covered.shape
    out = image.reshape(h * w, -1).copy()
    known = covered.ravel().copy()
    allowed = None if region is None else region.ravel()
    around = _neighbours(h, w)
    growable = ~known if allowed is None else ~known & allowed
    frontier = np.flatnonzero(growable & _any_known(around, known))
    for ring in range(texels):
        if not len(frontier):
            break
        linear = extrapolate and ring < EXTRAPOLATED_RINGS
        nb = around[frontier]  # (m, 4), -1 beyond the image
        have = (nb >= 0) & known[np.maximum(nb, 0)]
        values = out[np.maximum(nb, 0)]  # (m, 4, C)
        if linear:  # the border texel and the one inside it, along the same step
            inner = np.take_along_axis(around[np.maximum(nb, 0)], np.arange(4)[None, :, None], axis=2)[..., 0]
            have &= (inner >= 0) & known[np.maximum(inner, 0)]
            values = 2 * values - out[np.maximum(inner, 0)]
        grow = have.any(axis=1)
        if not grow.any():
            if linear:
                continue  # the mean rings may still fill what no line continues
            break
        have, values, filled = have[grow], values[grow], frontier[grow]
        if darkest:
            key = np.where(have, values[..., :3].sum(axis=-1), np.inf)
            new = values[np.arange(len(filled)), np.argmin(key, axis=1)]
        else:
            new = np.where(have[..., None], values, 0.0).sum(axis=1) / have.sum(axis=1)[:, None]
            if linear and lowest is not None:
                new = np.maximum(new, lowest)
        out[filled] = new
        known[filled] = True
        nxt = around[filled].ravel()
        frontier = np.union1d(frontier[~grow], nxt[nxt >= 0])  # those left, and the new texels' neighbours
        frontier = frontier[growable[frontier] & ~known[frontier]]
    return out.reshape(image.shape)


@lru_cache(maxsize=8)
def _neighbours(h: int, w: int) -> np.ndarray:
    """(h * w, 4) the flat index of each texel's neighbour along STEPS, -1 beyond the image
    (read-only: shared by every dilation of an atlas of that size)."""
    ys, xs = np.divmod(np.arange(h * w), w)
    out = np.full((h * w, len(STEPS)), -1, np.int64)
    for k, (dy, dx) in enumerate(STEPS):
        y, x = ys + dy, xs + dx
        inside = (y >= 0) & (y < h) & (x >= 0) & (x < w)
        out[inside, k] = y[inside] * w + x[inside]
    out.setflags(write=False)
    return out


def _any_known(around: np.ndarray, known: np.ndarray) -> np.ndarray:
    return ((around >= 0) & known[np.maximum(around, 0)]).any(axis=1)


def with_gutter(image: np.ndarray, covered: np.ndarray, lowest: float | None = 0.0) -> np.ndarray:
    """A light map as the bake writes it: its gutter continued linearly from the charts'
    borders (`dilate`, extrapolate=True); `lowest` None for signed maps (SH)."""
    return dilate(image, covered, extrapolate=True, lowest=lowest)


def write_exr(path: Path, pixels: np.ndarray, attributes: dict[str, str]) -> None:
    """Half-float, zip-compressed EXR; written to a temporary file, then renamed, so a
    crash never leaves a partial texture."""
    import OpenImageIO as oiio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.ascontiguousarray(pixels, dtype=np.float32)
    height, width, channels = data.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.HALF)
    spec.attribute("compression", "zip")
    spec.attribute("oiio:ColorSpace", "lin_rec709_scene")
    for key, value in attributes.items():
        spec.attribute(key, str(value))
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.exr")
    out = oiio.ImageOutput.create(str(tmp))
    if out is None or not out.open(str(tmp), spec):
        raise OSError(f"cannot write {tmp}: {oiio.geterror()}")
    try:
        if not out.write_image(data):
            raise OSError(f"cannot write {tmp}: {out.geterror()}")
    finally:
        out.close()
    place(tmp, path)


TEXTURE_FORMATS = ("exr", "tx")
TX_TILE = 64  # maketx's default tile size


def write_texture(path: Path, pixels: np.ndarray, attributes: dict[str, str], fmt: str = "exr") -> None:
    """`write_exr`, or for `fmt` "tx" `write_mipmapped_exr`."""
    if fmt not in TEXTURE_FORMATS:
        raise ValueError(f"texture format {fmt!r}: expected one of {TEXTURE_FORMATS}")
    (write_exr if fmt == "exr" else write_mipmapped_exr)(path, pixels, attributes)


def write_mipmapped_exr(path: Path, pixels: np.ndarray, attributes: dict[str, str]) -> None:
    """A tiled, MIP-mapped half EXR through `ImageBufAlgo.make_texture` (what
    `maketx` writes for RenderMan, Arnold and Karma), atomically. It keeps the `.exr`
    name: Hydra and the USDZ rules pick readers by extension, and a `.tx` would be
    read by neither (shared/docs/usd-conventions.md section 4.3)."""
    import OpenImageIO as oiio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.ascontiguousarray(pixels, dtype=np.float32)
    height, width, channels = data.shape
    src = oiio.ImageBuf(oiio.ImageSpec(width, height, channels, oiio.FLOAT))
    src.set_pixels(oiio.ROI(), data)
    for key, value in {"oiio:ColorSpace": "lin_rec709_scene", **attributes}.items():
        src.specmod().attribute(key, str(value))
    config = oiio.ImageSpec()
    config.set_format(oiio.HALF)
    config.attribute("compression", "zip")
    config.attribute("tile_width", TX_TILE)
    config.attribute("tile_height", TX_TILE)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.exr")
    if not oiio.ImageBufAlgo.make_texture(oiio.MakeTxTexture, src, str(tmp), config):
        tmp.unlink(missing_ok=True)
        raise OSError(f"cannot write {path}: {oiio.geterror()}")
    place(tmp, path)


PREVIEW_MID_GREY = 0.18  # the preview's exposure puts the mean covered texel here


def write_preview_png(path: Path, lit: np.ndarray, covered: np.ndarray) -> None:
    """An sRGB PNG to look at a lit map: exposed so the covered texels' mean luminance
    is mid grey, then the ACES fit (highlights roll off rather than clip); uncovered
    texels black. Its exposure is arbitrary, so nothing should read it as data."""
    from ..render.offline import write_image

    rgb = np.where(covered[..., None], np.asarray(lit, np.float64)[..., :3], 0.0)
    luminance = rgb @ np.array([0.2126, 0.7152, 0.0722])
    mean = float(luminance[covered].mean()) if covered.any() else 0.0
    write_image(path, rgb * (PREVIEW_MID_GREY / mean if mean > 0 else 1.0), "aces")


def read_exr(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise OSError(f"cannot read {path}: {buf.geterror()}")
    return buf.get_pixels(oiio.FLOAT)
