"""Where a bake's wall time goes, stage by stage (BENCHMARKS.md's "where the time goes").

`stage("exchange")` times its block into the bake's `StageTimes`, which `timed_bake()`
opens for the current context (a contextvar: bakes in other threads keep their own).
Each stage is charged its own time only: a stage run inside another (the camera view
inside the plan, a refined bake's exchange inside the refinement) is taken out of the
outer one, so the stages add up to the bake's time, less what ran outside any stage.
Outside a timed bake `stage` costs one contextvar read.
"""
from __future__ import annotations

import contextvars
import time
from contextlib import contextmanager

_current: contextvars.ContextVar["StageTimes | None"] = contextvars.ContextVar("rbvk_stage_times", default=None)


class StageTimes:
    """Seconds per stage name (exclusive of the stages nested in it), in first-run order."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._nested: list[float] = []  # per open stage: the seconds its nested stages took

    def charge(self, name: str, seconds: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + seconds

    def summary(self, total: float, least: float = 0.005) -> str:
        """`name 0.12 s, ...` by time, largest first, with what no stage holds as `other`."""
        parts = dict(self.seconds)
        parts["other"] = max(total - sum(parts.values()), 0.0)
        shown = sorted(((s, n) for n, s in parts.items() if s >= least), reverse=True)
        return ", ".join(f"{n} {s:.2f} s" for s, n in shown)


@contextmanager
def timed_bake():
    """Opens a StageTimes for the stages run in this context; yields it."""
    times = StageTimes()
    token = _current.set(times)
    try:
        yield times
    finally:
        _current.reset(token)


@contextmanager
def stage(name: str):
    """Charges the block's wall time, less its nested stages', to `name`."""
    times = _current.get()
    if times is None:
        yield
        return
    times._nested.append(0.0)
    start = time.perf_counter()
    try:
        yield
    finally:
        spent = time.perf_counter() - start
        nested = times._nested.pop()
        times.charge(name, spent - nested)
        if times._nested:
            times._nested[-1] += spent
