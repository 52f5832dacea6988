"""File-level mutation classes of the fuzz corpus: corrupt and missing textures, UDIM
sets with holes, cyclic sublayers and references, asset paths and stage names that
point outside the input folder. Each edits the Mutant of tests/fuzz/mutations.py and
writes the files it needs beside the stage (or, for the escaping paths, into the
case's `outside` folder next to `input`, which the harness checks stays untouched).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from tests.fuzz.mutations import Mutant, register
from tests.materials.scenes import write_image

TEXTURE_SHADER = "/Looks_Quad/M/Tex"  # the textured source's UsdUVTexture


def _texture_file(m: Mutant, authored: str) -> None:
    from pxr import Sdf

    m.set(m.layer.GetPrimAtPath(TEXTURE_SHADER), "inputs:file", "Asset", Sdf.AssetPath(authored))


def _image(m: Mutant, path: Path, channels: int | None = None) -> Path:
    """A small valid image: 1 to 4 channels, 1x1 to 8x8, PNG or EXR by `path`."""
    c = channels or int(m.rng.integers(1, 5))
    h, w = (int(v) for v in m.rng.integers(1, 9, size=2))
    return write_image(path, m.rng.random((h, w, c)))


def _corrupt(m: Mutant, path: Path) -> str:
    """Damage a written file: cut short, emptied, overwritten with noise or its header
    scrambled; returns what was done."""
    data = path.read_bytes()
    how = m.pick(("truncated", "empty", "noise", "header"))
    if how == "truncated":
        data = data[: int(m.rng.integers(1, max(len(data) // 2, 2)))]
    elif how == "empty":
        data = b""
    elif how == "noise":
        data = m.rng.integers(0, 256, size=len(data), dtype=np.uint8).tobytes()
    else:
        head = bytearray(data)
        for i in m.rng.integers(4, min(len(head), 64), size=6):
            head[int(i)] = int(m.rng.integers(256))
        data = bytes(head)
    path.write_bytes(data)
    return how


def bad_texture(m: Mutant) -> None:
    """The texture missing, truncated, empty, noise, a scrambled header, a folder,
    the wrong channel count (1, 2 or 4 for an rgb read) or full of NaN and inf."""
    ext = m.pick((".png", ".exr"))
    name = f"bad{ext}"
    path = m.folder / name
    variant = m.pick(("missing", "corrupt", "corrupt", "folder", "channels", "nonfinite"))
    if variant == "corrupt":
        _image(m, path, 3)
        m.notes.append(f"{name} {_corrupt(m, path)}")
    elif variant == "folder":
        path.mkdir()
    elif variant == "channels":
        _image(m, path, m.pick((1, 2, 4)))
    elif variant == "nonfinite":
        pixels = m.rng.random((4, 4, 3))
        pixels[m.rng.random((4, 4)) < 0.5] = m.pick((np.nan, np.inf, -np.inf, 1e30))
        write_image(m.folder / "bad.exr", pixels)
        name = "bad.exr"
    m.notes.append(f"texture {name}: {variant}")
    _texture_file(m, f"./{name}")


def udim_holes(m: Mutant) -> None:
    """A UDIM texture whose st spans tiles that are missing, corrupt or of another
    channel count, or lies far outside the UDIM range."""
    from pxr import Gf, Vt

    tiles = {1001: True, 1002: True, 1011: True, 1012: True}
    variant = m.pick(("holes", "none", "corrupt", "channels", "far"))
    if variant == "holes":
        for t in m.some(tiles, at_least=1):
            tiles[t] = False
    for tile, present in tiles.items():
        if variant != "none" and present:
            _image(m, m.folder / f"tex.{tile}.png", 3)
    if variant in ("corrupt", "channels"):
        tile = m.pick(tiles)
        path = m.folder / f"tex.{tile}.png"
        if variant == "corrupt":
            m.notes.append(f"tile {tile} {_corrupt(m, path)}")
        else:
            _image(m, path, m.pick((1, 2, 4)))
    span = 5000.0 if variant == "far" else 2.0
    quad = m.layer.GetPrimAtPath("/Quad")
    st = [(0, 0), (span, 0), (span, span), (0, span)]
    m.set(quad, "primvars:st", "TexCoord2fArray", Vt.Vec2fArray([Gf.Vec2f(*p) for p in st]))
    quad.attributes["primvars:st"].SetInfo("interpolation", "vertex")
    m.notes.append(f"UDIM {variant}: tiles {[t for t, p in tiles.items() if p and variant != 'none']}")
    _texture_file(m, "./tex.<UDIM>.png")


def cyclic_layers(m: Mutant) -> None:
    """Sublayers and references that loop (the stage onto itself, or two files onto
    each other), payloads and references to files or prims that are not there."""
    from pxr import Sdf

    other = m.folder / "other.usda"
    variant = m.pick(("self_sublayer", "pair_sublayer", "self_reference", "pair_reference", "missing_payload",
                      "missing_prim", "missing_sublayer"))
    root = m.pick([p for p in m.prims() if p.nameParent is None or str(p.nameParent.path) == "/"])
    if variant == "self_sublayer":
        m.layer.subLayerPaths.append(f"./{m.stage.name}")
    elif variant == "pair_sublayer":
        m.layer.subLayerPaths.append("./other.usda")
        other.write_text(f'#usda 1.0\n(\n    subLayers = [@./{m.stage.name}@]\n)\n')
    elif variant == "self_reference":
        root.referenceList.Prepend(Sdf.Reference(f"./{m.stage.name}", root.path))
    elif variant == "pair_reference":
        root.referenceList.Prepend(Sdf.Reference("./other.usda", Sdf.Path("/Loop")))
        other.write_text(f'#usda 1.0\ndef Xform "Loop" (\n    prepend references = @./{m.stage.name}@<{root.path}>\n)\n{{\n}}\n')
    elif variant == "missing_payload":
        root.payloadList.Prepend(Sdf.Payload("./gone.usda", Sdf.Path("/X")))
    elif variant == "missing_prim":
        other.write_text('#usda 1.0\ndef Xform "Here"\n{\n}\n')
        root.referenceList.Prepend(Sdf.Reference("./other.usda", Sdf.Path("/NotHere")))
    else:
        m.layer.subLayerPaths.append("./gone.usda")
    m.notes.append(f"{variant} at {root.path}")


def escaping_paths(m: Mutant) -> None:
    """Asset paths that leave the input folder (`../`, absolute, devices) and stage
    file names that are hostile to whatever builds output names from them."""
    outside = m.folder.parent / "outside"
    outside.mkdir(exist_ok=True)
    variant = m.pick(("dotdot_texture", "absolute_texture", "device_texture", "deep_dotdot", "dotdot_sublayer",
                      "stage_name"))
    if variant == "dotdot_texture":
        _image(m, outside / "tex.png", 3)
        _texture_file(m, "../outside/tex.png")
    elif variant == "absolute_texture":
        _texture_file(m, str(_image(m, outside / "abs.exr", 3)))
    elif variant == "device_texture":
        _texture_file(m, m.pick(("/dev/zero", "/dev/null", "/proc/self/mem")))
    elif variant == "deep_dotdot":
        _texture_file(m, "../" * 40 + "etc/passwd")
    elif variant == "dotdot_sublayer":
        (outside / "extra.usda").write_text('#usda 1.0\ndef Xform "Extra"\n{\n}\n')
        m.layer.subLayerPaths.append("../outside/extra.usda")
    else:
        name = m.pick(("..usda", ".hidden.usda", "a b;$(touch x).usda", "-o.usda", "ünï côdé.usda", "..baked.usda"))
        new = m.stage.with_name(name)
        m.stage.rename(new)
        m.stage = new
        m.notes.append(f"stage named {name!r}")
        return
    m.notes.append(variant)


register({
    "bad_texture": (bad_texture, ("textured",), 16),
    "udim_holes": (udim_holes, ("textured",), 10),
    "cyclic_layers": (cyclic_layers, ("cornell_box", "floor", "textured"), 4),
    "escaping_paths": (escaping_paths, ("textured",), 12),
})
