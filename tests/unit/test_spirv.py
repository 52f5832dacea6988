"""Tests for rbvk.spirv against real glslang output."""

from __future__ import annotations

import shutil
import struct
import subprocess
from pathlib import Path

import pytest

from rbvk.spirv import Reflection, reflect

GLSLANG = shutil.which("glslangValidator")
pytestmark = pytest.mark.skipif(GLSLANG is None, reason="glslangValidator not on PATH")

COMPUTE = """#version 450
layout(local_size_x = 8, local_size_y = 8, local_size_z = 1) in;

struct Node { float depth; uint prim; uint next; };

layout(std140, set = 0, binding = 0) uniform Params {
    mat4 view;
    vec4 color;
    uvec2 size;
    float scale;
} params;

layout(std430, set = 0, binding = 1) buffer Nodes {
    uint count;
    Node nodes[];
} node_buf;

layout(set = 0, binding = 3, r32ui) uniform uimage2D heads;

layout(push_constant) uniform Push { uint frame; vec2 jitter; } pc;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    uint i = atomicAdd(node_buf.count, 1u);
    node_buf.nodes[i] = Node(params.scale * pc.jitter.x, pc.frame, params.size.x);
    imageAtomicExchange(heads, p, i);
}
"""

VERTEX = """#version 450
layout(set = 0, binding = 0) uniform Camera { mat4 view_proj; mat3x4 normal; } camera;
layout(location = 0) in vec3 position;
layout(location = 0) out vec2 uv;
void main() {
    uv = position.xy;
    gl_Position = camera.view_proj * vec4(position, 1.0);
}
"""

FRAGMENT = """#version 450
layout(set = 1, binding = 0) uniform sampler2D albedo;
layout(set = 1, binding = 1) uniform texture2D layers[4];
layout(set = 1, binding = 2) uniform sampler nearest;
layout(set = 1, binding = 3) uniform sampler2DArrayShadow shadow;
layout(location = 0) in vec2 uv;
layout(location = 0) out vec4 color;
void main() {
    color = texture(albedo, uv) + texture(sampler2D(layers[1], nearest), uv)
          + texture(shadow, vec4(uv, 0.0, 0.5));
}
"""

OLD_STYLE_SSBO = """#version 450
layout(local_size_x = 64) in;
layout(std430, set = 2, binding = 5) buffer Data { float values[]; } data;
void main() { data.values[gl_GlobalInvocationID.x] *= 2.0; }
"""


