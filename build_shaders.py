#!/usr/bin/env python3
"""Compile rbvk's GLSL shaders to SPIR-V, incrementally and verifiably.

Why a script instead of compiling at import time: the .spv files are committed
so that running rbvk needs no shader compiler, and ``--check`` (run in CI and by
tests) proves they still match their sources.  A manifest records everything a
.spv depends on (source + transitive includes, flags, glslang version), so
staleness is decided by content hashes rather than mtimes, which git does not
preserve.

Steps:
  1. Regenerate glsl/include/generated/layouts.glsl from rbvk/layouts.py
     (loaded by path: importing the rbvk package may need a Vulkan loader).
  2. Compile each stage file under glsl/ (except glsl/include/) to
     rbvk/spv/<relative path>.spv, skipping those whose inputs are unchanged.
  3. Write rbvk/spv/manifest.json.

Stdlib only, so it runs before any project dependency is installed.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Iterator

GLSLANG = "glslangValidator"  # looked up on PATH; tests may point it elsewhere
TARGET_ENV = "vulkan1.1"
STAGES = {".vert": "vert", ".tesc": "tesc", ".tese": "tese",
          ".geom": "geom", ".frag": "frag", ".comp": "comp"}

GLSL_DIR = PurePosixPath("glsl")
INCLUDE_DIR = GLSL_DIR / "include"
GENERATED_HEADER = INCLUDE_DIR / "generated" / "layouts.glsl"
LAYOUTS_PY = PurePosixPath("rbvk/layouts.py")
SPV_DIR = PurePosixPath("rbvk/spv")
MANIFEST = SPV_DIR / "manifest.json"
MANIFEST_FORMAT = 1

_INCLUDE_RE = re.compile(rb'^[ \t]*#[ \t]*include[ \t]*(?:"([^"\n]+)"|<([^>\n]+)>)', re.M)

# Manifest keys compared for staleness, and how a difference is reported.
_FINGERPRINT_KEYS = {
    "source_sha256": "source changed",
    "includes": "include set or contents changed",
    "flags": "flags changed",
    "glslang_version": "glslang version changed",
}


class CompileError(Exception):
    """glslang rejected a shader; the message is glslang's diagnostics."""


@dataclass(frozen=True)
class Shader:
    """A stage file and where its SPIR-V goes, both relative to the project root."""

    source: PurePosixPath
    output: PurePosixPath
    stage: str

    @property
    def key(self) -> str:
        """Manifest key: the output path relative to rbvk/spv."""
        return str(self.output.relative_to(SPV_DIR))


@dataclass
class Project:
    """File access relative to the project root.

    ``overlay`` holds contents that a build *would* write (the generated
    header), so ``--check`` hashes what the build would see without writing.
    """

    root: Path
    overlay: dict[PurePosixPath, bytes] = field(default_factory=dict)

    def path(self, rel: PurePosixPath) -> Path:
        return self.root / rel

    def exists(self, rel: PurePosixPath) -> bool:
        return rel in self.overlay or self.path(rel).is_file()

    def read(self, rel: PurePosixPath) -> bytes:
        if rel in self.overlay:
            return self.overlay[rel]
        return self.path(rel).read_bytes()

    def sha256(self, rel: PurePosixPath) -> str:
        return _sha256(self.read(rel))


# -- discovery -----------------------------------------------------------------


def find_shaders(root: Path) -> list[Shader]:
    """All stage files under glsl/, outside glsl/include/, in a stable order."""
    glsl = root / GLSL_DIR
    if not glsl.is_dir():
        return []
    shaders = []
    for path in sorted(glsl.rglob("*")):
        rel = PurePosixPath(path.relative_to(root).as_posix())
        if path.suffix in STAGES and path.is_file() and not _is_under(rel, INCLUDE_DIR):
            out = SPV_DIR / rel.relative_to(GLSL_DIR)
            shaders.append(Shader(rel, out.with_name(out.name + ".spv"), STAGES[path.suffix]))
    return shaders


def find_outputs(root: Path) -> list[PurePosixPath]:
    """All .spv files currently under rbvk/spv/."""
    spv = root / SPV_DIR
    if not spv.is_dir():
        return []
    return sorted(PurePosixPath(p.relative_to(root).as_posix()) for p in spv.rglob("*.spv"))


def resolve_includes(project: Project, source: PurePosixPath) -> dict[str, str]:
    """Transitive includes of ``source`` -> sha256, sorted by path.

    Quoted includes are looked up next to the including file first, then in
    glsl/include, mirroring glslang's search order.  Unresolvable includes are
    left out: glslang will fail on them anyway.
    """
    found: dict[str, str] = {}
    pending = [source]
    while pending:
        current = pending.pop()
        for match in _INCLUDE_RE.finditer(project.read(current)):
            quoted, angled = match.groups()
            target = _resolve_include(project, current, (quoted or angled).decode(), bool(quoted))
            if target is not None and str(target) not in found:
                found[str(target)] = project.sha256(target)
                pending.append(target)
    return dict(sorted(found.items()))


