"""Device selection as a pure function: no GPU needed."""
from __future__ import annotations

import pytest

from rbvk.vk.errors import DeviceSelectionError
from rbvk.vk.selection import CPU, DISCRETE, INTEGRATED, DeviceRecord, Requirements, select_device

GOOD_LIMITS = {"maxStorageBufferRange": 1 << 27, "maxFramebufferWidth": 16384}


def record(index, name, kind, api=(1, 3, 0), features=("fragmentStoresAndAtomics",), limits=None, family=0,
           driver=""):
    return DeviceRecord(index, name, kind, api, driver, 0, frozenset(features), dict(limits or GOOD_LIMITS), family)


LAVAPIPE = record(0, "llvmpipe (LLVM 15.0.6, 256 bits)", CPU, driver="llvmpipe")
H100 = record(1, "NVIDIA H100 80GB HBM3", DISCRETE, limits={**GOOD_LIMITS, "maxStorageBufferRange": 1 << 32})
IGPU = record(2, "Intel(R) UHD", INTEGRATED)


def test_default_is_lavapipe():
    sel = select_device([H100, LAVAPIPE, IGPU], Requirements())
    assert sel.chosen is LAVAPIPE
    assert "lavapipe" in sel.why
    assert set(sel.rejections) == {"[1] NVIDIA H100 80GB HBM3", "[2] Intel(R) UHD"}
    assert all("not chosen" in r[0] for r in sel.rejections.values())


def test_without_lavapipe_the_discrete_gpu_wins():
    assert select_device([IGPU, H100], Requirements()).chosen is H100


@pytest.mark.parametrize("wanted", ["1", "h100", "NVIDIA"])
def test_requested_by_index_or_name(wanted):
    sel = select_device([LAVAPIPE, H100], Requirements(), wanted)
    assert sel.chosen is H100
    assert "not the requested device" in sel.rejections["[0] llvmpipe (LLVM 15.0.6, 256 bits)"][0]


def test_every_rejection_is_explained():
    old = record(0, "old", DISCRETE, api=(1, 0, 61))
    no_atomics = record(1, "no atomics", DISCRETE, features=())
    tiny = record(2, "tiny", DISCRETE, limits={"maxStorageBufferRange": 1 << 16, "maxFramebufferWidth": 256})
    no_queue = record(3, "compute only", DISCRETE, family=None)
    with pytest.raises(DeviceSelectionError) as err:
        select_device([old, no_atomics, tiny, no_queue], Requirements())
    r = err.value.rejections
    assert "Vulkan 1.0.61 < required 1.1" in r["[0] old"][0]
    assert r["[1] no atomics"] == ["feature fragmentStoresAndAtomics not supported"]
    assert len(r["[2] tiny"]) == 2 and all("limit" in x for x in r["[2] tiny"])
    assert "no queue family" in r["[3] compute only"][0]
    text = str(err.value)
    for name in ("old", "no atomics", "tiny", "compute only"):
        assert name in text


def test_a_requested_but_unsuitable_device_says_both():
    req = Requirements(features=frozenset({"fragmentStoresAndAtomics", "tessellationShader"}))
    with pytest.raises(DeviceSelectionError) as err:
        select_device([LAVAPIPE, H100], req, "h100")
    assert "feature tessellationShader not supported" in err.value.rejections["[1] NVIDIA H100 80GB HBM3"]


def test_no_devices_at_all():
    with pytest.raises(DeviceSelectionError, match="no Vulkan physical devices"):
        select_device([], Requirements())
