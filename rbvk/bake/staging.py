"""A bake's output files switch as one set: each is written under a temporary name, and
only once all are written are they renamed into place, textures first and the layer that
names them last, with SIGINT and SIGTERM held back while the names change.

Every writer of bake outputs (rbvk.bake.textures, rbvk.render.offline.write_png,
rbvk.usd_io.bake_layer) ends with `place(tmp, path)`: outside `staged()` it renames at
once, as before; inside, the rename waits for `commit()`. An interruption or error before
the commit removes the temporary files and leaves every old output as it was; a SIGKILL
leaves hidden `.NAME.tmpPID.EXT` files, which the next bake of that output removes
(`remove_stale_temps`). A SIGKILL (or power loss) in the commit itself, a handful of
renames, leaves the old layer naming its own textures: a bake writes the names the
present layer does not use (rbvk.bake.generations).
"""
from __future__ import annotations

import os
import re
from contextlib import contextmanager
from pathlib import Path

_pending: list[tuple[Path, Path]] | None = None  # (temporary, final) while staged() is active

TEMP_NAME = re.compile(r"^\..+\.tmp(\d+)(\.[A-Za-z0-9]+)?$")  # the writers' `.STEM.tmpPID.EXT`


def place(tmp: Path, path: Path) -> None:
    """Rename `tmp` to `path` now, or at `commit()` inside `staged()`."""
    if _pending is None:
        os.replace(tmp, path)
    else:
        _pending.append((Path(tmp), Path(path)))


class Staged:
    def commit(self, then_remove=()) -> list[Path]:
        """Rename every staged file into place in the order written (the layer, written
        last, switches last), then remove `then_remove` (what the old layer named and the
        new one does not: rbvk.bake.generations); SIGINT and SIGTERM are delivered after it."""
        from .interrupt import deferred_signals, reached

        global _pending
        done = []
        with deferred_signals():
            for tmp, path in _pending:
                os.replace(tmp, path)
                done.append(path)
                reached("commit")
            _pending = []
            for path in then_remove:
                Path(path).unlink(missing_ok=True)
        return done


@contextmanager
def staged():
    """Collect `place` calls; on leaving without `commit()` (an error, an interruption)
    remove the temporary files."""
    global _pending
    if _pending is not None:
        raise RuntimeError("staged() does not nest")
    _pending = []
    try:
        yield Staged()
    finally:
        left, _pending = _pending, None
        for tmp, _ in left:
            tmp.unlink(missing_ok=True)


def remove_stale_temps(folders) -> list[Path]:
    """Remove writers' temporary files left in `folders` by processes that no longer
    run (a bake killed with SIGKILL); those of live processes are theirs."""
    removed = []
    for folder in folders:
        if not Path(folder).is_dir():
            continue
        for entry in Path(folder).iterdir():
            m = TEMP_NAME.match(entry.name)
            if m and entry.is_file() and not _alive(int(m.group(1))):
                entry.unlink(missing_ok=True)
                removed.append(entry)
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process
        return True
    return True
