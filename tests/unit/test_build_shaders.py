"""Tests for build_shaders.py, run against a throwaway project tree.

build_shaders.py is a top-level script, not a package module, so it is loaded
by path; each test gets its own copy of a tiny glsl/ + rbvk/layouts.py tree.
"""

from __future__ import annotations

import importlib.util
import json
import shutil
import sys
from pathlib import Path
from types import ModuleType

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "build_shaders.py"

pytestmark = pytest.mark.skipif(
    shutil.which("glslangValidator") is None, reason="glslangValidator not on PATH"
)

LAYOUTS_PY = '''
def glsl_header() -> str:
    return "const uint GENERATED_K = 7u;\\n"
'''

COMMON_GLSL = "const uint COMMON_K = 3u;\n"

COMPUTE = """#version 450
#extension GL_GOOGLE_include_directive : require
#include "common.glsl"
#include "generated/layouts.glsl"
layout(local_size_x = 1) in;
layout(std430, set = 0, binding = 0) buffer Out { uint values[]; } out_buf;
void main() { out_buf.values[0] = COMMON_K + GENERATED_K; }
"""


def _load_script() -> ModuleType:
    spec = importlib.util.spec_from_file_location("build_shaders_under_test", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


bs = _load_script()


@pytest.fixture
def project(tmp_path: Path) -> Path:
    (tmp_path / "glsl" / "include").mkdir(parents=True)
    (tmp_path / "glsl" / "passes").mkdir()
    (tmp_path / "rbvk").mkdir()
    (tmp_path / "rbvk" / "layouts.py").write_text(LAYOUTS_PY)
    (tmp_path / "glsl" / "include" / "common.glsl").write_text(COMMON_GLSL)
    (tmp_path / "glsl" / "passes" / "count.comp").write_text(COMPUTE)
    return tmp_path


SPV = Path("rbvk/spv/passes/count.comp.spv")
STALE_SHADER = "rbvk/spv/passes/count.comp.spv: stale"


def _built(project: Path) -> Path:
    assert bs.build(project) == 0
    return project


def test_build_writes_spv_header_and_manifest(project: Path) -> None:
    _built(project)
    assert (project / SPV).read_bytes()[:4] == b"\x03\x02\x23\x07"
    header = project / "glsl/include/generated/layouts.glsl"
    assert header.read_text() == "const uint GENERATED_K = 7u;\n"

    manifest = json.loads((project / "rbvk/spv/manifest.json").read_text())
    entry = manifest["shaders"]["passes/count.comp.spv"]
    assert entry["source"] == "glsl/passes/count.comp"
    assert [i["path"] for i in entry["includes"]] == [
        "glsl/include/common.glsl", "glsl/include/generated/layouts.glsl"]
    assert entry["flags"] == ["-V", "--target-env", "vulkan1.1", "-S", "comp", "-Iglsl/include"]
    assert entry["glslang_version"].startswith("Glslang Version")
    assert manifest["generated_header"]["sha256"] == bs._sha256(header.read_bytes())
    assert bs.check(project) == []
    assert not list(project.rglob("*.tmp"))


def test_second_build_compiles_nothing(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _built(project)
    mtime = (project / SPV).stat().st_mtime_ns
    capsys.readouterr()
    assert bs.build(project) == 0
    assert "0 compiled, 1 up to date" in capsys.readouterr().out
    assert (project / SPV).stat().st_mtime_ns == mtime


def test_include_change_makes_shader_stale(project: Path) -> None:
    _built(project)
    (project / "glsl/include/common.glsl").write_text("const uint COMMON_K = 4u;\n")
    reasons = bs.check(project)
    assert len(reasons) == 1 and reasons[0].startswith(STALE_SHADER)
    assert "include" in reasons[0]
    assert bs.build(project) == 0
    assert bs.check(project) == []


def test_layouts_change_makes_header_and_shader_stale(project: Path) -> None:
    _built(project)
    (project / "rbvk/layouts.py").write_text(LAYOUTS_PY.replace("7u", "8u"))
    reasons = bs.check(project)
    assert any("generated/layouts.glsl: would change" in r for r in reasons)
    assert any(r.startswith(STALE_SHADER) for r in reasons)
    assert "7u" in (project / "glsl/include/generated/layouts.glsl").read_text()  # check wrote nothing


def test_missing_and_orphan_spv_reported(project: Path) -> None:
    _built(project)
    (project / SPV).rename(project / "rbvk/spv/passes/gone.comp.spv")
    reasons = bs.check(project)
    assert "rbvk/spv/passes/count.comp.spv: missing" in reasons
    assert "rbvk/spv/passes/gone.comp.spv: no source (orphan)" in reasons
    assert bs.build(project) == 0
    assert bs.check(project) == []


def test_flags_and_version_participate(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _built(project)
    assert any(r.startswith(STALE_SHADER) for r in bs.check(project, debug=True))
    monkeypatch.setattr(bs, "glslang_version", lambda glslang: "Glslang Version: 99:0.0.0")
    assert "glslang version changed" in bs.check(project)[0]


def test_check_without_glslang_skips_version(project: Path, monkeypatch: pytest.MonkeyPatch,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    _built(project)
    monkeypatch.setattr(bs, "GLSLANG", "glslangValidator-definitely-not-installed")
    assert bs.check(project) == []
    assert "glslang version unknown" in capsys.readouterr().err


def test_syntax_error_reports_file_and_line(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (project / "glsl/passes/broken.frag").write_text(
        "#version 450\nlayout(location = 0) out vec4 color;\nvoid main() { color = ; }\n")
    assert bs.build(project) == 1
    err = capsys.readouterr().err
    assert "glsl/passes/broken.frag:3:" in err
    assert not (project / "rbvk/spv/passes/broken.frag.spv").exists()
    assert not list(project.rglob("*.tmp"))


def test_missing_layouts_is_skipped(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (project / "rbvk/layouts.py").unlink()
    (project / "glsl/include/generated").mkdir()
    (project / "glsl/include/generated/layouts.glsl").write_text("const uint GENERATED_K = 1u;\n")
    assert bs.build(project) == 0
    assert "rbvk/layouts.py not found" in capsys.readouterr().err
    assert bs.check(project) == []


def test_cli_check_and_list(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert bs.main(["--root", str(project), "--check"]) == 1
    assert "missing" in capsys.readouterr().err
    assert bs.main(["--root", str(project)]) == 0
    capsys.readouterr()
    assert bs.main(["--root", str(project), "--check"]) == 0
    assert "shaders up to date (1 files)" in capsys.readouterr().out
    assert bs.main(["--root", str(project), "--list"]) == 0
    assert "glsl/passes/count.comp -> rbvk/spv/passes/count.comp.spv" in capsys.readouterr().out
