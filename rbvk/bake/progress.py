"""The bake's progress on stderr: a rewritten line on a terminal, a plain line every
interval in a pipe (a farm's log).

The exchange loops report after every batch (rbvk.bake.solver.BakeProgress), but a
stage can run for minutes without one (an area light's 8192 shadow-mapped samples, a
sector's coarse solution, the output), so in a pipe a heartbeat thread writes the
latest state every `interval` seconds whatever the bake is doing: the stage it is in
(`stage`, announced by the pipeline and the solver) and, in the exchange, its round,
directions and estimate. The thread only reads what the bake's thread last stored; it
prints while the bake waits on the GPU or in numpy, which release the GIL.

`RBVK_PROGRESS_SECONDS` sets the interval (default 30 s), so that a test can watch a
tiny bake print several lines.
"""
from __future__ import annotations

import math
import os
import threading
import time

from ..vk.errors import RbvkError

INTERVAL_ENV = "RBVK_PROGRESS_SECONDS"
DEFAULT_INTERVAL = 30.0


def interval_from_env() -> float:
    """The pipe's interval in seconds: $RBVK_PROGRESS_SECONDS, else DEFAULT_INTERVAL."""
    text = os.environ.get(INTERVAL_ENV, "").strip()
    if not text:
        return DEFAULT_INTERVAL
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise RbvkError(f"{INTERVAL_ENV}={text!r}: not a number of seconds > 0")
    return value


def announce(progress, stage: str, part: str | None = None) -> None:
    """Tell `progress` (a BakeProgressLine, any callable, or None) that the bake entered
    `stage`; `part` names what the stages belong to from now on ("sector 2/5", "refined
    texels"; "" the whole scene; None: unchanged). A plain callable only gets the
    exchange's BakeProgress reports."""
    note = getattr(progress, "stage", None)
    if note is not None:
        note(stage, part)


class BakeProgressLine:
    """`rbvk bake`'s progress on `stream`: on a terminal one line rewritten at every
    report and stage; otherwise a heartbeat line every `interval` seconds (from the
    start of the bake, not of a stage). Use as a context manager: the heartbeat stops on
    leaving, however the bake ends."""

    def __init__(self, stream, interval: float | None = None, tty: bool | None = None):
        self.stream = stream
        self.tty = stream.isatty() if tty is None else tty
        self.interval = interval_from_env() if interval is None else float(interval)
        self.start = time.monotonic()
        self.part, self.current, self.detail = "", "starting", ""
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    # -- what the bake tells
    def __call__(self, p) -> None:
        """An exchange batch's BakeProgress (rbvk.bake.solver)."""
        if p.stage == "burn-in":
            detail = f"round {p.bounce}"
        else:
            what = "round" if p.stage == "exchange" else p.stage  # Jacobi: "bounce"
            error = f", estimated error {p.error:.2%}" if math.isfinite(p.error) else ""
            detail = f"{what} {p.bounce}, {p.directions} directions{error}"
        with self._lock:
            self.current, self.detail = ("burn-in" if p.stage == "burn-in" else "exchange"), detail
        if self.tty:
            self._write_tty()

    def stage(self, name: str, part: str | None = None) -> None:
        with self._lock:
            if part is not None:
                self.part = part
            self.current, self.detail = name, ""
        if self.tty:
            self._write_tty()

    # -- what it prints
    def line(self) -> str:
        with self._lock:
            where = f"{self.part}: {self.current}" if self.part else self.current
            detail = f": {self.detail}" if self.detail else ""
        return f"{time.monotonic() - self.start:.0f} s: {where}{detail}"

    def _write_tty(self) -> None:
        self.stream.write(f"\r{self.line()}\x1b[K")
        self.stream.flush()

    def _heartbeat(self) -> None:
        beat = 1
        while not self._stop.wait(max(self.start + beat * self.interval - time.monotonic(), 0.0)):
            self.stream.write(f"rbvk bake: {self.line()}\n")  # one write: a whole line beside the logs
            self.stream.flush()
            beat = int((time.monotonic() - self.start) / self.interval) + 1

    def __enter__(self):
        if not self.tty:
            self._thread = threading.Thread(target=self._heartbeat, name="rbvk-progress", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self.finish()

    def finish(self) -> None:
        if self._thread is not None:
            self._stop.set()
            self._thread.join()
            self._thread = None
        elif self.tty and not self._stop.is_set():
            self._stop.set()
            self.stream.write("\n")
            self.stream.flush()
