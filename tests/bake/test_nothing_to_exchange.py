"""Model only what the scene needs: a bake whose surfaces all lie in one plane, with no
DomeLight, has nothing to exchange (no surface sees another), so it runs no exchange,
says so, and its map is the direct light: a ground under a sun 40 degrees above the
horizon (a DistantLight's -Z turned -40 degrees about X) gets E sin 40 everywhere. A box on that ground gives the exchange work again."""
from __future__ import annotations

import logging
import math

import numpy as np
import pytest

from tests.render.scenes import box, distant_light, ground, material, write_stage

pytestmark = pytest.mark.gpu

FAST = dict(texel_size=0.1, error_camera="none", target_error=0.05)


def test_a_plane_under_a_sun_exchanges_nothing_and_gets_e_cos(tmp_path, caplog):
    import rbvk
    from rbvk.bake.textures import read_exr

    stage = write_stage(tmp_path / "plane.usda", material("Grey"), ground(), distant_light(2.0, (-40.0, 0.0, 0.0)))
    with caplog.at_level(logging.INFO, logger="rbvk.bake"):
        summary = rbvk.bake(stage, tmp_path / "out" / "plane.baked.usda", **FAST)
    assert summary.directions == 0
    assert "nothing to exchange: every surface lies in one plane" in caplog.text
    irradiance = read_exr(next(p for p in summary.textures if p.name.endswith(".irradiance.exr")))
    lit = irradiance[..., 0][irradiance[..., 0] > 0]
    assert lit.size > 100
    np.testing.assert_allclose(lit, 2.0 * math.sin(math.radians(40.0)), rtol=2e-3)  # half floats


def test_a_box_on_the_plane_gives_the_exchange_work(tmp_path, caplog):
    import rbvk

    stage = write_stage(tmp_path / "box.usda", material("Grey"), ground(), box((-0.3, 0, -0.3), (0.3, 0.6, 0.3)),
                        distant_light(2.0, (-40.0, 0.0, 0.0)))
    with caplog.at_level(logging.INFO, logger="rbvk.bake"):
        summary = rbvk.bake(stage, tmp_path / "out" / "box.baked.usda", **FAST)
    assert summary.directions > 0 and "nothing to exchange" not in caplog.text
