"""bench_light_probes.compare: the probes' error metric against hand-made answers."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_light_probes import compare  # noqa: E402


def test_compare_normalises_by_the_reference_mean_and_finds_the_worst_probe():
    reference = np.full((200, 6, 3), 2.0)
    got = reference * 1.01  # 1 % bright everywhere
    got[7] += 1.0  # and one probe far off
    halves = np.stack([reference + 0.02, reference - 0.02])
    r = compare(got, reference, halves)
    d = got - reference
    assert r["rmse_over_mean"] == pytest.approx(np.sqrt(np.mean(d ** 2)) / 2.0)
    assert r["reference_noise"] == pytest.approx(0.02 / 2.0)  # RMS(h0 - h1) / 2 over the mean
    assert r["minus_noise"] == pytest.approx(np.sqrt(r["rmse_over_mean"] ** 2 - 0.01 ** 2))
    assert r["mean_ratio"] == pytest.approx(got.mean() / 2.0)
    # the 1 % worst (2 probes): the far-off one and a 1 % one
    share = (((d[7] ** 2).sum() + (d[0] ** 2).sum()) / (d ** 2).sum())
    assert r["worst_1pct_share"] == pytest.approx(share)
    assert r["without_worst_1pct"] == pytest.approx(0.01)
