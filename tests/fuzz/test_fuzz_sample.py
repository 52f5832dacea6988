"""A fixed seeded sample of the fuzz corpus (one case per mutation class) through
`rbvk bake` and `rbvk render`: each must end in bounded time with its output or one
user error, no traceback, nothing written outside its output folder and its input
unchanged (tests/fuzz/harness.py). The whole corpus: benchmarks/bench_fuzz.py."""
from __future__ import annotations

import numpy as np
import pytest

from tests.fuzz.harness import PASSING, _changes_outside_out, judge, run_case, snapshot
from tests.fuzz.mutations import corpus


def _sample():
    """One case per class, drawn with a fixed seed (the same sample every run)."""
    rng = np.random.default_rng(13)
    by_class: dict[str, list] = {}
    for case in corpus():
        by_class.setdefault(case.klass, []).append(case)
    return [cases[int(rng.integers(len(cases)))] for _, cases in sorted(by_class.items())]


@pytest.mark.gpu
@pytest.mark.parametrize("case", _sample(), ids=lambda c: c.name)
def test_fuzz_case_ends_cleanly(case, tmp_path):
    result = run_case(case, tmp_path)
    assert result.outcome in PASSING, f"{result.outcome} ({'; '.join(result.notes)}):\n{result.detail}"


def test_judge_fails_tracebacks_silence_and_unnamed_errors(tmp_path):
    """The harness must be able to fail: each bad ending is told apart."""
    out = tmp_path / "x.usda"
    assert judge(None, "", ["s.usda"], out)[0] == "timeout"
    assert judge(1, "Traceback (most recent call last):\n  ...\nValueError: x", ["s.usda"], out)[0] == "traceback"
    assert judge(1, "", ["s.usda"], out)[0] == "no single error message"
    assert judge(1, "error: something\n", ["s.usda"], out)[0] == "message names neither file nor option"
    assert judge(-11, "", ["s.usda"], out)[0] == "exit -11"
    assert judge(0, "", ["s.usda"], out)[0] == "exit 0 without output"
    assert judge(1, "error: s.usda: /Mesh: points: bad\n", ["s.usda"], out)[0] == "refused"
    out.write_text("")
    assert judge(0, "WARNING rbvk.validation: VUID-x\n", ["s.usda"], out)[0] == "validation message"
    assert judge(0, "", ["s.usda"], out)[0] == "ok"


def test_snapshot_sees_writes_outside_out_and_input_changes(tmp_path):
    for sub in ("input", "out"):
        (tmp_path / sub).mkdir()
    (tmp_path / "input" / "s.usda").write_text("a")
    before = snapshot(tmp_path)
    (tmp_path / "out" / "ok.exr").write_text("fine")
    assert _changes_outside_out(before, snapshot(tmp_path)) == []
    (tmp_path / "input" / "s.usda").write_text("b")
    (tmp_path / "escaped.exr").write_text("no")
    assert _changes_outside_out(before, snapshot(tmp_path)) == ["escaped.exr", "input/s.usda"]
