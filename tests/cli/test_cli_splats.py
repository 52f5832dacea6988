"""The point-splat options on the command line: `rbvk bundle --geometry points --view`
(the direct visualization of the splats), `rbvk render --bundle-geometry points`, and the
window's G key."""
from __future__ import annotations

import json

import numpy as np
import pytest

from tests.cli.test_cli import EXAMPLE, records, run  # noqa: F401  (fixtures)

pytestmark = pytest.mark.gpu


def _read(path):
    import OpenImageIO as oiio

    return oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT)


def test_bundle_view_of_triangles_and_of_splats(run, records, tmp_path):  # noqa: F811
    covered = {}
    for geometry in ("triangles", "points"):
        view, stats = tmp_path / f"{geometry}.exr", tmp_path / f"{geometry}.json"
        result = run("bundle", EXAMPLE, "-n", 1, "-r", 128, "--geometry", geometry, "--view", view, "-o", stats)
        assert result.exit_code == 0, result.stderr
        assert json.loads(stats.read_text())["bundle_geometry"] == geometry
        covered[geometry] = _read(view)[..., 3] > 0
    tri, pts = covered["triangles"], covered["points"]
    # the splats cover the box's silhouette up to its holes (rays through two walls' holes
    # meet nothing: ~exp(-3)^2) and their bleed past its outline
    assert abs(pts.sum() / tri.sum() - 1.0) < 0.05
    assert 0.0 < (tri & ~pts).sum() / tri.sum() < 0.05


def test_bundle_view_needs_an_image_suffix(run, tmp_path):  # noqa: F811
    result = run("bundle", EXAMPLE, "--view", tmp_path / "v.jpg")
    assert result.exit_code == 2 and "--view" in result.stderr


def test_render_with_point_splats(run, records, tmp_path):  # noqa: F811
    out = tmp_path / "f.exr"
    result = run("render", EXAMPLE, "--gi", "dynamic", "--width", 32, "--height", 24, "--eye-directions", 2,
                 "--eye-bundle-res", 64, "--bundle-geometry", "points", "--splat-points", 2000, "-o", out)
    assert result.exit_code == 0, result.stderr
    image = _read(out)
    assert np.isfinite(image).all() and image[..., :3].mean() > 0


def test_render_help_and_the_g_key(run):  # noqa: F811
    from rbvk.render.dynamic import RenderOptions
    from rbvk.render.window import WindowState, handle_key, title

    text = run("render", "--help").stdout
    assert "--bundle-geometry" in text and "--splat-points" in text and "G bidir's ray-bundles" in text
    options, state = RenderOptions(), WindowState(None, None)

    class View:
        camera_to_world = np.eye(4)

    handle_key("g", state, options, 2.0, View())
    assert options.bundle_geometry == "points" and "+points" in title(EXAMPLE, options, {}, state)
    handle_key("g", state, options, 2.0, View())
    assert options.bundle_geometry == "triangles"
