"""The default eye-bounce count (rbvk/render/bounces.py) against the furnace law it states:
with uniform albedo a the light past K bounces is a^(K + 1) of the image, and K is the
least that leaves out under 1 %; the mean is area-weighted; the cap is said, not hidden."""
from __future__ import annotations

import math

import numpy as np
import pytest

from rbvk.render.bounces import LEFT_OUT, MAX_BOUNCES, default_bounces, mean_albedo


def squares(sizes):
    """(2 n, 3, 3) triangles: one axis-aligned square of side s a size, far apart."""
    tris = []
    for i, s in enumerate(sizes):
        o = np.array([10.0 * i, 0.0, 0.0])
        a, b, c, d = o, o + [s, 0, 0], o + [s, 0, s], o + [0, 0, s]
        tris += [[a, b, c], [a, c, d]]
    return np.array(tris)


def furnace_left_out(a: float, k: int) -> float:
    """Reflections K + 2 onwards over reflections 1 onwards: sum a^j, j > K + 1, over sum a^j, j >= 1."""
    return (a ** (k + 2) / (1 - a)) / (a / (1 - a))


@pytest.mark.parametrize("a", [0.05, 0.18, 0.3, 0.5, 0.56, 0.58])
def test_the_least_bounces_that_leave_out_under_one_percent(a):
    k, why = default_bounces(squares([1.0]), np.full((2, 3), a))
    assert furnace_left_out(a, k) < LEFT_OUT
    assert k == 1 or furnace_left_out(a, k - 1) >= LEFT_OUT, "one bounce fewer would do"
    assert f"a = {a:.3f}" in why and f"past {k}" in why


def test_the_mean_is_over_area_and_channels():
    # a 1 m^2 square of albedo (0.9, 0.9, 0.9) and a 3 m^2 one of (0.1, 0.2, 0.3)
    albedo = np.array([[0.9] * 3] * 2 + [[0.1, 0.2, 0.3]] * 2)
    expected = (1 * 0.9 + 3 * 0.2) / 4
    assert mean_albedo(squares([1.0, math.sqrt(3.0)]), albedo) == pytest.approx(expected)
    assert default_bounces(squares([1.0, math.sqrt(3.0)]), albedo)[0] == math.floor(math.log(0.01) / math.log(expected))


def test_bright_scenes_are_capped_and_say_so():
    for a in (0.9, 1.0, 1.7):  # 1.7: clipped to 1, a white furnace
        k, why = default_bounces(squares([1.0]), np.full((2, 3), a))
        assert k == MAX_BOUNCES and "capped" in why
    assert default_bounces(squares([1.0]), np.zeros((2, 3)))[0] == 1
    assert default_bounces(np.zeros((0, 3, 3)), np.zeros((0, 3)))[0] == 1
