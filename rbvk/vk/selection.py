"""Device selection as a pure function over plain device records.

`select_device` never touches Vulkan: the records are filled from Vulkan queries by
`instance.Instance.device_records()`, and tests feed hand-written records. Every device
that is not chosen gets the reasons why, so `rbvk info` and error messages explain the
choice (after vk-bootstrap's detailed failure reasons).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from .errors import DeviceSelectionError

CPU, INTEGRATED, DISCRETE, VIRTUAL, OTHER = "cpu", "integrated", "discrete", "virtual", "other"


@dataclass(frozen=True)
class DeviceRecord:
    index: int
    name: str
    device_type: str
    api_version: tuple[int, int, int]
    driver: str
    vendor_id: int
    features: frozenset[str]
    limits: dict[str, int | float]
    queue_family: int | None  # first family with graphics + compute, if any
    extensions: frozenset[str] = field(default_factory=frozenset, repr=False)


@dataclass(frozen=True)
class Requirements:
    api_version: tuple[int, int] = (1, 1)
    # Fragment-shader stores and atomics build the per-pixel lists; nothing works without.
    features: frozenset[str] = frozenset({"fragmentStoresAndAtomics"})
    # Only scenes with displacement need tessellation: callers add it when they do.
    min_limits: dict[str, int] = field(
        default_factory=lambda: {"maxStorageBufferRange": 1 << 24, "maxFramebufferWidth": 512}
    )


@dataclass
class Selection:
    chosen: DeviceRecord
    why: str
    rejections: dict[str, list[str]]


def unmet_requirements(rec: DeviceRecord, req: Requirements) -> list[str]:
    """Every requirement `rec` fails, in words."""
    reasons = []
    if rec.api_version[:2] < req.api_version:
        reasons.append(
            f"Vulkan {'.'.join(map(str, rec.api_version))} < required {'.'.join(map(str, req.api_version))}"
        )
    if rec.queue_family is None:
        reasons.append("no queue family with both graphics and compute")
    for feat in sorted(req.features - rec.features):
        reasons.append(f"feature {feat} not supported")
    for limit, minimum in req.min_limits.items():
        have = rec.limits.get(limit, 0)
        if have < minimum:
            reasons.append(f"limit {limit} = {have} < {minimum}")
    return reasons


def _matches(rec: DeviceRecord, wanted: str) -> bool:
    if wanted.isdigit():
        return rec.index == int(wanted)
    return wanted.lower() in rec.name.lower() or wanted.lower() == rec.driver.lower()


def select_device(
    records: list[DeviceRecord], req: Requirements, wanted: str | None = None
) -> Selection:
    """Choose a device.

    `wanted` (from `--device` or `RBVK_DEVICE`) is an index or a case-insensitive part of
    the name or driver; without it the default is lavapipe (the CPU device every machine
    can have, so results are reproducible), else the most capable suitable GPU.
    Raises DeviceSelectionError listing every rejection when nothing qualifies.
    """
    rejections: dict[str, list[str]] = {}
    suitable = []
    for rec in records:
        label = f"[{rec.index}] {rec.name}"
        reasons = unmet_requirements(rec, req)
        if wanted is not None and not _matches(rec, wanted):
            reasons.insert(0, f"not the requested device {wanted!r}")
        if reasons:
            rejections[label] = reasons
        else:
            suitable.append(rec)
    if not records:
        raise DeviceSelectionError("no Vulkan physical devices found (is a driver such as mesa-vulkan-drivers installed?)", {})
    if not suitable:
        what = f"device {wanted!r}" if wanted is not None else "any device"
        raise DeviceSelectionError(f"no suitable Vulkan device for {what}:", rejections)

    if wanted is not None:
        chosen, why = suitable[0], f"requested with {wanted!r}"
    else:
        cpus = [r for r in suitable if r.device_type == CPU]
        if cpus:
            chosen, why = cpus[0], "default: the CPU device (lavapipe); pick another with --device or RBVK_DEVICE"
        else:
            rank = {DISCRETE: 0, INTEGRATED: 1, VIRTUAL: 2, OTHER: 3, CPU: 4}
            chosen = min(suitable, key=lambda r: (rank.get(r.device_type, 9), r.index))
            why = f"no CPU device; best suitable GPU ({chosen.device_type})"
    for rec in suitable:
        if rec is not chosen:
            rejections[f"[{rec.index}] {rec.name}"] = ["suitable, but not chosen: " + (
                "another device was requested" if wanted is not None else "the default prefers lavapipe, then discrete GPUs")]
    return Selection(chosen, why, rejections)
