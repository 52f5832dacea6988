"""A tiny bake of the Cornell box run as `rbvk bake` in its own process (the interruption
and lock tests signal and stop it), from this checkout (tests/fuzz/cli_entry.py)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"
STAGE = ROOT / "examples" / "cornell_box.usda"
# Large texels, few directions: a few seconds, yet a burn-in and two rounds after it.
FAST = ["--texel-size", "0.2", "--target-error", "0.001", "--directions", "512", "--error-camera", "none"]
OUTPUT = "out/box.baked.usda"


def stage_in(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    return Path(shutil.copy(STAGE, folder / STAGE.name))


def start(folder: Path, *args: str, signal_at: str | None = None, every: float | None = None) -> subprocess.Popen:
    env = {**os.environ, "RBVK_VALIDATION": os.environ.get("RBVK_VALIDATION", "1")}
    env.pop("RBVK_TEST_SIGNAL", None)
    if signal_at:
        env["RBVK_TEST_SIGNAL"] = signal_at
    if every is not None:
        env["RBVK_CHECKPOINT_SECONDS"] = str(every)
    return subprocess.Popen([sys.executable, str(ENTRY), "bake", STAGE.name, "-o", OUTPUT, *FAST, *args], cwd=folder,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def bake(folder: Path, *args: str, **kw) -> subprocess.CompletedProcess:
    p = start(folder, *args, **kw)
    return finish(p)


def finish(p: subprocess.Popen) -> subprocess.CompletedProcess:
    """Wait for a bake; any validation message (logged as rbvk.validation) fails the test,
    as the suite's autouse fixture does in-process."""
    out, err = p.communicate(timeout=600)
    assert "rbvk.validation" not in err, err[-3000:]
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def snapshot(folder: Path) -> dict[str, bytes]:
    """{relative path: bytes} of every file under `folder`."""
    return {str(f.relative_to(folder)): f.read_bytes() for f in sorted(folder.rglob("*")) if f.is_file()}


def visible(files) -> set[str]:
    """The paths no part of which is hidden (the writers' temporaries and the lock are)."""
    return {f for f in files if not any(part.startswith(".") for part in Path(f).parts)}


def light_maps(folder: Path) -> dict[str, np.ndarray]:
    import OpenImageIO as oiio

    return {f.name: oiio.ImageBuf(str(f)).get_pixels(oiio.FLOAT) for f in sorted((folder / "out/textures").glob("*.exr"))}
