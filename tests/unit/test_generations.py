"""rbvk.bake.generations: which texture names a bake writes beside a present layer, and
which old files it may remove (never one outside the output's textures folder)."""
from __future__ import annotations

from pxr import Sdf, Vt

from rbvk.bake.generations import Present, prefix, present_layer, superseded


def _layer(path, data):
    layer = Sdf.Layer.CreateAnonymous("t.usda")
    if data is not None:
        layer.customLayerData = {"rbvk:bake": data}
    layer.Export(str(path))


def test_a_first_bake_writes_generation_0_and_a_rebake_the_other(tmp_path):
    out = tmp_path / "box.baked.usda"
    assert present_layer(out) == Present() and Present().next == 0 and prefix("box", 0) == "box"
    _layer(out, {"textureGeneration": 0, "textures": Vt.StringArray(["textures/box.irradiance.exr"])})
    present = present_layer(out)
    assert present.generation == 0 and present.files == ("textures/box.irradiance.exr",) and present.next == 1
    assert prefix("box", present.next) == "box.g1"
    _layer(out, {"textureGeneration": 1, "textures": Vt.StringArray()})
    assert present_layer(out).next == 0


def test_a_layer_rbvk_did_not_write_names_nothing_to_remove(tmp_path):
    out = tmp_path / "box.baked.usda"
    _layer(out, None)
    assert present_layer(out) == Present(0, (), True)
    out.write_bytes(b"\x00garbage")
    assert present_layer(out) == Present(0, (), True)  # unreadable: still steer clear of generation 0


def test_only_the_old_layers_own_textures_are_superseded(tmp_path):
    out = tmp_path / "out" / "box.baked.usda"
    (tmp_path / "out" / "textures").mkdir(parents=True)
    for name in ("box.irradiance.exr", "box.lit.exr", "box.g1.irradiance.exr"):
        (tmp_path / "out" / "textures" / name).write_bytes(b"x")
    (tmp_path / "precious.exr").write_bytes(b"x")
    old = Present(0, ("textures/box.irradiance.exr", "textures/box.lit.exr", "../precious.exr",
                      "textures/../../precious.exr", "textures/missing.exr"), True)
    gone = superseded(out, old, ["textures/box.g1.irradiance.exr", "textures/box.lit.exr"])
    assert gone == [(tmp_path / "out" / "textures" / "box.irradiance.exr").resolve()]
