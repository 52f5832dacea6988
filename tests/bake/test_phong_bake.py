"""A mesh marked rbvk:tessellation = "phong" is baked and rendered as its Phong surface
(the loader and tessellation functions the dynamic renderer's G-buffer uses)."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.pipeline import BakeOptions, bake_stage, load_scene
from tests.render import scenes
from tests.render.tessellated_scenes import octahedron

pytestmark = pytest.mark.gpu


def test_phong_octahedron_bakes_the_curved_surface(tmp_path, device, commands):
    """Under a sun straight above (3 W m^-2), the flat octahedron's top faces receive
    3 / sqrt(3) everywhere; its Phong surface is level at the top vertex, so the baked and
    rendered radiance there is albedo / pi * 3 (within 5 %), and falls off towards the
    sides; the render draws the ball through its tessellation pipeline."""
    from rbvk.render.offline import render_baked

    path = scenes.write_stage(tmp_path / "ball.usda", scenes.material("Grey"), octahedron("phong"),
                              scenes.distant_light(3.0, (-90.0, 0.0, 0.0)), scenes.camera_down(3.5))
    scene = load_scene(path, None)
    assert scene.displacement is not None and scene.displacement.phong_alpha == 0.75
    summary = bake_stage(path, BakeOptions(output=tmp_path / "ball.baked.usda", directions=2, bounces=0,
                                           texel_size=0.05, target_error=0.02))
    image = render_baked(device, commands, summary.output, "/Camera", 64, 64)[..., 0]
    lit = 0.5 / np.pi * 3.0
    top = image[30:34, 30:34]  # the top vertex, straight below the camera
    np.testing.assert_allclose(top, lit, rtol=0.05)
    flat = lit / np.sqrt(3.0)
    ring = image[32, 33:49]  # from the top vertex towards the silhouette (pixel 51)
    assert np.all(np.diff(ring) < 1e-3 * lit) and ring.min() > 1.1 * flat, ring / lit
    assert image[32, 36] > 1.5 * flat  # a flat face would be lit at `flat` right next to the vertex
