"""`rbvk bake` in a pipe prints a plain progress line every interval, in every stage,
not only when the exchange reports; RBVK_PROGRESS_SECONDS sets the interval."""
from __future__ import annotations

import io
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"

LINE = re.compile(r"^rbvk bake: (\d+) s: ([^:]+)(?:: (.*))?$")


class FakeStream(io.StringIO):
    def __init__(self, tty: bool):
        super().__init__()
        self._tty = tty

    def isatty(self) -> bool:
        return self._tty


def test_the_heartbeat_prints_the_stage_without_any_report():
    from rbvk.bake.progress import BakeProgressLine, announce

    stream = FakeStream(tty=False)
    with BakeProgressLine(stream, interval=0.05) as progress:
        announce(progress, "direct light", part="sector 2/3")
        time.sleep(0.3)  # a stage that reports nothing (an area light's shadow maps)
    lines = stream.getvalue().splitlines()
    assert len(lines) >= 3, lines
    assert all(LINE.match(line) for line in lines), lines
    assert lines[-1].endswith(": sector 2/3: direct light"), lines
    printed = len(lines)
    time.sleep(0.15)
    assert len(stream.getvalue().splitlines()) == printed, "the heartbeat must stop with the bake"


def test_a_report_shows_in_the_next_line_and_a_terminal_gets_one_rewritten_line():
    from rbvk.bake.progress import BakeProgressLine, announce
    from rbvk.bake.solver import BakeProgress

    pipe = FakeStream(tty=False)
    with BakeProgressLine(pipe, interval=0.05) as progress:
        progress(BakeProgress(12, 768, 0.0123, 40.0))
        time.sleep(0.12)
    assert pipe.getvalue().splitlines()[-1].endswith(": exchange: round 12, 768 directions, estimated error 1.23%")

    tty = FakeStream(tty=True)
    with BakeProgressLine(tty, interval=0.05) as progress:
        announce(progress, "layout")
        progress(BakeProgress(3, 0, float("nan"), 1.0, "burn-in"))
        progress(BakeProgress(2, 128, 0.05, 1.0, "bounce"))  # Jacobi
        time.sleep(0.12)  # no heartbeat on a terminal: the line is rewritten in place
    text = tty.getvalue()
    assert text.count("\r") == 3 and text.endswith("\n") and text.count("\n") == 1, repr(text)
    assert ": burn-in: round 3\x1b[K" in text and ": exchange: bounce 2, 128 directions, estimated error 5.00%" in text


@pytest.mark.parametrize("value", ["0", "-1", "soon", "nan"])
def test_a_bad_interval_is_a_clear_error(monkeypatch, value):
    from rbvk.bake.progress import INTERVAL_ENV, interval_from_env
    from rbvk.vk.errors import RbvkError

    monkeypatch.setenv(INTERVAL_ENV, value)
    with pytest.raises(RbvkError, match=f"RBVK_PROGRESS_SECONDS='{value}': not a number of seconds > 0"):
        interval_from_env()
    monkeypatch.setenv(INTERVAL_ENV, "2.5")
    assert interval_from_env() == 2.5


@pytest.mark.gpu
def test_a_bake_in_a_pipe_prints_lines_through_every_stage(tmp_path):
    """stderr is a pipe read as the bake runs: each heartbeat line is timestamped on
    arrival. Lines come at the interval all the way through (no stage holds them back),
    several during the exchange (different rounds) before the exchange's closing log
    line, not only at its end."""
    from tests.render.scenes import box, ground, material, write_stage

    interval = 0.25
    # A floor lit by a glowing box only: no explicitly sampled light, so the bake's time
    # is the exchange's, four rounds after its burn-in.
    write_stage(tmp_path / "glow.usda", material("Grey"), material("Glow", (0, 0, 0), (5, 5, 5)), ground(1.0),
                box((-0.3, 1.4, -0.3), (0.3, 1.5, 0.3), "Glow"))
    env = {**os.environ, "RBVK_PROGRESS_SECONDS": str(interval), "RBVK_VALIDATION": "1"}
    p = subprocess.Popen([sys.executable, str(ENTRY), "bake", "glow.usda", "-o", "out/glow.baked.usda",
                          "--texel-size", "0.1", "--directions", "1024", "--target-error", "0.0001",
                          "--bundle-res", "48"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    arrivals = []

    def read():
        for line in p.stderr:
            arrivals.append((time.monotonic(), line.rstrip("\n")))

    reader = threading.Thread(target=read)
    reader.start()
    out = p.stdout.read()
    assert p.wait(timeout=600) == 0, "\n".join(line for _, line in arrivals)
    reader.join()
    text = "\n".join(line for _, line in arrivals)
    assert "rbvk.validation" not in text and "Traceback" not in text, text
    assert "estimated error" in out and "rbvk bake:" not in out, "progress goes to stderr, the summary to stdout"
    beats = [(t, LINE.match(line)) for t, line in arrivals if line.startswith("rbvk bake: ")]
    assert beats and all(m for _, m in beats), text
    stages = [m.group(2) for _, m in beats]
    # the stages that last several intervals here; a shorter one (texel validity, some
    # 0.2 s) may fall between two lines, which the gap test below still covers
    for stage in ("burn-in", "exchange"):
        assert stage in stages, (stage, stages)
    gaps = [b[0] - a[0] for a, b in zip(beats, beats[1:])]
    assert max(gaps) < 8 * interval, (max(gaps), text)  # no stage keeps the heartbeat from the pipe
    closing = next(i for i, (_, line) in enumerate(arrivals) if re.search(r"stochastic iteration: \d+ rounds", line))
    during = {m.group(3).split(",")[0] for t, m in beats[:] if m.group(2) == "exchange"
              and arrivals.index((t, m.string)) < closing}
    assert len(during) >= 2, (during, text)  # e.g. "round 4" and "round 5"
