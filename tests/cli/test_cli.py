"""The `rbvk` command line: info, device choice, the bundle demo, errors and exit codes."""
from __future__ import annotations

import json
import os
import re
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "cornell_box.usda"

from rbvk.cli.main import main

@pytest.fixture(scope="module")
def records():
    """The machine's Vulkan devices; GPU-backed CLI tests are skipped without any."""
    try:
        from rbvk.vk.instance import Instance

        inst = Instance(validation=False)
        try:
            recs = inst.device_records()
        finally:
            inst.destroy()
    except Exception as exc:  # no loader, no driver
        if os.environ.get("RBVK_REQUIRE_GPU_TESTS"):
            raise
        pytest.skip(f"no Vulkan: {exc}")
    if not recs:
        pytest.skip("no Vulkan physical device")
    return recs

@pytest.fixture
def run(monkeypatch):
    monkeypatch.delenv("RBVK_DEVICE", raising=False)

    def invoke(*args: str):
        result = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=True)
        # A traceback-free failure is a SystemExit; anything else escaped the error handling.
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            raise result.exception
        return result

    return invoke

def no_traceback(result) -> bool:
    return "Traceback" not in result.stdout and "Traceback" not in result.stderr

# ----------------------------------------------------------------------------- help & usage
def test_help_has_examples(run):
    for args in ([], ["info"], ["bundle"]):
        result = run(*args, "--help")
        assert result.exit_code == 0, result.output
        assert "Examples:" in result.stdout

def test_usage_errors_exit_2(run):
    assert run("bundle").exit_code == 2  # STAGE missing
    assert run("bundle", EXAMPLE, "--directions", "0").exit_code == 2
    assert run("frobnicate").exit_code == 2

# ----------------------------------------------------------------------------- info
@pytest.mark.gpu
def test_info_lists_devices_and_the_choice(run, records):
    result = run("info")
    assert result.exit_code == 0, result.stderr
    out = result.stdout
    for line in ("rbvk ", "python ", "numpy ", "vulkan (python package) ", "vulkan loader ", "validation layer ",
                 "shaders: "):
        assert line in out
    for rec in records:
        assert f"[{rec.index}] {rec.name}" in out
    for key in ("maxStorageBufferRange", "maxFramebufferWidth", "maxMemoryAllocationSize", "timestampPeriod",
                "tessellationShader"):
        assert key in out
    chosen = re.search(r"^chosen: \[(\d+)\] (.+?): (.+)$", out, re.M)
    assert chosen, out
    if any("llvmpipe" in r.name for r in records):
        assert "llvmpipe" in chosen.group(2) and "default: the CPU device" in chosen.group(3)
    if len(records) > 1:
        assert "not chosen:" in out

@pytest.mark.gpu
def test_info_unknown_device_lists_every_rejection(run, records):
    result = run("info", "--device", "nonexistent")
    assert result.exit_code == 1
    assert no_traceback(result)
    err = result.stderr
    assert "error: no suitable Vulkan device for device 'nonexistent'" in err
    for rec in records:
        assert re.search(rf"\[{rec.index}\] {re.escape(rec.name)}: .*not the requested device 'nonexistent'", err)

@pytest.mark.gpu
def test_info_honours_rbvk_device(run, records, monkeypatch):
    monkeypatch.setenv("RBVK_DEVICE", "0")
    result = run("info")
    assert result.exit_code == 0, result.stderr
    assert f"chosen: [0] {records[0].name}: requested with '0'" in result.stdout

# ----------------------------------------------------------------------------- bundle
def _stat(out: str, label: str) -> str:
    m = re.search(rf"^{re.escape(label)}: (\S+)", out, re.M)
    assert m, f"no {label!r} in:\n{out}"
    return m.group(1)

@pytest.mark.gpu
def test_bundle_demo_on_the_example(run, records, tmp_path):
    from rbvk.vk.resource import LIVE

    live_before = +LIVE
    out_json = tmp_path / "stats.json"
    result = run("bundle", EXAMPLE, "--directions", 4, "--resolution", 64, "--seed", 3, "-o", out_json)
    assert result.exit_code == 0, result.stderr
    fragments = int(_stat(result.stdout, "total fragments"))
    assert fragments > 0
    assert float(_stat(result.stdout, "mean fragments per covered pixel")) >= 1.0
    assert int(_stat(result.stdout, "max list length")) >= 2  # a closed box: every ray crosses two walls
    for label in ("GPU ms per pass (sum over directions)", "host ms per direction", "tiles", "node buffer",
                  "peak GPU memory"):
        _stat(result.stdout, label)
    assert "directions 1/4" not in result.stderr  # progress only on a terminal

    data = json.loads(out_json.read_text())
    assert data["total_fragments"] == fragments
    assert data["directions"] == 4 and len(data["per_direction"]) == 4
    assert data["resolution"] == 64 and data["seed"] == 3 and data["triangles"] == 34
    assert data["node_buffer_bytes"] > 0 and data["peak_gpu_memory_bytes"] >= data["node_buffer_bytes"]
    assert set(data["gpu_ms"]) >= {"raster_append", "walk"}
    assert [p.name for p in tmp_path.iterdir()] == ["stats.json"]  # no temp file left behind
    assert +LIVE == live_before, "bundle left Vulkan objects alive"

