"""usd_io.camera: a UsdGeom.Camera's projection against hand-computed clip coordinates."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")


def make_stage(tmp_path, mpu=1.0):
    from pxr import Gf, Usd, UsdGeom

    stage = Usd.Stage.CreateNew(str(tmp_path / "cam.usda"))
    UsdGeom.SetStageMetersPerUnit(stage, mpu)
    cam = UsdGeom.Camera.Define(stage, "/cam")
    cam.CreateFocalLengthAttr(50.0)
    cam.CreateHorizontalApertureAttr(36.0)
    cam.CreateVerticalApertureAttr(24.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(1.0, 100.0))
    cam.AddTranslateOp().Set(Gf.Vec3d(0, 0, 10))
    stage.Save()
    return stage


def ndc(view, p):
    c = view.world_to_clip @ np.array([*p, 1.0])
    return c[:3] / c[3]


def test_axis_edges_and_depth_range(tmp_path):
    from rbvk.usd_io.camera import load_camera

    stage = make_stage(tmp_path)
    view = load_camera(stage, "/cam", 360, 240)  # same aspect as the aperture
    np.testing.assert_allclose(ndc(view, [0, 0, 0])[:2], [0, 0], atol=1e-12)
    # a point at distance 10 on the horizontal aperture's edge: x = 10 * 18 / 50
    np.testing.assert_allclose(ndc(view, [10 * 18 / 50, 0, 0])[0], 1.0)
    # +Y is up in the camera but Vulkan's y points down
    assert ndc(view, [0, 1, 0])[1] < 0
    assert ndc(view, [0, 0, 9])[2] == pytest.approx(0.0, abs=1e-9)  # near = 1
    assert ndc(view, [0, 0, -90])[2] == pytest.approx(1.0)  # far = 100


def test_wider_image_expands_the_aperture(tmp_path):
    from rbvk.usd_io.camera import load_camera

    view = load_camera(make_stage(tmp_path), "/cam", 480, 240)  # 2:1 image, 3:2 aperture
    # vertical aperture kept (24), horizontal expanded to 48
    np.testing.assert_allclose(ndc(view, [10 * 24 / 50, 0, 0])[0], 1.0)
    np.testing.assert_allclose(ndc(view, [0, 10 * 12 / 50, 0])[1], -1.0)


def test_scene_units_scale_the_clipping_range(tmp_path):
    from rbvk.usd_io.camera import load_camera

    view = load_camera(make_stage(tmp_path, mpu=0.01), "/cam", 360, 240)
    # camera at 10 cm = 0.1 m; near 1 cm: a point 1 cm in front is at depth 0
    assert ndc(view, [0, 0, 0.09])[2] == pytest.approx(0.0, abs=1e-6)


def test_not_a_camera_is_a_scene_error(tmp_path):
    from rbvk.usd_io.camera import load_camera
    from rbvk.usd_io.common import SceneError

    with pytest.raises(SceneError, match="/nothing"):
        load_camera(make_stage(tmp_path), "/nothing", 10, 10)


@pytest.mark.parametrize("attr, value, expect", [
    ("verticalAperture", 0.0, "verticalAperture: 0: must be a finite number > 0"),
    ("focalLength", float("nan"), "focalLength: nan: must be a finite number > 0"),
    ("clippingRange", (10.0, 1.0), "clippingRange: (10, 1): must be finite with 0 < near < far"),
])
def test_degenerate_lens_is_an_error_naming_the_attribute(tmp_path, attr, value, expect):
    """Found by the fuzz corpus: a zero aperture raised ZeroDivisionError in the conform."""
    from pxr import Gf

    from rbvk.usd_io.camera import load_camera
    from rbvk.usd_io.common import SceneError

    stage = make_stage(tmp_path)
    a = stage.GetPrimAtPath("/cam").GetAttribute(attr)
    a.Set(Gf.Vec2f(*value) if isinstance(value, tuple) else value)
    with pytest.raises(SceneError) as info:
        load_camera(stage, "/cam", 64, 64)
    assert info.value.problems == [f"{stage.GetRootLayer().identifier}: /cam: {expect}"]
