"""shaping.glsl (the ShapingAPI factor the area-light pass applies per receiver) against
usd_io's Shaping.factor, through the same record fields the pass fills (shaping_fields)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.layouts import SHADOW_SAMPLE
from rbvk.passes.area_light import shaping_fields
from rbvk.usd_io.lights import Shaping
from tests.gpu.kernels import run_kernel

pytestmark = pytest.mark.gpu
ACOS_TOLERANCE = 2e-4

SHAPINGS = [
    Shaping(),  # nothing: factor 1
    Shaping(30.0, 0.0),  # hard cone
    Shaping(45.0, 0.5),
    Shaping(120.0, 1.0),  # soft from the axis on
    Shaping(180.0, 0.0, 2.5, (0.0, 0.0, 0.0)),  # focus only
    Shaping(60.0, 0.3, 1.25, (1.0, 0.0, 0.5)),  # focus tint and cone
    Shaping(10.0, 0.25, 5.0, (0.2, 0.7, 1.0)),
    Shaping(0.0, 0.0),  # a zero cone: only the axis itself
]


def test_shaping_module_matches_shaping_factor(device, commands):
    rng = np.random.default_rng(0)
    per = 512
    cosines = np.concatenate([rng.uniform(-1, 1, per - 4), [1.0, -1.0, 0.0, 0.5]])
    data, want = [], []
    axis = np.array([0.0, 0.0, -1.0])
    for shaping in SHAPINGS:
        push = SHADOW_SAMPLE.zeros()
        shaping_fields(push, shaping, axis)
        cone = shaping.cone_radians()
        c = cosines
        if cone is not None and cone[0] == cone[1]:  # keep float32 acos off the hard edge
            c = c[np.abs(np.arccos(c) - cone[0]) > 1e-3]
        block = np.zeros((len(c), 3, 4), np.float32)
        block[:, 0, 0], block[:, 0, 1] = c, push["shaping_axis_focus"][3]
        block[:, 1] = push["shaping_tint"]
        block[:, 2] = push["shaping_cone"]
        data.append(block)
        theta = np.arccos(c)
        # GLSL leaves acos's precision to the driver (lavapipe: ~1e-4 rad): the GPU's value
        # must lie between the exact factors 2e-4 rad (0.01 degrees) either side
        f = [shaping.factor(np.cos(np.clip(theta + d, 0, np.pi))) for d in (-ACOS_TOLERANCE, 0.0, ACOS_TOLERANCE)]
        want.append(np.stack([np.minimum(f[0], f[2]), f[1], np.maximum(f[0], f[2])]))
    data, want = np.concatenate(data), np.concatenate(want, axis=1)
    k = len(data)
    out = run_kernel(device, commands, "tests/shaping_probe.comp", data, np.float32, 4 * k,
                     np.array([k], np.uint32), groups=-(-k // 64)).reshape(k, 4)
    got = out[:, :3]
    assert np.all((got >= np.minimum(want[0], want[1]) - 2e-6) & (got <= np.maximum(want[2], want[1]) + 2e-6))
    exact = want[1]
    assert exact.min() == 0.0 and exact.max() == 1.0 and ((exact > 0.05) & (exact < 0.95)).mean() > 0.1  # the soft parts are covered


def test_no_shaping_leaves_the_push_neutral():
    push = SHADOW_SAMPLE.zeros()
    shaping_fields(push, None, None)
    assert not push["shaping_axis_focus"].any() and not push["shaping_cone"].any()
    assert math.isclose(Shaping().factor(0.3)[0], 1.0)
