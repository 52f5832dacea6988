"""RBVK_VALIDATION=sync turns synchronization validation on: the layer then reports a
hazard that plain validation lets pass (two fills of one buffer with no barrier between).

Each case runs in its own process: the instance's validation features are fixed at
creation, and the session `device` fixture has its own.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

HAZARD = """
import sys
sys.path.insert(0, sys.argv[1])
import tests.conftest  # noqa: F401 - the checkout's package mapping
import vulkan as vk
from rbvk.vk import debug
from rbvk.vk.buffer import TRANSFER_DST, Buffer
from rbvk.vk.commands import CommandPool
from rbvk.vk.device import Device

with Device(validation=True) as device, CommandPool(device, "hazard") as pool, \\
        Buffer(device, 256, TRANSFER_DST, "hazard/buffer") as buffer:
    with pool.one_shot("hazard/fills") as cmd:
        vk.vkCmdFillBuffer(cmd, buffer.handle, 0, 256, 1)
        vk.vkCmdFillBuffer(cmd, buffer.handle, 0, 256, 2)  # write after write, no barrier
print("MESSAGES", len(debug.take_messages()), [m.text[:80] for m in debug.messages])
"""


def _messages(mode: str) -> str:
    env = {**os.environ, "RBVK_VALIDATION": mode}
    done = subprocess.run([sys.executable, "-c", HAZARD, str(ROOT)], env=env, capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


@pytest.mark.gpu
def test_sync_validation_reports_a_hazard_plain_validation_does_not():
    pytest.importorskip("vulkan")
    plain = _messages("1")
    assert "MESSAGES 0" in plain, plain
    synced = _messages("sync")
    assert "MESSAGES 0" not in synced and "SYNC-HAZARD-WRITE-AFTER-WRITE" in synced, synced
