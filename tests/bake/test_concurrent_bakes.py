"""Issue 13 item 4: two bakes into one output at once give one whole result: the second
fails at once with a message naming the first, which finishes unharmed
(rbvk.bake.output_lock)."""
from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest

from tests.bake.bake_process import OUTPUT, bake, finish, light_maps, stage_in, start

pytestmark = pytest.mark.gpu


def _stopped(pid: int) -> bool:
    return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] == "T"


def test_a_second_bake_into_the_same_output_fails_while_the_first_runs(tmp_path):
    stage_in(tmp_path)
    first = start(tmp_path, signal_at="exchange:SIGSTOP")  # it stops itself mid-exchange, holding the lock
    try:
        deadline = time.monotonic() + 300
        while not _stopped(first.pid):
            assert first.poll() is None, first.stderr.read()
            assert time.monotonic() < deadline
            time.sleep(0.2)
        second = bake(tmp_path, "--seed", "2")
        assert second.returncode == 1, second.stderr
        assert f"another rbvk bake (pid {first.pid}) is writing this output" in second.stderr
        assert "Traceback" not in second.stderr
        assert not (tmp_path / OUTPUT).exists()
    finally:
        first.send_signal(signal.SIGCONT)
    done = finish(first)
    assert done.returncode == 0, done.stderr
    maps = light_maps(tmp_path)
    again = bake(tmp_path)  # the lock went with the first bake
    assert again.returncode == 0, again.stderr
    # the same maps under the other generation's names (rbvk.bake.generations), the first's removed
    assert {name.replace(".g1.", ".") for name in light_maps(tmp_path)} == set(maps)
    assert all(".g1." in name for name in light_maps(tmp_path))
