"""rbvk/layouts.py: std430/std140 rules on the CPU, and the generated GLSL header."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk import layouts as L


def test_std430_offsets_follow_base_alignment():
    # float at 0, uvec2 aligned to 8, vec4 to 16, then scalars packed; size rounded to 16.
    assert L.LAYOUT_PROBE.offsets() == [0, 8, 16, 32, 36]
    assert L.LAYOUT_PROBE.size == 48
    assert L.LAYOUT_PROBE.dtype.itemsize == 48


def test_bundle_node_is_twelve_bytes():
    """12-byte nodes as in the measured probe (std430 struct of three scalars: stride 12)."""
    assert L.BUNDLE_NODE.size == 12 and L.BUNDLE_NODE.offsets() == [0, 4, 8]


def test_std140_struct_rounds_to_vec4():
    assert L.BUNDLE_PARAMS.rule == "std140"
    assert L.BUNDLE_PARAMS.size % 16 == 0
    assert L.BUNDLE_PARAMS.offsets()[:4] == [0, 16, 32, 48]


@pytest.mark.parametrize("struct", L.STRUCTS, ids=lambda s: s.name)
def test_dtype_agrees_with_offsets(struct):
    dt = struct.dtype
    assert [dt.fields[f.name][1] for f in struct.fields] == struct.offsets()
    assert dt.itemsize == struct.size
    assert struct.zeros(3).nbytes == 3 * struct.size


def test_header_declares_everything_once():
    header = L.glsl_header()
    for s in L.STRUCTS:
        assert header.count(f"struct {s.name} {{") == 1
    for table in L.BINDING_TABLES:
        for b in table.bindings:
            assert f"_BINDING_{b.name.split('_', 1)[1].upper()} {b.binding}\n" in header
    numbers = [(t.name, b.binding) for t in L.BINDING_TABLES for b in t.bindings]
    assert len(numbers) == len(set(numbers)), "two bindings share a number in one table"


def test_vec3_is_refused():
    """vec3's 16-byte alignment with 12-byte size is the classic host/GLSL mismatch."""
    with pytest.raises(KeyError):
        L.Struct("Bad", (L.Field("p", "vec3"),)).offsets()
