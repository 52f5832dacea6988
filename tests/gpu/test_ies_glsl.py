"""ies.glsl (the IES profile factor the area-light pass applies per receiver) against
usd_io's IesShaping.factor in float64, through the table the pass uploads (ies_table):
irregular angles, a whole-sphere and a downlight table, every angleScale branch,
normalize, and a rotated light frame."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.passes.area_light import ies_table
from rbvk.usd_io.ies import parse_ies
from rbvk.usd_io.lights import IesShaping
from tests.gpu.kernels import run_kernel
from tests.usd.ies_files import downlight, ies_text

pytestmark = pytest.mark.gpu


def rotation(rng) -> np.ndarray:
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))  # rows: local X, Y, Z in world space


def whole_sphere(rng):
    vertical = np.array([0, 3, 11, 24, 40, 62, 90, 101, 130, 155, 180.0])
    horizontal = np.array([0, 25, 70, 90, 140, 180, 250, 300, 360.0])  # no symmetry: the azimuth's sign shows
    candela = rng.uniform(0, 300, (len(horizontal), len(vertical)))
    candela[-1] = candela[0]
    return vertical, horizontal, candela


@pytest.mark.parametrize("scale", [0.0, 0.6, 1.7, -0.7, -1.3])
@pytest.mark.parametrize("table", ["sphere", "downlight"])
def test_ies_module_matches_ies_shaping_factor(device, commands, scale, table):
    rng = np.random.default_rng(11)
    profile = parse_ies(ies_text(*(whole_sphere(rng) if table == "sphere" else downlight(n_h=7))))
    ies = IesShaping(profile, scale, normalize=True)
    rot = rotation(rng)
    frame = np.stack([rot[0], rot[1], -rot[2]])  # Light.frame: local X, local Y, the axis (-Z)
    n = 3000
    w = rng.normal(size=(n, 3))
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    theta = np.arctan2(np.hypot(w @ frame[0], w @ frame[1]), w @ frame[2])
    phi = np.arctan2(-(w @ frame[1]), -(w @ frame[0]))
    want = ies.factor(theta, phi)
    # keep float32 off the jump at the end of a downlight's vertical range
    ends = np.radians([profile.vertical[0], profile.vertical[-1]])
    keep = np.abs(ies.profile_angle(theta)[:, None] - ends[None]).min(axis=1) > 1e-3
    w, want = w[keep], want[keep]
    k = len(w)
    packed = ies_table(ies, frame)
    head, body = packed[:12], packed[12:]
    body = np.concatenate([body, np.zeros(-len(body) % 4, np.float32)])
    data = np.concatenate([head, [*frame[2], 0.0], body, np.concatenate([w, np.zeros((k, 1))], axis=1).ravel()])
    first = (16 + len(body)) // 4
    out = run_kernel(device, commands, "tests/ies_probe.comp", data.astype(np.float32), np.float32, 4 * k,
                     np.array([k, first], np.uint32), groups=-(-k // 64)).reshape(k, 4)[:, 0]
    assert ies.scale == pytest.approx(1 / profile.mean_intensity())
    assert (want > 0).mean() > 0.15 and want.std() > 0.2 * want.mean()  # lit, and not flat
    np.testing.assert_allclose(out, want, rtol=2e-4, atol=2e-5 * want.max())
