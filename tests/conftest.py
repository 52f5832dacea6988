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


def _map_source_packages() -> None:
    """Mirror pyproject.toml's package-dir in a checkout: cli/ is rbvk.cli, usd_io/ is
    rbvk.usd_io (the installed package has them in place; the checkout's rbvk/ does not)."""
    import importlib.util

    import rbvk

    for sub in ("usd_io", "cli"):
        name = f"rbvk.{sub}"
        if name in sys.modules or importlib.util.find_spec(name) is not None:
            continue
        spec = importlib.util.spec_from_file_location(
            name, ROOT / sub / "__init__.py", submodule_search_locations=[str(ROOT / sub)])
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        setattr(rbvk, sub, module)
        spec.loader.exec_module(module)


_map_source_packages()
os.environ.setdefault("RBVK_VALIDATION", "1")


def pytest_configure(config):
    config.addinivalue_line("markers", "gpu: needs a Vulkan device (lavapipe counts)")
    np.seterr(all="raise")


@pytest.fixture(scope="session")
def device():
    try:
        from rbvk.vk.device import Device
        from rbvk.vk.errors import RbvkError

        dev = Device(validation=True, features=("tessellationShader", "shaderBufferFloat32AtomicAdd"))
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


@pytest.fixture(scope="session")
def bake_device(device, commands):
    """(device, commands) for the light-map passes, which need float atomics."""
    if "shaderBufferFloat32AtomicAdd" not in device.enabled_features:
        pytest.skip(f"{device.record.name} lacks shaderBufferFloat32AtomicAdd")
    return device, commands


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
