"""The GI stage's plumbing (rbvk/render/gi_stage.py): with --estimator vpl or bidir the
frame's radiance is the direct-only frame's plus the GI passes' indirect radiance image,
pixel for pixel, and it lights what direct light cannot (the Cornell box's ceiling). The GI
passes themselves are tested in tests/gi/. Skipped where they are not in the build."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gpu
CORNELL = Path(__file__).resolve().parents[2] / "examples" / "cornell_box.usda"


@pytest.mark.parametrize("estimator", ["vpl", "bidir"])
def test_gi_frame_is_direct_plus_indirect(device, commands, estimator):
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene
    from rbvk.render.gi_stage import gi_available
    from rbvk.render.light_samples import light_samples

    if not gi_available():
        pytest.skip("the GI passes (rbvk.render.gi.indirect) are not in this build")
    opts = RenderOptions(48, 36, estimator="direct", eye_bundle_res=128, temporal=False)
    scene = load_dynamic_scene(CORNELL)
    renderer = DynamicRenderer(device, commands, scene, opts)
    try:
        view = frame_view(scene, opts, None, set())
        lights = light_samples(scene.lights, scene.centre, scene.radius, opts.light_samples)
        renderer.render(view, lights)
        direct = renderer.read_radiance()
        renderer.set_estimator(estimator)
        ms = renderer.render(view, lights)
        both = renderer.read_radiance()
        indirect = renderer.gi.image.read(commands)
        position = renderer.gbuffer.position.read(commands)
    finally:
        renderer.destroy()
    hit = position[..., 3] > 0
    np.testing.assert_allclose(both[hit][:, :3], direct[hit][:, :3] + view.exposure * indirect[hit][:, :3],
                               rtol=1e-5, atol=1e-6)
    assert np.all(indirect[hit][:, :3] >= 0) and indirect[hit][:, :3].max() > 0
    ceiling = hit & (position[..., 1] + scene.centre[1] > 1.99)
    assert ceiling.any() and np.all(direct[ceiling][:, :3] == 0) and both[ceiling][:, :3].mean() > 0
    assert any(k.startswith("gi/") for k in ms)
    if estimator == "bidir":
        assert {"gi/eye_trace", "gi/eye_bundle", "gi/eye_direct", "gi/eye_shade"} <= set(ms)
