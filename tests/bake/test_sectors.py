"""Vast scenes baked in sectors (rbvk.bake.sectors) against the same scene in one piece."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.gpu


def corridor_stage(path, albedo=0.5, segments=4):
    """A corridor of `segments` 2 m segments (default 8 m: x 0..8, 2 m square section) of 2 m segments, every floor,
    ceiling and wall segment its own inward-facing mesh, lit only by a RectLight at the
    x = 0 end: the far end receives light only by interreflection along the corridor, so
    it depends on the far field of the other sectors. /Camera looks down the corridor
    from the far end."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade

    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, "Y")
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    world = UsdGeom.Xform.Define(stage, "/World")
    stage.SetDefaultPrim(world.GetPrim())
    mat = UsdShade.Material.Define(stage, "/World/Looks/White")
    surf = UsdShade.Shader.Define(stage, "/World/Looks/White/Surface")
    surf.CreateIdAttr("UsdPreviewSurface")
    surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).Set((albedo,) * 3)
    mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")

    def quad(name, corner, a, b):  # counter-clockwise seen from the side a x b points to
        c = np.asarray(corner, float)
        mesh = UsdGeom.Mesh.Define(stage, f"/World/{name}")
        mesh.CreatePointsAttr([Gf.Vec3f(*p) for p in (c, c + a, c + a + b, c + b)])
        mesh.CreateFaceVertexCountsAttr([4])
        mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3])
        mesh.CreateSubdivisionSchemeAttr("none")
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(mat)

    x, y, z = np.eye(3) * 2
    for i in range(segments):
        o = np.array([2.0 * i, 0, 0])
        quad(f"floor{i}", o, z, x)            # normal +y
        quad(f"ceiling{i}", o + y, x, z)      # normal -y
        quad(f"wall_near{i}", o, x, y)        # z = 0, normal +z
        quad(f"wall_far{i}", o + z, y, x)     # z = 2, normal -z
    quad("end0", [0, 0, 0], y, z)             # x = 0, normal +x
    end = 2.0 * segments
    quad("end", [end, 0, 0], z, y)            # x = end, normal -x
    light = UsdLux.RectLight.Define(stage, "/World/light")
    light.CreateIntensityAttr(30.0)
    light.CreateWidthAttr(1.0)
    light.CreateHeightAttr(1.0)
    lx = UsdGeom.Xformable(light)
    lx.AddTranslateOp().Set(Gf.Vec3d(1.0, 1.95, 1.0))
    lx.AddRotateXYZOp().Set(Gf.Vec3f(-90, 0, 0))  # emits down (-y)
    cam = UsdGeom.Camera.Define(stage, "/Camera")
    cam.CreateFocalLengthAttr(10.0)
    cam.CreateHorizontalApertureAttr(20.0)
    cam.CreateVerticalApertureAttr(20.0)
    cam.CreateClippingRangeAttr(Gf.Vec2f(0.01, 100))
    cx = UsdGeom.Xformable(cam)
    cx.AddTranslateOp().Set(Gf.Vec3d(end - 0.1, 1.0, 1.0))
    cx.AddRotateXYZOp().Set(Gf.Vec3f(0, 90, 0))  # looks down -x
    stage.GetRootLayer().Save()


def test_sector_bake_matches_the_bake_in_one_piece(bake_device, tmp_path):
    from pxr import Sdf

    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.render.offline import render_baked

    device, commands = bake_device
    src = tmp_path / "corridor.usda"
    corridor_stage(src)
    # Bounces until converged: a sector's far field carries every bounce of the coarse
    # solution, so only converged bakes are comparable.
    kw = dict(texel_size=0.15, target_error=0.03, bounces=None, seed=3)
    whole = bake_stage(src, BakeOptions(output=tmp_path / "whole" / "corridor.baked.usda", **kw))
    split = bake_stage(src, BakeOptions(output=tmp_path / "split" / "corridor.baked.usda", max_texels=3000, **kw))
    assert whole.sectors == 1 and split.sectors >= 3
    layer = Sdf.Layer.FindOrOpen(str(split.output))
    assert layer.customLayerData["rbvk:bake"]["sectors"] == split.sectors
    assert len({t.name.split(".")[1] for t in split.textures}) == split.sectors  # a texture set per sector

    images = [render_baked(device, commands, s.output, "/Camera", 96, 96)[..., :3] for s in (whole, split)]
    covered = images[0].sum(axis=2) > 0
    assert covered.mean() > 0.9
    a, b = images[0][covered], images[1][covered]
    rel = np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(a ** 2))
    print("relative RMS difference", rel, "far end", images[1][40:56, 40:56].mean() / images[0][40:56, 40:56].mean(),
          "times", whole.seconds, split.seconds)
    # both bakes carry ~3 % noise each (measured: two whole bakes with different seeds
    # differ by about as much as the split and the whole bake)
    assert rel < 0.06, rel
    # the far end of the corridor is lit only through the other sectors' far field
    far_end = images[1][40:56, 40:56].mean()
    assert far_end > 0.2 * images[0][40:56, 40:56].mean() and abs(far_end / images[0][40:56, 40:56].mean() - 1) < 0.1