def compile_glsl(tmp_path: Path, source: str, stage: str, env: str = "vulkan1.1") -> bytes:
    src = tmp_path / f"shader.{stage}"
    out = tmp_path / f"shader.{stage}.spv"
    src.write_text(source)
    result = subprocess.run(
        [GLSLANG, "-V", "--target-env", env, "-S", stage, "-o", str(out), str(src)],
        check=False, capture_output=True, text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return out.read_bytes()


@pytest.fixture
def compute(tmp_path: Path) -> Reflection:
    return reflect(compile_glsl(tmp_path, COMPUTE, "comp"))


def resources_by_name(refl: Reflection) -> dict[str, tuple]:
    return {r.name: (r.storage_class, r.set, r.binding, r.descriptor_kind, r.type_name)
            for r in refl.resources}


def test_compute_resources(compute: Reflection) -> None:
    assert compute.execution_models == ["GLCompute"]
    assert compute.local_size() == (8, 8, 1)
    assert resources_by_name(compute) == {
        "params": ("Uniform", 0, 0, "uniform_buffer", "Params"),
        "node_buf": ("StorageBuffer", 0, 1, "storage_buffer", "Nodes"),
        "heads": ("UniformConstant", 0, 3, "storage_image", "uimage2D"),
        "pc": ("PushConstant", None, None, "push_constant", "Push"),
    }


def test_std430_runtime_array_of_struct(compute: Reflection) -> None:
    assert compute.struct_layout("Nodes") == [("count", 0), ("nodes", 4)]
    assert compute.runtime_array_stride("Nodes") == 12
    assert compute.runtime_array_stride("node_buf") == 12  # variable name works too
    node = compute.member_struct_name("Nodes", 1)
    assert node == "Node"
    assert compute.struct_layout(node) == [("depth", 0), ("prim", 4), ("next", 8)]
    assert compute.member_struct_name("Nodes", 0) is None
    members = compute.structs["Node"].members
    assert [compute.type_name(m.type_id) for m in members] == ["float", "uint", "uint"]
    assert compute.type_name(compute.structs["Nodes"].members[1].type_id) == "Node[]"
    assert 12 in compute.array_strides.values()


def test_std140_and_push_constant_layouts(compute: Reflection) -> None:
    assert compute.struct_layout("Params") == [
        ("view", 0), ("color", 64), ("size", 80), ("scale", 88)]
    params = compute.structs["Params"].members
    assert [compute.type_name(m.type_id) for m in params] == ["mat4", "vec4", "uvec2", "float"]
    assert compute.runtime_array_stride("Params") is None
    assert compute.struct_layout("Push") == [("frame", 0), ("jitter", 8)]


def test_vertex_fragment_pair(tmp_path: Path) -> None:
    vert = reflect(compile_glsl(tmp_path, VERTEX, "vert"))
    frag = reflect(compile_glsl(tmp_path, FRAGMENT, "frag"))
    assert vert.execution_models == ["Vertex"]
    assert frag.execution_models == ["Fragment"]
    assert vert.local_size() is None
    assert resources_by_name(vert) == {"camera": ("Uniform", 0, 0, "uniform_buffer", "Camera")}
    camera = vert.structs["Camera"].members
    assert [vert.type_name(m.type_id) for m in camera] == ["mat4", "mat3x4"]
    assert resources_by_name(frag) == {
        "albedo": ("UniformConstant", 1, 0, "combined_image_sampler", "sampler2D"),
        "layers": ("UniformConstant", 1, 1, "sampled_image", "texture2D"),
        "nearest": ("UniformConstant", 1, 2, "sampler", "sampler"),
        "shadow": ("UniformConstant", 1, 3, "combined_image_sampler", "sampler2DArrayShadow"),
    }
    assert frag.resource("layers").count == 4
    assert frag.resource("albedo").count == 1


def test_old_style_buffer_block_is_storage_buffer(tmp_path: Path) -> None:
    refl = reflect(compile_glsl(tmp_path, OLD_STYLE_SSBO, "comp", env="vulkan1.0"))
    (data,) = refl.resources
    assert (data.storage_class, data.descriptor_kind, data.set, data.binding) == (
        "Uniform", "storage_buffer", 2, 5)
    assert refl.runtime_array_stride("Data") == 4
    assert refl.local_size() == (64, 1, 1)


def test_struct_under_two_layouts_gets_distinct_keys(tmp_path: Path) -> None:
    source = """#version 450
layout(local_size_x = 1) in;
struct Item { float w; vec2 uv[2]; };
struct Same { uint a; uint b; };
layout(std140, binding = 0) uniform U { Item items[2]; Same same; } u;
layout(std430, binding = 1) buffer B { Item items[]; } b;
layout(std430, binding = 2) buffer C { Same same; } c;
void main() { b.items[0] = u.items[1]; c.same = u.same; }
"""
    refl = reflect(compile_glsl(tmp_path, source, "comp"))
    std140 = refl.member_struct_name("U", 0)
    std430 = refl.member_struct_name("B", 0)
    assert {std140, std430} == {"Item", "Item#2"}
    assert refl.struct_layout(std140) == [("w", 0), ("uv", 16)]
    assert refl.struct_layout(std430) == [("w", 0), ("uv", 8)]
    assert refl.runtime_array_stride("B") == 24
    assert refl.type_name(refl.structs["U"].members[0].type_id) == f"{std140}[2]"
    assert refl.structs[std430].name == "Item"
    # Copies whose layout is identical keep the plain name.
    assert refl.member_struct_name("U", 1) == refl.member_struct_name("C", 0) == "Same"
    assert "Same#2" not in refl.structs


def test_big_endian_module_reflects_identically(tmp_path: Path) -> None:
    spv = compile_glsl(tmp_path, COMPUTE, "comp")
    swapped = struct.pack(f">{len(spv) // 4}I", *struct.unpack(f"<{len(spv) // 4}I", spv))
    assert reflect(swapped).resources == reflect(spv).resources
    assert reflect(swapped).struct_layout("Node") == [("depth", 0), ("prim", 4), ("next", 8)]


def test_rejects_non_spirv() -> None:
    with pytest.raises(ValueError, match="magic"):
        reflect(b"\0" * 20)
    with pytest.raises(ValueError):
        reflect(b"\x03\x02\x23")