@pytest.mark.gpu
def test_bundle_tiles_under_a_node_cap(run, records):
    result = run("bundle", EXAMPLE, "-n", 2, "-r", 64, "--max-nodes", 2000)
    assert result.exit_code == 0, result.stderr
    assert int(re.search(r"^tiles: (\d+) per direction", result.stdout, re.M).group(1)) > 1

def test_bad_stage_exits_1_naming_the_prim(run, tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text('''#usda 1.0
(
    metersPerUnit = 1
)
def Xform "World"
{
    def Mesh "Broken"
    {
        point3f[] points = [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
        int[] faceVertexCounts = [3]
        int[] faceVertexIndices = [0, 1, 7]
        uniform token subdivisionScheme = "none"
    }
}
''')
    result = run("bundle", bad)
    assert result.exit_code == 1
    assert no_traceback(result)
    assert f"{bad}: /World/Broken: faceVertexIndices:" in result.stderr
    assert result.stdout == ""

def test_installed_console_script(tmp_path):
    """The real entry point (after `./setup.sh` or `pip install .`): exit codes and a
    traceback-free error from a separate process, run outside the checkout."""
    import shutil
    import subprocess

    exe = shutil.which("rbvk", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.skip("rbvk is not installed in this environment (./setup.sh installs it)")
    bad = tmp_path / "bad.usda"
    bad.write_text('#usda 1.0\ndef Mesh "M"\n{\n    point3f[] points = [(0, 0, 0), (nan, 0, 0), (0, 1, 0)]\n'
                   '    int[] faceVertexCounts = [3]\n    int[] faceVertexIndices = [0, 1, 2]\n}\n')
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    ok = subprocess.run([exe, "--help"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert ok.returncode == 0 and "bundle" in ok.stdout
    usage = subprocess.run([exe, "bundle"], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert usage.returncode == 2
    failed = subprocess.run([exe, "bundle", str(bad)], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert failed.returncode == 1
    assert f"{bad}: /M: points:" in failed.stderr and "Traceback" not in failed.stderr + failed.stdout

def test_out_of_host_memory_exits_1_with_what_lowers_it(run, tmp_path, monkeypatch):
    """A MemoryError (numpy's, for an atlas or a list larger than RAM) is a user error: one
    message with the command and what needs less memory, exit 1, no traceback, no output."""
    import rbvk.bake.pipeline as pipeline

    def bake_stage(*args, **kwargs):
        raise MemoryError("Unable to allocate 72.0 GiB for an array with shape (16384, 16384, 36)")

    monkeypatch.setattr(pipeline, "bake_stage", bake_stage)
    out = tmp_path / "out" / "box.baked.usda"
    result = run("bake", EXAMPLE, "-o", out)
    assert result.exit_code == 1 and no_traceback(result), result.output
    assert "error: rbvk bake: out of host memory (Unable to allocate 72.0 GiB" in result.stderr
    assert "--texel-size" in result.stderr and "--max-texels" in result.stderr
    assert not out.exists() and result.stdout == ""

def test_missing_stage_exits_1_naming_the_file(run, tmp_path):
    result = run("bundle", tmp_path / "missing.usda")
    assert result.exit_code == 1 and no_traceback(result)
    assert "missing.usda: no such file" in result.stderr

def test_empty_stage_exits_1(run, tmp_path):
    empty = tmp_path / "empty.usda"
    empty.write_text("#usda 1.0\n(\n    metersPerUnit = 1\n)\n")
    result = run("bundle", empty)
    assert result.exit_code == 1 and "no visible mesh triangles" in result.stderr

# ----------------------------------------------------------------------------- packaging
def test_pyproject_lists_every_package():
    """setuptools gets an explicit package list (package-dir remaps cli/ and usd_io/), so a
    new subpackage that is not listed would silently be missing from the install."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    package_dir = config["package-dir"]
    assert package_dir == {"rbvk": "rbvk", "rbvk.cli": "cli", "rbvk.usd_io": "usd_io"}
    expected = set()
    for name, folder in package_dir.items():
        base = ROOT / folder
        for init in base.rglob("*.py"):
            rel = init.parent.relative_to(base)
            if "__pycache__" in rel.parts or (name == "rbvk" and rel.parts[:1] == ("spv",)):
                continue
            expected.add(".".join((name, *rel.parts)))
    assert expected <= set(config["packages"]), f"add to pyproject.toml: {sorted(expected - set(config['packages']))}"
    for pkg in config["packages"]:
        top = max((n for n in package_dir if pkg == n or pkg.startswith(n + ".")), key=len)
        folder = ROOT / package_dir[top] / Path(*pkg[len(top):].split(".")[1:])
        assert (folder / "__init__.py").is_file(), f"{pkg}: no {folder}/__init__.py"

def test_rbvk_never_imports_the_cli():
    """rbvk.cli lives in cli/ and exists only once installed (or mapped by the tests)."""
    pattern = re.compile(r"^\s*(from\s+(rbvk\.cli|\.+cli)\b|import\s+rbvk\.cli\b)", re.M)
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / "rbvk").rglob("*.py") if pattern.search(p.read_text())]
    assert not offenders
