"""One bake at a time per output: a second `rbvk bake` into the same layer fails at once
with a message naming the bake that holds it, rather than waiting (an unattended queue
should see the clash, not stall behind it) or writing a mix of the two.

The lock is `flock` on `.NAME.lock` beside the output: the kernel drops it when its
holder exits, however it exits (SIGKILL included), so a killed bake never leaves a stale
lock. The file is removed by its holder on release; a bake that opened the file just
before that re-checks that the name still leads to the file it locked.
"""
from __future__ import annotations

import fcntl
import os
from pathlib import Path

from ..vk.errors import RbvkError


class OutputBusy(RbvkError):
    """Another bake holds the output's lock."""


def lock_path(output: Path) -> Path:
    return Path(output).with_name(f".{Path(output).name}.lock")


class OutputLock:
    def __init__(self, output: Path):
        self.output, self.path, self.fd = Path(output), lock_path(output), None

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                raise OutputBusy(f"{self.output}: another rbvk bake (pid {holder}) is writing this output; wait for "
                                 f"it to end, or bake into another -o") from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:  # else its holder removed it between our open and lock: take the new one
                break
            os.close(fd)
        os.ftruncate(fd, 0)
        os.pwrite(fd, str(os.getpid()).encode(), 0)
        self.fd = fd
        return self

    def __exit__(self, *exc):
        fd, self.fd = self.fd, None
        if fd is not None:
            self.path.unlink(missing_ok=True)  # while still held: no one locks a removed name
            os.close(fd)
