"""What `rbvk bake` hands over besides the layer: --json, --package, --texture-format tx
and the lit map's PNG preview, on the one-quad stage of test_bake_cli."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from tests.bake.test_bake_cli import STAGE, run

pytestmark = pytest.mark.gpu


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    """One tiny bake with --package --texture-format tx --json into out/."""
    tmp = tmp_path_factory.mktemp("outputs")
    src = tmp / "scene.usda"
    src.write_text(STAGE)
    out = tmp / "out" / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.25", "--package",
                  "--texture-format", "tx", "--json"])
    assert result.exit_code == 0, result.output
    return out, result


def test_json_summary_is_one_object_on_stdout(baked):
    out, result = baked
    summary = json.loads(result.stdout)  # nothing else on stdout
    loop = {"iteration": ["rounds", "burn_in_rounds"], "jacobi": ["bounces"]}[summary["solver"]]
    assert all(isinstance(summary[key], int) for key in loop)
    assert 0 <= summary["estimated_error"] < 1 and summary["seconds"] > 0 and isinstance(summary["directions"], int)
    assert summary["peak_gpu_bytes"] > 0 and summary["texel_size_m"] == 0.25
    assert len(summary["atlas"]) == 2 and summary["texels"] > 0 and isinstance(summary["warnings"], list)
    names = {p.split("/")[-1] for p in summary["outputs"]}
    assert {"scene.baked.usda", "scene.baked.usdz", "scene.irradiance.exr", "scene.lit.exr",
            "scene.lit.preview.png"} <= names
    for path in summary["outputs"]:
        assert str(out.parent) in path  # everything inside the output folder


def test_package_opens_alone_from_another_folder(baked, tmp_path):
    from pxr import Ar, Usd, UsdGeom, UsdShade, UsdUtils

    out, result = baked
    assert "copying that folder alone" not in result.output  # the package is what to copy
    alone = tmp_path / "elsewhere" / "scene.baked.usdz"
    alone.parent.mkdir()
    shutil.copy(out.with_suffix(".usdz"), alone)
    stage = Usd.Stage.Open(str(alone))
    floor = stage.GetPrimAtPath("/World/floor")
    assert floor.IsA(UsdGeom.Mesh) and len(UsdGeom.Mesh(floor).GetPointsAttr().Get()) == 4
    material = UsdShade.MaterialBindingAPI(floor).ComputeBoundMaterial("full")[0]
    lit = stage.GetPrimAtPath(material.GetPath().AppendChild("lit")).GetAttribute("inputs:file").Get()
    assert lit.resolvedPath.startswith(str(alone) + "[")  # inside the package
    assert Ar.GetResolver().OpenAsset(Ar.ResolvedPath(lit.resolvedPath)).GetSize() > 0
    _, _, unresolved = UsdUtils.ComputeAllDependencies(str(alone))
    assert not unresolved
    assert stage.GetPrimAtPath("/World").GetVariantSets().GetVariantSelection("lighting") == "baked"


def test_tx_textures_are_tiled_and_mip_mapped(baked):
    import OpenImageIO as oiio

    out, _ = baked
    for name in ("scene.irradiance.exr", "scene.lit.exr"):
        image = oiio.ImageInput.open(str(out.parent / "textures" / name))
        assert image is not None, oiio.geterror()
        spec = image.spec()
        assert spec.tile_width == 64 and spec.tile_height == 64, name
        levels = [spec.width]
        while image.seek_subimage(0, len(levels)):
            levels.append(image.spec().width)
        image.close()
        assert len(levels) > 1 and levels[-1] == 1 and levels[1] == levels[0] // 2, (name, levels)


def test_lit_preview_png_is_srgb_8_bit_and_not_named_by_the_layer(baked):
    import OpenImageIO as oiio
    from pxr import UsdUtils

    out, _ = baked
    preview = out.parent / "textures" / "scene.lit.preview.png"
    buf = oiio.ImageBuf(str(preview))
    assert buf.spec().format == oiio.UINT8 and buf.spec().nchannels == 3
    pixels = buf.get_pixels(oiio.FLOAT)
    lit = oiio.ImageBuf(str(out.parent / "textures" / "scene.lit.exr")).get_pixels(oiio.FLOAT)
    assert pixels.shape[:2] == lit.shape[:2] and 0.05 < pixels.mean() and pixels.max() <= 1
    # brightest where the lit map is (under the light), as a monotone tone map keeps it
    y, x = np.unravel_index(np.argmax(lit[..., 0]), lit.shape[:2])
    assert pixels[y, x, 0] >= np.percentile(pixels[..., 0], 99)
    _, assets, _ = UsdUtils.ComputeAllDependencies(str(out))
    assert not any(a.endswith(".png") for a in assets)
