"""Run one fuzz case through `rbvk bake` (and `rbvk render` where the bake succeeds)
in its own processes, and judge how it ended.

A case's folder holds `input/` (the mutated stage and its files), `outside/` (files
some cases point at from outside the input), `out/` (the only place the commands may
write; it is also their working folder) and `tmp/` (TMPDIR, which must be empty again
at the end). Every file of the folder is hashed before and after: any change outside
`out/` fails the case, so does a traceback, a validation message, a signal, a run past
the timeout, an exit 1 or 2 without exactly one error message naming the stage (or the
option) at fault, or an exit 0 without its output.
"""
from __future__ import annotations

import hashlib
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from tests.fuzz.mutations import Case, build

ENTRY = Path(__file__).with_name("cli_entry.py")
#: Tiny settings: a case bakes in seconds (the case's own arguments come after, and win).
BAKE = ["--texel-size", "0.25", "--bounces", "0", "--directions", "2", "--time-limit", "10", "--sh", "0"]
RENDER = ["--width", "16", "--height", "16", "--samples", "1"]
BAKE_TIMEOUT, RENDER_TIMEOUT = 90.0, 45.0
#: Outcomes that pass; every other one is a failure found by the corpus.
PASSING = ("rendered", "baked, render refused", "refused")


@dataclass
class Result:
    case: Case
    outcome: str
    seconds: float
    detail: str  # the error message, or what went wrong
    notes: list[str]


def snapshot(root: Path) -> dict[str, str]:
    """{relative path: sha256, or 'dir'} of everything under root."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for d in dirnames:
            out[os.path.relpath(os.path.join(dirpath, d), root)] = "dir"
        for f in filenames:
            p = os.path.join(dirpath, f)
            out[os.path.relpath(p, root)] = hashlib.sha256(Path(p).read_bytes()).hexdigest()
    return out


def _run(args: list[str], cwd: Path, timeout: float) -> tuple[int | None, str]:
    env = dict(os.environ, RBVK_VALIDATION="1", TMPDIR=str(cwd.parent / "tmp"))
    env.pop("PYTHONPATH", None)
    proc = subprocess.Popen([sys.executable, str(ENTRY), *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, errors="replace", start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the case's own process group, nothing else
        _, err = proc.communicate()
        return None, err
    return proc.returncode, err


def judge(rc: int | None, err: str, names: list[str], output: Path) -> tuple[str, str]:
    """(verdict, detail): 'ok', 'refused' or a failure kind."""
    if rc is None:
        return "timeout", err[-400:]
    if "Traceback (most recent call last)" in err:
        return "traceback", err[-1500:]
    if "rbvk.validation" in err:
        return "validation message", err[-1500:]
    if rc == 0:
        return ("ok", "") if output.exists() else ("exit 0 without output", err[-400:])
    if rc not in (1, 2):
        return f"exit {rc}", err[-400:]
    messages = list(re.finditer(r"^(?:error: |Error: )", err, flags=re.M))
    if len(messages) != 1:
        return "no single error message", err[-800:]
    text = err[messages[0].start():]  # the message and its problem lines
    if not any(n in text for n in names):
        return "message names neither file nor option", text
    return "refused", text


def run_case(case: Case, root: Path) -> Result:
    start = time.perf_counter()
    for sub in ("input", "out", "tmp"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    m = build(case, root / "input")
    before = snapshot(root)
    out = root / "out"
    baked = out / (m.stage.stem + ".baked.usda")
    options = [a for a in m.bake_args + m.render_args if a.startswith("--")]
    names = [m.stage.name, baked.name, *options]
    rc, err = _run(["bake", str(m.stage), "-o", str(baked), *BAKE, *m.bake_args], out, BAKE_TIMEOUT)
    verdict, detail = judge(rc, err, names, baked)
    outcome = {"ok": "baked", "refused": "refused"}.get(verdict, f"bake: {verdict}")
    if verdict == "ok":
        image = out / "render.png"
        rc, err = _run(["render", str(baked), "--camera", m.camera, "-o", str(image), *RENDER, *m.render_args],
                       out, RENDER_TIMEOUT)
        verdict, detail = judge(rc, err, names + [m.camera], image)
        outcome = {"ok": "rendered", "refused": "baked, render refused"}.get(verdict, f"render: {verdict}")
    changed = _changes_outside_out(before, snapshot(root))
    if changed and outcome in PASSING:
        outcome, detail = "wrote outside out/ or changed the input", ", ".join(changed[:8])
    return Result(case, outcome, time.perf_counter() - start, detail.strip(), m.notes)


def _changes_outside_out(before: dict, after: dict) -> list[str]:
    keys = set(before) | set(after)
    return sorted(k for k in keys if before.get(k) != after.get(k) and not (k == "out" or k.startswith("out" + os.sep)))
