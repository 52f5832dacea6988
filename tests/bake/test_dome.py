"""A textured (lat-long) DomeLight in the bake against the spec's radiance integrated over
the hemisphere (usd_io.light_field)."""
from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.gpu

STAGE = """#usda 1.0
(
    defaultPrim = "World"
    metersPerUnit = 1
    upAxis = "Y"
)

def Xform "World"
{
    def Mesh "floor"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(-1, 0, -1), (-1, 0, 1), (1, 0, 1), (1, 0, -1)]
        uniform token subdivisionScheme = "none"
    }
    def Mesh "wall"
    {
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
        point3f[] points = [(10, 1, 0.25), (10, 1, -0.25), (10, 1.5, -0.25), (10, 1.5, 0.25)]
        uniform token subdivisionScheme = "none"
    }
    def DomeLight "sky"
    {
        float inputs:intensity = 2
        asset inputs:texture:file = @./sky.exr@
        token inputs:texture:format = "latlong"
        float3 xformOp:rotateXYZ = (0, 30, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
}
"""


def test_textured_dome_irradiance_matches_the_integrated_texture(tmp_path, bake_device):
    from rbvk.bake.atlas import build_atlas, texel_points
    from rbvk.bake.pipeline import load_scene
    from rbvk.bake.loop import bake_of
    from rbvk.bake.textures import write_exr
    from rbvk.usd_io.light_field import irradiance
    from rbvk.usd_io.lights import load_lights

    # sky: brighter towards u = 0.25 (+X of the texture frame) and towards the zenith,
    # dark lower half; the wall facing +X sees the azimuth variation, the floor the
    # elevation one, so a wrong mapping or rotation would show on one of them
    h, w = 64, 128
    u = (np.arange(w) + 0.5) / w
    v = (np.arange(h) + 0.5) / h
    sky = (1.0 + 0.8 * np.cos(2 * np.pi * (u - 0.25)))[None, :] * (np.cos(np.pi * v) ** 2 * (v < 0.5))[:, None]
    write_exr(tmp_path / "sky.exr", np.repeat(sky[..., None], 3, axis=2), {})
    (tmp_path / "scene.usda").write_text(STAGE)
    scene = load_scene(tmp_path / "scene.usda", None)
    assert scene.dome_texture is not None
    light = load_lights(str(tmp_path / "scene.usda"))[0]
    atlas = build_atlas(scene.triangles, scene.groups, 0.25)
    device, commands = bake_device
    r = bake_of(device, commands, scene.triangles, scene.albedo, scene.emission, atlas, 2048, 1, 256, 0,
             scene.dome, dome_texture=scene.dome_texture, dome_world_to_texture=scene.dome_world_to_texture)
    pts = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)
    owner = scene.groups[np.maximum(atlas.texel_triangle, 0)]
    results = {}
    for group, normal in ((0, [0, 1, 0]), (1, [1, 0, 0])):
        sel = atlas.covered & (owner == group) & (atlas.texel_area > 0.99 * atlas.texel_area[owner == group].max())
        want = irradiance(light, pts[sel][0, 0, :3], normal)[0]
        results[group] = (r.irradiance[sel][:, 0].mean(), want)
        assert abs(results[group][0] / want - 1) < 0.02, results
    # the two receivers see different skies (so the comparison constrains the mapping)
    assert abs(results[0][1] / results[1][1] - 1) > 0.2, results
