"""RBVK_MEMORY_LIMIT: allocations past it fail as the driver's would (OutOfDeviceMemory),
leave nothing behind, and the ray-bundle lists that do not fit are traced in tiles with
the same fragments as one pass: none dropped."""
from __future__ import annotations

import logging

import numpy as np
import pytest

from rbvk.bundle.directions import bundle_directions
from rbvk.vk.errors import OutOfDeviceMemory, RbvkError
from tests.reference.raycast import random_scene

NODE_BYTES = 24  # a node (12 B) and its neighbours (12 B)


@pytest.mark.parametrize("text, value", [("4096", 4096), ("64M", 64 << 20), ("1.5k", 1536), ("2G", 2 << 30)])
def test_the_limit_reads_bytes_with_a_suffix(monkeypatch, text, value):
    from rbvk.vk.memory import memory_limit

    monkeypatch.setenv("RBVK_MEMORY_LIMIT", text)
    assert memory_limit() == value


@pytest.mark.parametrize("text", ["0", "-5", "lots", "12Q"])
def test_a_bad_limit_is_a_clear_error(monkeypatch, text):
    from rbvk.vk.memory import memory_limit

    monkeypatch.setenv("RBVK_MEMORY_LIMIT", text)
    with pytest.raises(RbvkError, match=f"RBVK_MEMORY_LIMIT='{text}': not a number of bytes > 0"):
        memory_limit()


@pytest.mark.gpu
def test_an_allocation_past_the_limit_fails_and_leaves_nothing(device, monkeypatch):
    from rbvk.vk import buffer as buf
    from rbvk.vk.buffer import Buffer
    from rbvk.vk.image import SAMPLED, Image
    from rbvk.vk.memory import Allocation
    from rbvk.vk.resource import LIVE

    import vulkan as vk

    before, live, children = dict(LIVE), Allocation.live_bytes, len(device.live_children())
    monkeypatch.setenv("RBVK_MEMORY_LIMIT", str(live + (1 << 20)))
    with Buffer(device, 1 << 19, buf.STORAGE, "test/fits"):
        with pytest.raises(OutOfDeviceMemory, match=r"vkAllocateMemory\(test/too_big/memory, \d+ bytes\): "
                                                    r"VkErrorOutOfDeviceMemory \(memory budget "):
            Buffer(device, 1 << 20, buf.STORAGE, "test/too_big")
        with pytest.raises(OutOfDeviceMemory):
            Image(device, 1024, 1024, vk.VK_FORMAT_R32G32B32A32_SFLOAT, SAMPLED, "test/too_big_image")
    assert Allocation.live_bytes == live and len(device.live_children()) == children
    assert {k: v for k, v in LIVE.items() if v} == {k: v for k, v in before.items() if v}


@pytest.mark.gpu
def test_released_on_error_frees_what_a_failed_attempt_made(device, monkeypatch):
    from rbvk.vk import buffer as buf
    from rbvk.vk.buffer import Buffer
    from rbvk.vk.memory import Allocation

    live, children = Allocation.live_bytes, len(device.live_children())
    kept = Buffer(device, 4096, buf.STORAGE, "test/kept")
    monkeypatch.setenv("RBVK_MEMORY_LIMIT", str(live + 4096 + 3 * 65536))
    with pytest.raises(OutOfDeviceMemory):
        with device.released_on_error():
            made = [Buffer(device, 65536, buf.STORAGE, f"test/part{i}") for i in range(2)]  # noqa: F841
            Buffer(device, 1 << 20, buf.STORAGE, "test/third")  # a constructor's third buffer fails
    assert kept.alive and Allocation.live_bytes == live + kept.memory.size
    kept.destroy()
    assert len(device.live_children()) == children


def traced_under_limit(device, commands, monkeypatch, tris, dirs, resolution, lists_bytes: int, batch: bool):
    """Per direction (fragments, tiles), and the last direction's lists (per-direction
    path only), of a fresh tracer under a memory limit that leaves `lists_bytes` beside
    the geometry, the tracer's own buffers and one full-resolution head image."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.vk.memory import Allocation
    from tests.gpu.bundle_lists import collect

    with BundleGeometry(device, commands, tris) as geometry, \
            RayBundleTracer(device, geometry, resolution) as tracer:
        heads = resolution * resolution * 4 + 4096  # R^2 uint32, and the image's alignment
        monkeypatch.setenv("RBVK_MEMORY_LIMIT", str(Allocation.live_bytes + heads + lists_bytes))
        try:
            if batch:
                stats, last = tracer.trace_batch(dirs), None
            else:
                last = [collect(tracer, d) for d in dirs][-1]
                stats = tracer.stats[-len(dirs):]
        finally:
            monkeypatch.delenv("RBVK_MEMORY_LIMIT")
        return [(s.fragments, s.tiles) for s in stats], last


@pytest.mark.gpu
@pytest.mark.parametrize("batch", [False, True], ids=["per_direction", "batch"])
def test_lists_that_do_not_fit_are_traced_in_tiles_with_every_fragment(device, commands, monkeypatch, caplog,
                                                                       batch):
    from tests.gpu.bundle_lists import trace_gpu

    tris = random_scene(np.random.default_rng(31), 300, size=0.4)
    dirs = bundle_directions(3, 7)
    one_pass = [trace_gpu(device, commands, tris, d, 128) for d in dirs]
    fullest = max(b.depth.size for b in one_pass)
    # room for a third of the fullest direction's lists (read-back staging included)
    with caplog.at_level(logging.WARNING, logger="rbvk.bundle"):
        got, last = traced_under_limit(device, commands, monkeypatch, tris, dirs, 128, fullest * NODE_BYTES // 3,
                                       batch)
    assert [f for f, _ in got] == [b.depth.size for b in one_pass], "no fragment dropped"
    assert max(t for _, t in got) >= 3, got
    assert any("device memory: the bundle lists of" in r.getMessage() and "traced in tiles" in r.getMessage()
               for r in caplog.records), [r.getMessage() for r in caplog.records]
    if last is not None:
        for field in ("x", "y", "tri_id", "front_facing"):
            assert np.array_equal(getattr(last, field), getattr(one_pass[-1], field)), field


@pytest.mark.gpu
def test_lists_that_fit_nowhere_are_a_clear_error(device, commands, monkeypatch):
    tris = random_scene(np.random.default_rng(32), 300, size=0.4)
    with pytest.raises(RbvkError, match="out of device memory"):
        # 4 KiB beside what the tracer holds: not even a 16 x 16 tile's lists
        traced_under_limit(device, commands, monkeypatch, tris, bundle_directions(1, 7), 128, -128 * 128 * 4, False)