def _resolve_include(project: Project, includer: PurePosixPath, name: str,
                     local: bool) -> PurePosixPath | None:
    bases = ([includer.parent] if local else []) + [INCLUDE_DIR]
    for base in bases:
        candidate = PurePosixPath(os.path.normpath(base / name))
        if project.exists(candidate):
            return candidate
    return None


def _is_under(path: PurePosixPath, folder: PurePosixPath) -> bool:
    return path == folder or folder in path.parents


# -- generated header --------------------------------------------------------------


def render_header(root: Path) -> str | None:
    """Text of the generated layouts header, or None when rbvk/layouts.py can't provide it."""
    path = root / LAYOUTS_PY
    if not path.is_file():
        _note(f"{LAYOUTS_PY} not found; not generating {GENERATED_HEADER}")
        return None
    glsl_header = getattr(_load_by_path(path), "glsl_header", None)
    if not callable(glsl_header):
        _note(f"{LAYOUTS_PY} has no glsl_header(); not generating {GENERATED_HEADER}")
        return None
    return glsl_header()


def _load_by_path(path: Path) -> Any:
    """Execute a single module file without importing its package."""
    name = f"_build_shaders_{hashlib.sha256(str(path).encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses and typing look modules up here
    try:
        spec.loader.exec_module(module)
    finally:
        del sys.modules[name]
    return module


# -- fingerprints and staleness --------------------------------------------------------


def flags_for(shader: Shader, debug: bool = False) -> list[str]:
    """glslang flags (everything but -o and the source); recorded in the manifest."""
    # glslang requires the include dir glued to -I ("-Idir"), not as a separate argument.
    flags = ["-V", "--target-env", TARGET_ENV, "-S", shader.stage, f"-I{INCLUDE_DIR}"]
    return flags + ["-g"] if debug else flags


def fingerprint(project: Project, shader: Shader, flags: list[str],
                version: str | None) -> dict[str, Any]:
    """Everything the shader's SPIR-V depends on."""
    return {
        "source": str(shader.source),
        "source_sha256": project.sha256(shader.source),
        "includes": [{"path": p, "sha256": h}
                     for p, h in resolve_includes(project, shader.source).items()],
        "flags": flags,
        "glslang_version": version,
    }


def stale_reasons(project: Project, shader: Shader, current: dict[str, Any],
                  recorded: dict[str, Any] | None) -> list[str]:
    """Why ``shader``'s .spv is out of date; [] if it is current.

    A None glslang version in ``current`` means glslang is unavailable, so the
    version is not compared.
    """
    out = project.path(shader.output)
    if not out.is_file():
        return [f"{shader.output}: missing"]
    if recorded is None:
        return [f"{shader.output}: stale (not in manifest)"]
    changes = [
        what for key, what in _FINGERPRINT_KEYS.items()
        if recorded.get(key) != current[key]
        and not (key == "glslang_version" and current[key] is None)
    ]
    if recorded.get("spv_sha256") != _sha256(out.read_bytes()):
        changes.append(".spv differs from the one built")
    return [f"{shader.output}: stale ({', '.join(changes)})"] if changes else []


# -- manifest ---------------------------------------------------------------------------


