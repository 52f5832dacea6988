"""SIGINT and SIGTERM during a bake end it with a message and a non-zero status, not a
traceback: the handlers raise `Interrupted` (an RbvkError, which the CLI prints), so the
bake unwinds through its `finally` blocks (temporary files removed, GPU objects freed,
the output lock released) and the checkpoint it last wrote stays for `--resume`.

`reached(point)` is the test suite's way to interrupt a bake at a known place: with
RBVK_TEST_SIGNAL="POINT:SIGNAME[:N]" the process sends itself SIGNAME the N-th time (default
1st) it reaches POINT (loading, atlas, direct, exchange, output, commit: inside the
renames, where the signal waits for them to end). Points are reached on
every bake; without the variable they do nothing.
"""
from __future__ import annotations

import os
import signal
from contextlib import contextmanager

from ..vk.errors import RbvkError

POINTS = ("loading", "atlas", "direct", "exchange", "output", "commit")
HANDLED = (signal.SIGINT, signal.SIGTERM)


class Interrupted(RbvkError):
    """A bake stopped by SIGINT or SIGTERM; exit status 128 + the signal's number."""

    def __init__(self, signum: int, message: str):
        super().__init__(message)
        self.signum, self.exit_code = signum, 128 + signum

    def after_output(self, note: str) -> "Interrupted":
        """The same interruption, arrived once the outputs were renamed into place."""
        return Interrupted(self.signum, f"interrupted by {signal.Signals(self.signum).name} after the outputs were "
                                        f"written: {note}")


@contextmanager
def handled_signals(resume_hint):
    """SIGINT and SIGTERM raise Interrupted (main thread only: elsewhere, unchanged);
    `resume_hint()` ends its message (what --resume can do at that moment)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Interrupted(signum, f"interrupted by {signal.Signals(signum).name}: no output was changed; "
                                  f"{resume_hint()}")

    before = {s: signal.signal(s, handler) for s in HANDLED}
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)


@contextmanager
def deferred_signals():
    """Hold SIGINT and SIGTERM back (they are acted on when leaving): for the few steps
    that must not be cut in two, such as renaming the outputs into place. The handlers
    are swapped for ones that only note the signal: masking it would not do, the
    driver's worker threads would take it and Python would still run the handler."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []
    before = {s: signal.signal(s, lambda signum, frame: held.append(signum)) for s in HANDLED}
    try:
        yield
    finally:
        for s, h in before.items():
            signal.signal(s, h)
        if held:
            handler = before[held[0]]
            if callable(handler):
                handler(held[0], None)
            elif handler == signal.SIG_DFL:
                signal.raise_signal(held[0])


_counts: dict[str, int] = {}


def reached(point: str) -> None:
    """Test hook (module docstring): signal this process at the N-th arrival at `point`."""
    wanted = os.environ.get("RBVK_TEST_SIGNAL")
    if not wanted:
        return
    name, _, rest = wanted.partition(":")
    signame, _, nth = rest.partition(":")
    if name != point:
        return
    _counts[point] = _counts.get(point, 0) + 1
    if _counts[point] == int(nth or 1):
        os.kill(os.getpid(), getattr(signal, signame))
