"""IES profiles for passes that shade several lights: one host-visible storage buffer of
profile tables (`rbvk.passes.area_light.ies_table` each), read by
`glsl/include/ies_tables.glsl` at each profile's first float.

The dynamic renderer's direct light (FRAME binding s_ies_profiles: every IES light of the
frame, a point sample naming its profile by base + 1 in its shaping row) and its
reflective shadow maps (s_rsm_ies: the one light drawn) use it. A bound descriptor must be
valid, so the buffer exists (one header of zeros) while no light has a profile."""
from __future__ import annotations

import numpy as np

from ..layouts import CONSTANTS, IES_PROFILE_HEADER
from ..vk import buffer as buf
from ..vk.buffer import Buffer

assert IES_PROFILE_HEADER.size == 4 * CONSTANTS["IES_HEAD_FLOATS"]


def pack_tables(tables: list[np.ndarray]) -> np.ndarray:
    """The float32 contents of one buffer holding `tables` in turn (table i's base, its
    first float, is the sum of the lengths before it); one header of zeros for none."""
    if not tables:
        return np.zeros(CONSTANTS["IES_HEAD_FLOATS"], np.float32)
    return np.concatenate(tables).astype(np.float32)


class IesTables:
    """The buffer (`buffer`) and what it holds. `update(values)` writes new contents; it
    returns True when the buffer was replaced by a larger one (the caller writes its
    descriptors again). Contents change only when a light's profile does: the device is
    waited on before a rewrite, since a frame in flight may still read the old ones."""

    def __init__(self, device, name: str):
        self.device, self.name = device, name
        self.values = pack_tables([])
        self.buffer = Buffer(device, self.values.nbytes, buf.STORAGE, name, host=True)
        self.buffer.write(self.values)

    def update(self, values: np.ndarray) -> bool:
        values = np.ascontiguousarray(values, np.float32)
        if values.shape == self.values.shape and np.array_equal(values, self.values):
            return False
        self.device.wait_idle()
        grown = values.nbytes > self.buffer.size
        if grown:
            self.buffer.destroy()
            self.buffer = Buffer(self.device, values.nbytes, buf.STORAGE, self.name, host=True)
        self.buffer.write(values)
        self.values = values
        return grown

    def destroy(self) -> None:
        if self.buffer is not None:
            self.buffer.destroy()
            self.buffer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
