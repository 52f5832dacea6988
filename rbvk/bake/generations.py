"""Light maps double-buffered across bakes into one output, so that no moment of a bake's
last renames leaves an old layer naming new textures.

A bake writes its textures under the names of the generation its output's present layer
does not use (generation 0: `STEM.irradiance.exr`, generation 1: `STEM.g1.irradiance.exr`),
and the layer, renamed last, records its generation and files (`customLayerData`
`rbvk:bake` `textureGeneration`, `textures`). A kill between the renames therefore leaves
the old layer with every file it names as it was (rbvk.bake.staging); once the new layer
is in place, the files the old one named and the new one does not are removed. A first
bake into a folder writes generation 0, the names it has always had.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger("rbvk.bake")

INFIX = ("", ".g1")  # each generation's texture-name infix after the stem


@dataclass(frozen=True)
class Present:
    """What the output's present layer uses: its generation (0 where it says none or
    there is no layer) and the texture files it names, relative to its folder."""
    generation: int = 0
    files: tuple = field(default_factory=tuple)
    exists: bool = False

    @property
    def next(self) -> int:
        """The generation the new bake writes: 0 into an empty folder, else the other one."""
        return 1 - self.generation if self.exists else 0


def present_layer(output: Path) -> Present:
    """The output layer in place, read for its metadata alone (one that rbvk did not write,
    or cannot be read, counts as generation 0 naming nothing rbvk may remove)."""
    output = Path(output)
    if not output.is_file():
        return Present()
    try:
        from pxr import Sdf

        layer = Sdf.Layer.OpenAsAnonymous(str(output), True)
        info = dict(layer.customLayerData).get("rbvk:bake", {}) if layer is not None else {}
    except Exception as exc:  # noqa: BLE001 - a foreign or damaged file: keep clear of its names
        log.debug("%s: not read as a bake layer (%s)", output, exc)
        info = {}
    generation = info.get("textureGeneration", 0)
    files = info.get("textures", ())
    files = () if isinstance(files, (str, bytes)) or not hasattr(files, "__iter__") else tuple(str(f) for f in files)
    return Present(generation if generation in (0, 1) else 0, files, True)


def prefix(stem: str, generation: int) -> str:
    return stem + INFIX[generation]


def superseded(output: Path, present: Present, written: list[str]) -> list[Path]:
    """The files the old layer named that the new one does not: inside the output's
    `textures/` folder only (a layer's list is input too; a name that leaves the folder
    is never removed)."""
    folder = (Path(output).parent / "textures").resolve()
    keep = {(Path(output).parent / f).resolve() for f in written}
    out = []
    for name in present.files:
        path = (Path(output).parent / name).resolve()
        if path.parent == folder and path not in keep and path.is_file():
            out.append(path)
    return out