def load_manifest(root: Path) -> dict[str, dict[str, Any]]:
    """Recorded shader entries by key; empty if the manifest is missing or of another format."""
    try:
        data = json.loads((root / MANIFEST).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        return {}
    shaders = data.get("shaders")
    return shaders if isinstance(shaders, dict) else {}


def save_manifest(project: Project, entries: dict[str, dict[str, Any]]) -> None:
    header_sha = project.sha256(GENERATED_HEADER) if project.exists(GENERATED_HEADER) else None
    data = {
        "format": MANIFEST_FORMAT,
        "generated_header": {"path": str(GENERATED_HEADER), "sha256": header_sha},
        "shaders": dict(sorted(entries.items())),
    }
    write_if_changed(project.path(MANIFEST), (json.dumps(data, indent=2) + "\n").encode())


# -- glslang ------------------------------------------------------------------------------


def find_glslang() -> str | None:
    return shutil.which(GLSLANG)


def glslang_version(glslang: str) -> str:
    """First line of ``glslangValidator --version``, e.g. "Glslang Version: 11:12.0.0"."""
    result = subprocess.run([glslang, "--version"], check=False, capture_output=True, text=True)
    lines = result.stdout.strip().splitlines()
    return lines[0].strip() if lines else "unknown"


def compile_shader(project: Project, glslang: str, shader: Shader, flags: list[str]) -> str:
    """Compile to the shader's output atomically; returns glslang's non-error chatter."""
    with atomic_target(project.path(shader.output)) as tmp:
        result = subprocess.run(
            [glslang, *flags, "-o", str(tmp), str(shader.source)],
            cwd=project.root, check=False, capture_output=True, text=True,
        )
        messages = _glslang_messages(result, shader)
        if result.returncode != 0:
            raise CompileError(messages or f"{shader.source}: glslang exited {result.returncode}")
    return messages


def _glslang_messages(result: subprocess.CompletedProcess[str], shader: Shader) -> str:
    """glslang's diagnostics without the source-name echo it prints for every file."""
    lines = (result.stdout + result.stderr).splitlines()
    return "\n".join(l for l in lines if l.strip() and l.strip() != str(shader.source))


# -- file writing --------------------------------------------------------------------------


@contextmanager
def atomic_target(path: Path) -> Iterator[Path]:
    """A temp path next to ``path`` that replaces it on success and is removed on error.

    Readers (and a concurrent build) never see a half-written file.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_if_changed(path: Path, data: bytes) -> bool:
    """Write atomically unless the content is already there (keeps mtimes stable)."""
    if path.is_file() and path.read_bytes() == data:
        return False
    with atomic_target(path) as tmp:
        tmp.write_bytes(data)
    return True


# -- entry points --------------------------------------------------------------------------


def build(root: Path, force: bool = False, debug: bool = False) -> int:
    """Regenerate the header and compile stale shaders; 0 on success, 1 on any error."""
    project = Project(Path(root))
    glslang = find_glslang()
    if glslang is None:
        _error(f"{GLSLANG} not found on PATH")
        return 1
    version = glslang_version(glslang)
    header = render_header(project.root)
    if header is not None and write_if_changed(project.path(GENERATED_HEADER), header.encode()):
        print(f"generated {GENERATED_HEADER}")

    shaders = find_shaders(project.root)
    _remove_orphans(project, shaders)
    recorded = load_manifest(project.root)
    entries = {s.key: recorded[s.key] for s in shaders if s.key in recorded}
    compiled = 0
    try:
        for shader in shaders:
            current = fingerprint(project, shader, flags_for(shader, debug), version)
            if not force and not stale_reasons(project, shader, current, entries.get(shader.key)):
                continue
            try:
                messages = compile_shader(project, glslang, shader, current["flags"])
            except CompileError as exc:
                _error(f"failed to compile {shader.source}\n{exc}")
                return 1
            if messages:
                print(messages, file=sys.stderr)
            entries[shader.key] = current | {"spv_sha256": project.sha256(shader.output)}
            compiled += 1
            print(f"compiled {shader.source} -> {shader.output}")
    finally:
        save_manifest(project, entries)  # keep what did compile, even after an error
    print(f"{compiled} compiled, {len(shaders) - compiled} up to date")
    return 0


def check(root: Path, debug: bool = False) -> list[str]:
    """Reasons the committed SPIR-V is out of date; [] when a build would change nothing."""
    project = Project(Path(root))
    reasons = []
    header = render_header(project.root)
    if header is not None:
        data = header.encode()
        if not project.exists(GENERATED_HEADER) or project.read(GENERATED_HEADER) != data:
            reasons.append(f"{GENERATED_HEADER}: would change (regenerate from {LAYOUTS_PY})")
            project.overlay[GENERATED_HEADER] = data

    glslang = find_glslang()
    if glslang is None:
        _note(f"{GLSLANG} not found; glslang version unknown, not compared")
    version = glslang_version(glslang) if glslang else None

    shaders = find_shaders(project.root)
    recorded = load_manifest(project.root)
    for shader in shaders:
        current = fingerprint(project, shader, flags_for(shader, debug), version)
        reasons += stale_reasons(project, shader, current, recorded.get(shader.key))
    reasons += [f"{out}: no source (orphan)" for out in _orphans(project.root, shaders)]
    return reasons


def _orphans(root: Path, shaders: list[Shader]) -> list[PurePosixPath]:
    expected = {s.output for s in shaders}
    return [out for out in find_outputs(root) if out not in expected]


def _remove_orphans(project: Project, shaders: list[Shader]) -> None:
    """Delete .spv files whose source is gone, so a build always leaves --check clean."""
    for out in _orphans(project.root, shaders):
        project.path(out).unlink()
        print(f"removed {out} (source gone)")


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _note(message: str) -> None:
    print(f"note: {message}", file=sys.stderr)


def _error(message: str) -> None:
    print(f"error: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parent,
                        help="project root (default: this script's directory)")
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true",
                      help="write nothing; exit 1 if any output is missing or stale")
    mode.add_argument("--list", action="store_true", help="print sources and outputs")
    mode.add_argument("--force", action="store_true", help="recompile everything")
    parser.add_argument("-g", "--debug", action="store_true", help="compile with -g")
    args = parser.parse_args(argv)

    if args.list:
        for shader in find_shaders(args.root):
            print(f"{shader.source} -> {shader.output}")
        return 0
    if args.check:
        reasons = check(args.root, debug=args.debug)
        if reasons:
            print("shaders out of date:\n" + "\n".join(f"  {r}" for r in reasons),
                  file=sys.stderr)
            return 1
        print(f"shaders up to date ({len(find_shaders(args.root))} files)")
        return 0
    return build(args.root, force=args.force, debug=args.debug)


if __name__ == "__main__":
    sys.exit(main())
