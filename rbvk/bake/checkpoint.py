"""`rbvk bake --resume`: the bake's state, saved beside the output as it goes.

`OUT.checkpoint/` holds `key.json` (hashes of the stage with every file it uses, the
options and the code) and, per transport call of the bake (`loop.bake`: one for a
plain bake, two with finer texels, one per sector and the coarse pass of a vast scene),
`part-K.direct.npz` (the direct light, written once it is known) and
`part-K.iteration.npz` (stochastic iteration's chains, round counters, burn-in state
and SH accumulators, written after the burn-in and then at most every SAVE_EVERY
seconds, or less often where saving would take over a tenth of the time), each with the
jitter RNG's state at that point. Every file is written to a temporary name and
renamed, so a kill leaves the previous one whole. A resumed bake recomputes the scene,
atlas and texel validity (deterministic), takes the direct light and the last iteration
state from here, and goes on; the directions are a function of (seed, round, chain) and
the RNG is restored bit for bit, so it ends with the light maps an uninterrupted bake
gives, up to the order of the GPU's float atomic adds, which differs between any two
runs (README, "Interrupted, resumed and concurrent bakes"). A bake that succeeds removes
the folder.

What is not saved: the burn-in's rounds before its end (a kill then redoes them from the
direct light), Jacobi's bounces (`--solver jacobi` resumes from the direct light), and
the clock (`--time-limit` counts from the resumed start).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import shutil
import time
from pathlib import Path

import numpy as np

from ..vk.errors import RbvkError

log = logging.getLogger("rbvk.bake")

SAVE_EVERY = 5.0  # seconds between iteration checkpoints (RBVK_CHECKPOINT_SECONDS overrides, for tests)
COST_SHARE = 9.0  # ... or this many times the last save's duration, whichever is longer


def folder_for(output: Path) -> Path:
    return Path(output).with_name(Path(output).name + ".checkpoint")


def bake_key(stage_path: Path, options) -> dict[str, str]:
    """{"stage", "options", "code"}: SHA-256 of the stage's files (its layers and assets,
    UsdUtils.ComputeAllDependencies), of the options that shape the result, and of the
    package's Python sources and SPIR-V."""
    from pxr import Sdf, UsdUtils

    layers, assets, _ = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(stage_path)))
    files = sorted({str(Path(layer.realPath)) for layer in layers if layer.realPath} | {str(a) for a in assets})
    stage = hashlib.sha256()
    for f in [str(Path(stage_path).resolve())] + files:
        stage.update(f.encode() + b"\0")
        stage.update(Path(f).read_bytes() if Path(f).is_file() else b"(missing)")
    # --denoise filters the finished maps only: nothing the checkpoint holds depends on it
    shaping = {k: str(v) for k, v in dataclasses.asdict(options).items() if k not in ("resume", "output", "denoise")}
    return {"stage": stage.hexdigest(),
            "options": hashlib.sha256(json.dumps(shaping, sort_keys=True).encode()).hexdigest(),
            "code": _code_hash()}


def _code_hash() -> str:
    import rbvk
    import rbvk.usd_io

    roots = {Path(rbvk.__file__).parent, Path(rbvk.usd_io.__file__).parent}
    h = hashlib.sha256()
    for root in sorted(roots):
        for f in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".spv") and p.is_file()):
            h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes())
    return h.hexdigest()


FALLBACK = "memory_fallback.json"  # Checkpoint.restart's record
WHAT = {"stage": "the stage (or a file it uses)", "options": "the bake's options", "code": "rbvk's code"}


