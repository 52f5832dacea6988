"""The compiled SPIR-V agrees with rbvk/layouts.py, and the GPU writes what numpy reads."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk import layouts as L
from rbvk.shaders import SPV_DIR
from rbvk.spirv import reflect

SPV_FILES = sorted(SPV_DIR.rglob("*.spv"))
ENTRIES = {b.name: b for t in L.BINDING_TABLES for b in t.bindings}
SETS = {b.name: t.set for t in L.BINDING_TABLES for b in t.bindings}
STRUCTS = {s.name: s for s in L.STRUCTS}


def test_shaders_are_built():
    assert len(SPV_FILES) >= 10, "run build_shaders.py"


@pytest.mark.parametrize("path", SPV_FILES, ids=lambda p: str(p.relative_to(SPV_DIR)))
def test_bindings_and_struct_layouts_match_the_tables(path):
    refl = reflect(path.read_bytes())
    for res in refl.resources:
        if res.storage_class == "PushConstant":
            continue
        assert res.name in ENTRIES, f"{path.name}: {res.name} has no entry in rbvk/layouts.py"
        entry = ENTRIES[res.name]
        assert (res.set, res.binding) == (SETS[res.name], entry.binding), f"{res.name} bound at {res.set}.{res.binding}"
        assert res.descriptor_kind == entry.kind, f"{res.name}: {res.descriptor_kind} != {entry.kind}"
        if entry.block:
            assert res.type_name.split("#")[0] == entry.block
        if entry.element is not None:
            element_key = refl.member_struct_name(res.type_name, 0)
            assert element_key is not None and element_key.split("#")[0] == entry.element.name
            layout = refl.struct_layout(element_key)
            assert layout == list(zip([f.name for f in entry.element.fields], entry.element.offsets())), res.name
            stride = refl.runtime_array_stride(res.type_name)
            if stride is not None:
                assert stride == entry.element.size, f"{res.name}: array stride {stride} != {entry.element.size}"
    # Every struct of ours laid out in memory (push constants included) has our offsets;
    # copies without Offset decorations are function-local values, not memory layouts.
    for key, struct in refl.structs.items():
        ours = STRUCTS.get(key.split("#")[0])
        if ours is not None and all(m.offset is not None for m in struct.members):
            assert refl.struct_layout(key) == list(zip([f.name for f in ours.fields], ours.offsets())), key


def test_every_binding_is_used_by_some_shader():
    used = {res.name for p in SPV_FILES for res in reflect(p.read_bytes()).resources}
    assert set(ENTRIES) <= used, f"bindings no shader declares: {set(ENTRIES) - used}"


@pytest.mark.gpu
def test_gpu_writes_every_field_where_numpy_reads_it(device, commands):
    import vulkan as vk

    from rbvk.vk import buffer as buf
    from rbvk.vk.buffer import Buffer
    from rbvk.vk.descriptors import DescriptorSet, DescriptorSetLayout
    from rbvk.vk.pipeline import ComputePipeline, PipelineLayout

    dtype = np.dtype([("probes", L.LAYOUT_PROBE.dtype, 4), ("nodes", L.BUNDLE_NODE.dtype, 4),
                      ("planes", L.TEXEL_PLANE.dtype, 4)])
    with DescriptorSetLayout(device, L.PROBE_BINDINGS) as set_layout, \
            PipelineLayout(device, [set_layout], 0, "probe/layout") as layout, \
            ComputePipeline(device, layout, "tests/layout_probe.comp") as pipeline, \
            DescriptorSet(set_layout, "probe/set") as dset, \
            Buffer(device, dtype.itemsize, buf.STORAGE | buf.TRANSFER_SRC, "probe/buffer") as out:
        dset.write("s_probe", out)
        with commands.one_shot("probe") as cmd:
            pipeline.bind(cmd)
            layout.bind(cmd, vk.VK_PIPELINE_BIND_POINT_COMPUTE, dset)
            vk.vkCmdDispatch(cmd, 1, 1, 1)
            barrier = vk.VkMemoryBarrier(srcAccessMask=vk.VK_ACCESS_SHADER_WRITE_BIT,
                                         dstAccessMask=vk.VK_ACCESS_TRANSFER_READ_BIT)
            vk.vkCmdPipelineBarrier(cmd, vk.VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT, vk.VK_PIPELINE_STAGE_TRANSFER_BIT,
                                    0, 1, [barrier], 0, None, 0, None)
        got = out.read(commands, dtype, 1)[0]
    i = np.arange(4)
    np.testing.assert_array_equal(got["probes"]["f"], i + 0.5)
    np.testing.assert_array_equal(got["probes"]["u2"], np.stack([10 + i, 20 + i], 1))
    np.testing.assert_array_equal(got["probes"]["v4"], np.stack([i, i + 1, i + 2, i + 3], 1))
    np.testing.assert_array_equal(got["probes"]["i"], -i - 1)
    np.testing.assert_array_equal(got["probes"]["u"], 30 + i)
    np.testing.assert_array_equal(got["nodes"]["depth"], i * 0.25)
    np.testing.assert_array_equal(got["nodes"]["prim_facing"], L.CONSTANTS["FACING_BIT"] | i)
    np.testing.assert_array_equal(got["nodes"]["next"], 100 + i)
    np.testing.assert_array_equal(got["planes"]["origin"], np.stack([i, i + 1, i + 2, 200 + i], 1))
    np.testing.assert_array_equal(got["planes"]["grad_x"], np.stack([-i, -i, -i, 300 + i], 1))
    np.testing.assert_array_equal(got["planes"]["grad_y"], np.stack([i * 0.5, i * 0.5, i * 0.5, 0 * i], 1))
