"""benchmarks/bench_time_to_error.py's time to an error: log-log interpolation between the
first two rows (in order of seconds) that bracket the goal, a bound where the first row is
already there, nothing where no row gets there."""
from __future__ import annotations

import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_time_to_error as tte  # noqa: E402


def _rows(*points):
    return [{"seconds": t, "rmse_over_mean": e, "budget": f"b{i}"} for i, (t, e) in enumerate(points)]


def test_time_to_interpolates_log_log_between_the_bracketing_rows():
    # error ~ t^-1/2 (a path tracer): 0.04 at 10 s, 0.01 at 160 s, so 0.02 at 40 s exactly
    t = tte.time_to(_rows((160, 0.01), (10, 0.04), (1000, 0.004)), 0.02)
    assert t["bound"] == "=" and math.isclose(t["seconds"], 40.0) and t["between"] == ["b1", "b0"]


def test_time_to_is_a_bound_or_not_reached():
    rows = _rows((5, 0.015), (20, 0.01))
    assert tte.time_to(rows, 0.02) == {"seconds": 5, "bound": "<=", "between": ["b0"]}
    assert tte.time_to(rows, 0.001)["bound"] is None
    assert tte._when(tte.time_to(rows, 0.001)) == "not reached"
