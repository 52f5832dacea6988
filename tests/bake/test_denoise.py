"""`rbvk bake --denoise` (rbvk.bake.denoise): on a synthetic atlas against the known
field, charts kept apart, the CLI's record of it, and the message without pyoidn."""
from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from tests.bake.test_bake_cli import STAGE

H, W = 72, 136


def two_charts():
    """(covered, field): chart A (left, bright, varying) and chart B (right, dim, varying
    the other way) 3 gutter texels apart, each touching one side of the atlas."""
    covered = np.zeros((H, W), bool)
    covered[4:68, 0:64] = True
    covered[4:68, 67:136] = True
    y, x = np.mgrid[0:H, 0:W] / 64.0
    a = 10.0 * (1.0 + 0.5 * np.sin(3.0 * x + 2.0 * y))
    b = 1.0 + 0.3 * np.cos(2.0 * x - y)
    field = np.where((x < 65 / 64)[..., None], a[..., None], b[..., None]) * np.array([1.0, 0.8, 0.6])
    return covered, np.where(covered[..., None], field, 0.0)


def relative_rms(image, field, mask):
    return float(np.sqrt(np.mean(((image - field)[mask] / field[mask]) ** 2)))


def test_chart_labels_are_the_4_connected_charts_and_do_not_wrap_around():
    from rbvk.bake.denoise import chart_labels

    covered, _ = two_charts()
    covered[30, 64:67] = False  # already a gutter; an L-shaped chart below A too
    covered[70:72, 0:3] = True
    covered[71, 3:20] = True
    labels = chart_labels(covered)
    assert (labels[~covered] == -1).all()
    # A and B touch the left and right edges on the same rows: np.roll's wrap must not join them
    assert len(np.unique(labels[covered])) == 3
    assert labels[71, 19] == labels[70, 0] != labels[4, 0] != labels[4, 135]


def test_denoising_brings_a_noisy_atlas_closer_to_the_field_without_charts_leaking():
    pytest.importorskip("pyoidn")
    from rbvk.bake.denoise import denoise_map

    covered, field = two_charts()
    rng = np.random.default_rng(7)
    noisy = np.where(covered[..., None], field * (1.0 + 0.2 * rng.standard_normal(field.shape)), 0.0)
    denoised = denoise_map(noisy, covered)
    before, after = relative_rms(noisy, field, covered), relative_rms(denoised, field, covered)
    assert after < 0.4 * before, (before, after)
    assert (denoised[~covered] == noisy[~covered]).all(), "the gutter is left to textures.with_gutter"
    # chart B's result is the same whatever chart A holds: here 100 times brighter and flat
    b = covered.copy()
    b[:, :66] = False
    other = noisy.copy()
    other[:, :66] = np.where(covered[:, :66, None], 1000.0, 0.0)
    np.testing.assert_array_equal(denoise_map(other, covered)[b], denoised[b])


def test_denoise_result_denoises_irradiance_and_sh_l0_only_and_names_the_filter():
    pytest.importorskip("pyoidn")
    from rbvk.bake.denoise import denoise_result
    from rbvk.bake.solver import BakeResult

    covered, field = two_charts()
    rng = np.random.default_rng(3)
    noisy = np.where(covered[..., None], field * (1.0 + 0.2 * rng.standard_normal(field.shape)), 0.0)
    sh = np.stack([noisy / 2, noisy * 0.1 - 0.05, noisy * 0.2 - 0.1, -noisy * 0.1], axis=2)
    result = BakeResult(noisy, noisy, 0.2, 10, 64, 1.0, sh=sh)
    out = denoise_result(result, covered)
    assert out.denoised.startswith("OIDN RTLightmap") and result.denoised == ""
    assert relative_rms(out.irradiance, field, covered) < 0.4 * relative_rms(noisy, field, covered)
    assert relative_rms(out.sh[..., 0, :], field / 2, covered) < 0.4 * relative_rms(sh[..., 0, :], field / 2, covered)
    np.testing.assert_array_equal(out.sh[..., 1:, :], sh[..., 1:, :])
    assert out.error == result.error, "the estimate stays the bake's"


def run(args):
    from rbvk.cli.main import main

    return CliRunner().invoke(main, args, catch_exceptions=False)


def test_denoise_without_pyoidn_is_a_usage_error_naming_the_package(tmp_path, monkeypatch):
    from rbvk.bake.denoise import DenoiserMissing, load_denoiser

    monkeypatch.setitem(sys.modules, "pyoidn", None)  # `import pyoidn` raises ImportError
    with pytest.raises(DenoiserMissing, match="pyoidn"):
        load_denoiser()
    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    out = tmp_path / "scene.baked.usda"
    result = run(["bake", str(src), "-o", str(out), "--denoise"])
    assert result.exit_code == 2, result.output
    assert "--denoise needs the optional package pyoidn" in result.output
    assert "pip install 'rbvk[denoise]'" in result.output and "Traceback" not in result.output
    assert not out.exists()


@pytest.mark.gpu
def test_bake_with_denoise_records_it_in_the_summary_the_layer_and_the_maps(tmp_path):
    pytest.importorskip("pyoidn")
    from pxr import Sdf

    from rbvk.bake.textures import read_exr
    from rbvk.usd_io.light_field import rect_irradiance_exact
    from rbvk.usd_io.lights import load_lights

    import OpenImageIO as oiio

    src = tmp_path / "scene.usda"
    src.write_text(STAGE)
    out = tmp_path / "scene.baked.usda"
    base = ["bake", str(src), "--bounces", "0", "--texel-size", "0.2", "--sh", "1"]
    result = run(base + ["-o", str(out), "--denoise", "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)  # nothing else on stdout
    assert summary["denoised"] is True and summary["denoiser"].startswith("OIDN RTLightmap")
    custom = Sdf.Layer.FindOrOpen(str(out)).customLayerData["rbvk:bake"]
    assert custom["denoised"] == summary["denoiser"]
    exr = out.parent / "textures" / "scene.irradiance.exr"
    assert oiio.ImageInput.open(str(exr)).spec().get_string_attribute("rbvk:denoised") == summary["denoiser"]
    # still the light: the brightest texel, under the light, is the exact peak within 5 %
    irradiance = read_exr(exr)
    peak = float(rect_irradiance_exact(load_lights(str(src))[0], [0, 0, 0], [0, 1, 0])[0])
    assert abs(irradiance[..., 0][irradiance[..., 3] > 0.5].max() / peak - 1) < 0.05
    plain = run(base + ["-o", str(tmp_path / "plain.usda")])
    assert plain.exit_code == 0 and "before denoising" not in plain.output
    assert Sdf.Layer.FindOrOpen(str(tmp_path / "plain.usda")).customLayerData["rbvk:bake"]["denoised"] == "no"
    lines = run(base + ["-o", str(tmp_path / "lines.usda"), "--denoise"]).output
    assert "estimated error" in lines and "(before denoising with OIDN RTLightmap" in lines, lines
