"""Light-map textures: gutter dilation and atomic EXR writing through OpenImageIO
(scanline EXRs, or with `--texture-format tx` tiled MIP-mapped ones made the way
`maketx` makes them), and the tone-mapped PNG preview of the lit map."""
from __future__ import annotations

import os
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
    exactly there too."""
    out = image.copy()
    known = covered.copy()
    for _ in range(min(EXTRAPOLATED_RINGS, texels) if extrapolate else 0):
        out, known = _extrapolated_ring(out, known, lowest)
        texels -= 1
    for _ in range(texels):
        acc = np.zeros_like(out)
        cnt = np.zeros(known.shape, np.int64)
        best_key = np.full(known.shape, np.inf)
        for dy, dx in STEPS:
            shifted_known = neighbour(known, dy, dx, False)
            shifted = neighbour(out, dy, dx)
            if darkest:
                key = np.where(shifted_known, shifted[..., :3].sum(axis=-1), np.inf)
                better = key < best_key
                acc[better], best_key[better] = shifted[better], key[better]
            else:
                acc += np.where(shifted_known[..., None], shifted, 0.0)
            cnt += shifted_known
        grow = ~known & (cnt > 0)
        if region is not None:
            grow &= region
        if not grow.any():
            break
        out[grow] = acc[grow] if darkest else acc[grow] / cnt[grow][:, None]
        known = known | grow
    return out


def with_gutter(image: np.ndarray, covered: np.ndarray, lowest: float | None = 0.0) -> np.ndarray:
    """A light map as the bake writes it: its gutter continued linearly from the charts'
    borders (`dilate`, extrapolate=True); `lowest` None for signed maps (SH)."""
    return dilate(image, covered, extrapolate=True, lowest=lowest)


def _extrapolated_ring(image: np.ndarray, known: np.ndarray, lowest: float | None) -> tuple[np.ndarray, np.ndarray]:
    """`dilate`'s linear first ring: (image, known) with the uncovered texels that have a
    border texel and the one inside it in some direction filled."""
    acc = np.zeros_like(image)
    cnt = np.zeros(known.shape, np.int64)
    for dy, dx in STEPS:
        both = neighbour(known, dy, dx, False) & neighbour(known, 2 * dy, 2 * dx, False) & ~known
        value = 2 * neighbour(image, dy, dx) - neighbour(image, 2 * dy, 2 * dx)
        acc += np.where(both[..., None], value, 0.0)
        cnt += both
    grow = cnt > 0
    out = image.copy()
    out[grow] = acc[grow] / cnt[grow][:, None]
    if lowest is not None:
        out[grow] = np.maximum(out[grow], lowest)
    return out, known | grow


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
