"""rbvk.bake.staging and output_lock without a bake: staged files switch only at commit,
an error keeps the old files and removes the temporaries, dead bakes' temporaries go,
and a held output lock refuses a second holder."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rbvk.bake.output_lock import OutputBusy, OutputLock, lock_path
from rbvk.bake.staging import place, remove_stale_temps, staged

ROOT = Path(__file__).resolve().parents[2]


def _write(folder, name, text):
    tmp = folder / f".{name}.tmp{os.getpid()}.txt"
    tmp.write_text(text)
    place(tmp, folder / f"{name}.txt")


def test_staged_files_switch_at_commit_in_the_order_written(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    with staged() as files:
        _write(tmp_path, "a", "new")
        _write(tmp_path, "layer", "names a")
        assert (tmp_path / "a.txt").read_text() == "old" and not (tmp_path / "layer.txt").exists()
        assert files.commit() == [tmp_path / "a.txt", tmp_path / "layer.txt"]
    assert (tmp_path / "a.txt").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "layer.txt"]


def test_an_error_before_commit_keeps_old_files_and_removes_temporaries(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with staged():
            _write(tmp_path, "a", "new")
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old"


def test_only_dead_processes_temporaries_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".box.irradiance.tmp{dead.stdout.strip()}.exr"
    mine = tmp_path / f".box.lit.tmp{os.getpid()}.exr"
    for f in (stale, mine, tmp_path / "box.lit.exr"):
        f.write_bytes(b"x")
    assert remove_stale_temps([tmp_path, tmp_path / "absent"]) == [stale]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([mine.name, "box.lit.exr"])


def test_a_held_output_lock_refuses_another_process(tmp_path):
    out = tmp_path / "box.baked.usda"
    with OutputLock(out):
        other = subprocess.run([sys.executable, "-c", f"""
import sys; sys.path.insert(0, {str(ROOT)!r})
import tests.conftest
from rbvk.bake.output_lock import OutputLock, OutputBusy
try:
    OutputLock({str(out)!r}).__enter__()
except OutputBusy as e:
    print(e)
"""], capture_output=True, text=True)
        assert f"another rbvk bake (pid {os.getpid()}) is writing this output" in other.stdout, other.stderr
        with pytest.raises(OutputBusy):  # flock is per open file: a second open in one process is refused too
            OutputLock(out).__enter__()
    assert not lock_path(out).exists()
    with OutputLock(out):  # released
        pass
