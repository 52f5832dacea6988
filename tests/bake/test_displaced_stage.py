"""A USD stage whose UsdPreviewSurface `displacement` reads a height texture: baked and
rendered through the tessellation stages; the same stage without it builds none."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.pipeline import BakeOptions, bake_stage, load_scene
from tests.bake.displaced_stage import displaced_stage
from tests.gpu.displaced_scenes import mesa_map

pytestmark = pytest.mark.gpu


def test_displacement_texture_is_read_with_scale_bias_and_st(tmp_path):
    h = np.linspace(0, 1, 16)[None, :].repeat(8, axis=0)
    scene = load_scene(displaced_stage(tmp_path, h, scale=0.2, bias=0.1), None)
    assert not any("displacement" in w for w in scene.warnings), scene.warnings
    disp = scene.displacement
    assert disp.displaced.all() and disp.scale == 1.0 and disp.tess_level is None
    np.testing.assert_allclose(disp.height_map, 0.2 * h + 0.1, atol=1e-3)  # half-float texels
    np.testing.assert_allclose(disp.normals, np.broadcast_to([0.0, 1.0, 0.0], disp.normals.shape), atol=1e-12)
    # st (s, t) -> sampler (s, 1 - t): the corner at z = +1 has t = 0, the image's bottom row
    corner = scene.triangles.reshape(-1, 3)
    uv = disp.uvs.reshape(-1, 2)
    np.testing.assert_allclose(uv[:, 0], (corner[:, 0] + 1) / 2, atol=1e-6)
    np.testing.assert_allclose(uv[:, 1], (corner[:, 2] + 1) / 2, atol=1e-6)


def test_stage_without_displacement_has_none(tmp_path):
    scene = load_scene(displaced_stage(tmp_path, np.zeros((4, 4)), 0.2, displaced=False), None)
    assert scene.displacement is None


def built_pipelines(monkeypatch):
    import rbvk.render.offline as offline

    names = []
    original = offline.GraphicsPipeline

    def record(*args, **kw):
        names.append(kw.get("name", args[5] if len(args) > 5 else ""))
        return original(*args, **kw)

    monkeypatch.setattr(offline, "GraphicsPipeline", record)
    return names


@pytest.mark.parametrize("displaced", [True, False])
def test_displaced_stage_bakes_and_renders_through_the_tessellation_stages(tmp_path, monkeypatch, device, commands,
                                                                           displaced):
    """A 0.3 m mesa under a sun straight above: flat parts (floor and mesa top) get the
    sun's 3 W m^-2, the render shows them at albedo / pi * 3; the render builds its
    tessellation pipeline only for the displaced stage."""
    from rbvk.render.offline import render_baked

    path = displaced_stage(tmp_path, mesa_map(8, 0.3, 0.7), 0.3, displaced=displaced)
    summary = bake_stage(path, BakeOptions(output=tmp_path / "out.baked.usda", directions=2, bounces=0,
                                           texel_size=0.1, target_error=0.02))
    names = built_pipelines(monkeypatch)
    image = render_baked(device, commands, summary.output, "/World/Camera", 48, 48)
    assert ("render/lightmap_tess" in names) == displaced and ("render/lightmap" in names) != displaced
    lit = 0.5 / np.pi * 3.0
    centre = image[20:28, 20:28, :3]  # the mesa's top (or the flat floor)
    np.testing.assert_allclose(centre, lit, rtol=0.03)
    # the mesa's walls (ramps of slope 1.2: E = 3 / sqrt(1 + 1.44)) appear between the
    # top edge's projection (x 0.375 m at 1.7 m: pixel 29.3) and the foot's (0.625 at
    # 2 m: pixel 31.5); the flat floor has none
    wall = image[23:25, 29:32, 0]
    if displaced:
        assert wall.min() < 0.8 * lit and wall.min() > 0.5 * lit, wall
    else:
        np.testing.assert_allclose(wall, lit, rtol=0.03)