class Checkpoint:
    """The checkpoint folder of one bake; `part()` hands each transport call its Part."""

    def __init__(self, output: Path, key: dict[str, str], resume: bool):
        self.folder, self.key, self.resume, self._parts = folder_for(output), key, resume, 0
        if resume:
            self._check()
        else:  # a new bake: an earlier bake's state is of no use to it
            shutil.rmtree(self.folder, ignore_errors=True)
            self.folder.mkdir(parents=True)
            _write_atomic(self.folder / "key.json", lambda f: f.write(json.dumps(key).encode()))

    def _check(self) -> None:
        try:
            saved = json.loads((self.folder / "key.json").read_text())
        except (OSError, ValueError):
            raise RbvkError(f"{self.folder}: no checkpoint to resume from (bake without --resume)") from None
        changed = [WHAT[k] for k in ("stage", "options", "code") if saved.get(k) != self.key[k]]
        if changed:
            raise RbvkError(f"{self.folder}: cannot resume: {' and '.join(changed)} changed since the checkpoint was "
                            "written; bake without --resume")

    def part(self, rng, target) -> "Part":
        self._parts += 1
        return Part(self.folder / f"part-{self._parts - 1}", rng, target, self.resume)

    def restart(self, fallback_texels: int) -> None:
        """Device memory sent the bake to sectors of at most `fallback_texels` texels
        (rbvk.bake.pipeline._bake_in_memory): the parts saved so far belong to the larger
        atlas, so they go, and the fallback is recorded for a resumed bake to go straight
        to the same sectors."""
        for f in self.folder.glob("part-*"):
            f.unlink(missing_ok=True)
        self._parts = 0
        _write_atomic(self.folder / FALLBACK, lambda f: f.write(json.dumps({"max_texels": fallback_texels}).encode()))

    def fallback_texels(self) -> int | None:
        """The sector size an earlier run of this bake fell back to (resumed bakes only)."""
        try:
            return int(json.loads((self.folder / FALLBACK).read_text())["max_texels"]) if self.resume else None
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def remove(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


class Part:
    """One transport call's saved state (module docstring)."""

    def __init__(self, stem: Path, rng, target, resume: bool):
        self.stem, self.rng, self.target, self.resume = stem, rng, target, resume
        self.every = float(os.environ.get("RBVK_CHECKPOINT_SECONDS", SAVE_EVERY))
        self.saved_at, self.save_seconds = -np.inf, 0.0

    def _file(self, what: str) -> Path:
        return self.stem.with_name(f"{self.stem.name}.{what}.npz")

    def restore_direct(self):
        """(total, replicates, sh, light errors) saved by this part, the RNG set to
        where it was; None if none."""
        data = self._load("direct")
        if data is None:
            return None
        sh = data["sh"] if data["sh"].ndim else float(data["sh"])
        log.info("resumed: %s: the direct light from the checkpoint", self.stem.name)
        return data["total"], data["replicates"], sh, [tuple(e) for e in json.loads(str(data["light_errors"]))]

    def save_direct(self, direct, light_errors) -> None:
        self._save("direct", total=direct.total, replicates=direct.replicates, sh=np.asarray(direct.sh),
                   light_errors=json.dumps([list(e) for e in light_errors]))

    def restore_iteration(self, t, chains) -> dict | None:
        """Restore the chains, the transport's fill choice and the SH accumulators;
        the round counters and burn-in state, or None if none was saved."""
        data = self._load("iteration")
        if data is None:
            return None
        for c, chain in enumerate(chains):
            chain.last, chain.sum, chain.directions = data["last"][c], data["sum"][c], int(data["directions"][c])
        if "fill_to" in data:
            t._fill_from = (data["fill_to"], data["fill_from"])
        if "sh" in data:
            self.target.sh.upload(self.target.commands, data["sh"])
        state = json.loads(str(data["state"]))
        log.info("resumed: %s: stochastic iteration after %d rounds past the burn-in", self.stem.name, state["rounds"])
        return state

    def save_iteration(self, t, chains, state: dict, force: bool = False) -> None:
        """Save the chains if SAVE_EVERY seconds have passed (or `force`); at most a tenth
        of the bake's time goes to it (a 2048^2 atlas's chains are ~800 MB)."""
        now = time.monotonic()
        if not force and now - self.saved_at < max(self.every, COST_SHARE * self.save_seconds):
            return
        extra = {} if t._fill_from is None else {"fill_to": t._fill_from[0], "fill_from": t._fill_from[1]}
        if self.target.sh is not None:
            extra["sh"] = self.target.sh.read(self.target.commands, np.float32)
        self._save("iteration", last=np.stack([c.last for c in chains]), sum=np.stack([c.sum for c in chains]),
                   directions=np.array([c.directions for c in chains]), state=json.dumps(state), **extra)
        self.saved_at = time.monotonic()
        self.save_seconds = self.saved_at - now

    def _save(self, what: str, **arrays) -> None:
        _write_atomic(self._file(what), lambda f: np.savez(f, rng=json.dumps(self.rng.bit_generator.state), **arrays))

    def _load(self, what: str):
        if not self.resume or not self._file(what).is_file():
            return None
        with np.load(self._file(what), allow_pickle=False) as f:
            data = {k: f[k] for k in f.files}
        self.rng.bit_generator.state = json.loads(str(data["rng"]))
        return data


def _write_atomic(path: Path, write) -> None:
    """`write(file)` into a temporary name, then renamed to `path`."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        with open(tmp, "wb") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
