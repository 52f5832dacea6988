"""rbvk.bake and rbvk.render, the Python API (rbvk/api.py): the CLI's work with the
results returned, progress by callback, errors as exceptions."""
from __future__ import annotations

import numpy as np
import pytest

import rbvk
from rbvk.bake.solver import BakeProgress
from rbvk.vk.errors import RbvkError
from tests.bake.test_bake_light_probes import STAGE

pytestmark = pytest.mark.gpu

QUICK = dict(texel_size=0.2, bundle_res=64, directions=128, target_error=0.2, error_camera="none")


def test_bake_returns_the_summary_and_render_the_image(tmp_path):
    stage = tmp_path / "stage.usda"
    stage.write_text(STAGE + '\ndef Camera "Camera"\n{\n    double3 xformOp:translate = (0, -600, 150)\n'
                     '    float3 xformOp:rotateXYZ = (80, 0, 0)\n'
                     '    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]\n}\n')
    seen = []
    summary = rbvk.bake(stage, tmp_path / "out" / "stage.baked.usda", probes="1", progress=seen.append, **QUICK)
    assert summary.output.exists() and all(t.exists() for t in summary.textures)
    assert summary.error > 0 and summary.directions > 0 and summary.probes is not None
    assert seen and all(isinstance(p, BakeProgress) for p in seen)
    image = rbvk.render(summary.output, "/Camera", 48, 32, tmp_path / "view.exr", samples=1)
    assert image.shape == (32, 48, 4) and np.all(np.isfinite(image)) and image[..., :3].max() > 0
    assert (tmp_path / "view.exr").exists()
    dynamic = rbvk.render(stage, "/Camera", 24, 16)  # not baked: lit every frame
    assert dynamic.shape == (16, 24, 4) and dynamic[..., :3].max() > 0


def test_the_api_refuses_what_the_cli_refuses(tmp_path):
    with pytest.raises(TypeError, match="unknown option texelsize"):
        rbvk.bake(tmp_path / "x.usda", texelsize=0.1)
    with pytest.raises(RbvkError, match="no such file"):
        rbvk.bake(tmp_path / "missing.usda")
    (tmp_path / "stage.usda").write_text(STAGE)
    with pytest.raises(RbvkError, match="--probes"):
        rbvk.bake(tmp_path / "stage.usda", probes=-1.0)
