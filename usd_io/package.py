"""`rbvk bake --package`: the bake as one self-contained `.usdz`.

`UsdUtils.CreateNewUsdzPackage` follows every dependency of the bake layer (the
sublayered input, its references and textures, the light maps) into the archive and
rewrites the paths that lead outside the layer's folder (the input becomes `0/NAME`),
so the file opens from any folder; the `lighting` variant set survives, where
flattening would have kept only the selected variant.
"""
from __future__ import annotations

import os
from pathlib import Path


def write_usdz(layer: Path, usdz: Path) -> None:
    """Package `layer` and everything it depends on as `usdz`: written to a temporary
    name, then renamed."""
    from pxr import Sdf, UsdUtils

    from rbvk.vk.errors import RbvkError

    usdz = Path(usdz)
    tmp = usdz.with_name(f".{usdz.stem}.tmp{os.getpid()}.usdz")
    try:
        if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer)), str(tmp)):
            raise RbvkError(f"cannot write {usdz}: UsdUtils.CreateNewUsdzPackage failed (see the USD messages above)")
        os.replace(tmp, usdz)
    finally:
        tmp.unlink(missing_ok=True)
