"""Test-suite set-up: validation layers on, any validation message fails the test.

GPU tests take the session `device` fixture (lavapipe by default, or RBVK_DEVICE) and
are skipped, with the reason, only where no Vulkan device exists at all.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # tests.reference.* and the rbvk sources in a plain checkout
os.environ.setdefault("RBVK_VALIDATION", "1")


def pytest_configure(config):
    config.addinivalue_line("markers", "gpu: needs a Vulkan device (lavapipe counts)")
    np.seterr(all="raise")


@pytest.fixture(scope="session")
def device():
    try:
        from rbvk.vk.device import Device
        from rbvk.vk.errors import RbvkError

        dev = Device(validation=True, features=("tessellationShader",))
    except (ImportError, OSError) as exc:
        pytest.skip(f"no Vulkan: {exc}")
    except RbvkError as exc:
        if os.environ.get("RBVK_REQUIRE_GPU_TESTS"):
            raise
        pytest.skip(f"no usable Vulkan device: {exc}")
    yield dev
    dev.destroy()
    from rbvk.vk import debug

    leftover = debug.take_messages()
    assert not leftover, f"validation messages at device teardown: {leftover}"


@pytest.fixture(scope="session")
def commands(device):
    from rbvk.vk.commands import CommandPool

    pool = CommandPool(device, "tests/commands")
    yield pool
    pool.destroy()


@pytest.fixture(autouse=True)
def no_validation_messages():
    """Fail the test if the validation layers reported any warning or error during it."""
    try:
        from rbvk.vk import debug
    except ImportError:  # no vulkan package: pure-Python tests still run
        yield
        return
    debug.take_messages()
    yield
    found = debug.take_messages()
    assert not found, "validation layer reported:\n" + "\n".join(f"{m.severity}: {m.text}" for m in found)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)
