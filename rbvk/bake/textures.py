"""Light-map textures: gutter dilation and atomic EXR writing through OpenImageIO."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def dilate(image: np.ndarray, covered: np.ndarray, texels: int = 4, region: np.ndarray | None = None,
           darkest: bool = False) -> np.ndarray:
    """Fill `texels` rings of uncovered texels around charts with the mean of their
    covered (or already filled) 4-neighbours, so bilinear lookups near chart borders
    never blend in the black background. With `region`, only texels inside it grow;
    with `darkest`, each takes its darkest known neighbour (smallest sum of the first
    three channels) instead of the mean: the light-leak fill (rbvk.bake.texel_validity),
    which must never carry light across the geometry that made a texel invalid."""
    out = image.copy()
    known = covered.copy()
    for _ in range(texels):
        acc = np.zeros_like(out)
        cnt = np.zeros(known.shape, np.int64)
        best_key = np.full(known.shape, np.inf)
        for dy, dx in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            shifted_known = np.zeros_like(known)
            shifted = np.zeros_like(out)
            ys = slice(max(dy, 0), known.shape[0] + min(dy, 0))
            yd = slice(max(-dy, 0), known.shape[0] + min(-dy, 0))
            xs = slice(max(dx, 0), known.shape[1] + min(dx, 0))
            xd = slice(max(-dx, 0), known.shape[1] + min(-dx, 0))
            shifted_known[yd, xd] = known[ys, xs]
            shifted[yd, xd] = out[ys, xs]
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
    os.replace(tmp, path)


def read_exr(path: Path) -> np.ndarray:
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(str(path))
    if buf.has_error:
        raise OSError(f"cannot read {path}: {buf.geterror()}")
    return buf.get_pixels(oiio.FLOAT)
