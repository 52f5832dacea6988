"""Helpers shared by the USD loaders (meshes, lights, materials).

* :class:`SceneError`: the one exception every loader raises, listing every problem
  found as ``file: prim path: attribute: what is wrong`` lines, all at once.
* :func:`open_stage`: a path or an open ``Usd.Stage`` -> ``(stage, file)``, with clear
  messages for missing, unreadable or malformed files.
* :class:`Problems`: collects errors and warnings in that line format.
* :func:`stage_units`: ``metersPerUnit`` (with the usual warning when it is not
  authored) and ``upAxis``.
* :func:`resolve_time`, :func:`gf_matrix`, :func:`as_numbers`, :func:`asset_path`: small
  conversions.
"""
from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from rbvk.vk.errors import RbvkError

__all__ = ["SceneError", "Problems", "open_stage", "tf_message", "gf_matrix", "stage_units",
           "resolve_time", "as_numbers", "asset_path"]


class SceneError(RbvkError):
    """The scene cannot be used; ``problems`` holds one ``file: prim: attribute: what`` line each."""

    def __init__(self, message: str, problems: list[str] | tuple[str, ...] = ()):
        self.problems = list(problems)
        super().__init__("\n".join([message] + [f"  {p}" for p in self.problems]))


def open_stage(path):
    """``(stage, file)`` for a path or an already open ``Usd.Stage`` (read-only use)."""
    from pxr import Tf, Usd

    if isinstance(path, Usd.Stage):
        return path, path.GetRootLayer().identifier
    file = os.fspath(path)
    p = Path(file)
    if not p.exists():
        raise SceneError(f"{file}: no such file")
    if not p.is_file():
        raise SceneError(f"{file}: not a file")
    if not os.access(p, os.R_OK):
        raise SceneError(f"{file}: not readable (permission denied)")
    try:
        stage = Usd.Stage.Open(file)
    except Tf.ErrorException as exc:
        raise SceneError(f"{file}: cannot open as a USD stage: {tf_message(exc)}") from None
    if stage is None:
        raise SceneError(f"{file}: cannot open as a USD stage")
    return stage, file


def tf_message(exc: Exception) -> str:
    """The quoted messages of a Tf.ErrorException, without C++ file and line noise."""
    text = str(exc)
    # Each error reads: Error in 'function' at line N in file F : 'message'
    found = re.findall(r" in file .*? : '(.*?)'\s*(?=Error in '|\Z)", text, flags=re.S)
    return "; ".join(" ".join(m.split()) for m in found) if found else " ".join(text.split())


def gf_matrix(gf_matrix) -> np.ndarray:
    """A Gf.Matrix4d as a (4, 4) float64 array (row vectors: ``p' = p @ M``)."""
    return np.array(gf_matrix, dtype=np.float64).reshape(4, 4)


def stage_units(stage, file: str, warnings: list[str] | None = None) -> tuple[float, str]:
    """``(metersPerUnit, upAxis)`` of the root layer; appends the usual warning when
    ``metersPerUnit`` is not authored (USD then falls back to 0.01, centimetres); a
    :class:`SceneError` when it is not a finite number > 0, or ``upAxis`` not Y or Z."""
    from pxr import UsdGeom

    mpu = float(UsdGeom.GetStageMetersPerUnit(stage))
    if warnings is not None and not UsdGeom.StageHasAuthoredMetersPerUnit(stage):
        warnings.append(f"{file}: metersPerUnit is not authored; USD's fallback {mpu:g} "
                        "(centimetres) is used")
    up = str(UsdGeom.GetStageUpAxis(stage))
    # USD reads back whatever was authored; every length, and the bake layer (which
    # copies both), need them sane.
    problems = Problems(file)
    if not (np.isfinite(mpu) and mpu > 0):
        problems.error("/", "metersPerUnit", f"{mpu:g}: must be a finite number > 0")
    if up not in ("Y", "Z"):
        problems.error("/", "upAxis", f"{up!r}: must be 'Y' or 'Z'")
    problems.raise_if_errors("the stage metadata")
    return mpu, up


def resolve_time(time):
    """A ``Usd.TimeCode`` from a TimeCode, a number (frame) or None (Default)."""
    from pxr import Usd

    if time is None:
        return Usd.TimeCode.Default()
    if isinstance(time, Usd.TimeCode):
        return time
    return Usd.TimeCode(float(time))


def as_numbers(value, count: int) -> tuple[float, ...] | None:
    """``value`` as ``count`` floats, or None where it is not: an attribute authored with
    the wrong type (a string, token, asset or bool where a number or colour belongs, or
    a vector of the wrong size). Loaders report None as a scene error."""
    if isinstance(value, (str, bool)) or hasattr(value, "resolvedPath"):  # numpy takes "1" and True
        return None
    try:
        flat = np.asarray(value, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        return None
    return tuple(flat.tolist()) if flat.size == count else None


def asset_path(attr, time) -> tuple[str, str, str]:
    """``(authored, resolved, expected)`` for an asset-valued attribute.

    ``resolved`` is the resolver's absolute path ('' when the file cannot be found);
    ``expected`` is where an anchored relative path points (the layer that authored the
    strongest opinion is the anchor), for error messages when ``resolved`` is ''.
    ``authored`` is '' when nothing (or an empty asset) is authored.
    """
    value = attr.Get(time) if attr else None
    if value is None:
        return "", "", ""
    authored = value.path
    if not authored:
        return "", "", ""
    resolved = value.resolvedPath or ""
    expected = resolved
    if not expected:
        try:
            stack = attr.GetPropertyStack(time)
            layer = stack[0].layer if stack else None
            expected = layer.ComputeAbsolutePath(authored) if layer is not None else authored
        except Exception:  # noqa: BLE001 - only used for the message
            expected = authored
    return authored, resolved, expected


class Problems:
    """Collects ``file: prim: attribute: what`` errors and ``file: prim: ...`` warnings."""

    def __init__(self, file: str):
        self.file = file
        self.errors: list[str] = []
        self.warnings: list[str] = []

    def error(self, prim, attribute: str, what: str) -> None:
        self.errors.append(f"{self.file}: {_path(prim)}: {attribute}: {what}")

    def warn(self, prim, what: str, attribute: str | None = None) -> None:
        where = f"{_path(prim)}: {attribute}" if attribute else _path(prim)
        self.warnings.append(f"{self.file}: {where}: {what}")

    def raise_if_errors(self, what: str = "the scene") -> None:
        """Raise one :class:`SceneError` listing every error (duplicates removed)."""
        self.errors = list(dict.fromkeys(self.errors))
        self.warnings = list(dict.fromkeys(self.warnings))
        if self.errors:
            n = len(self.errors)
            raise SceneError(f"{self.file}: {n} problem{'s' if n != 1 else ''} in {what}:", self.errors)


def _path(prim) -> str:
    return str(prim.GetPath()) if hasattr(prim, "GetPath") else str(prim)
