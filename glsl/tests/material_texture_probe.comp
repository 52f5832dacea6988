#version 450
#extension GL_GOOGLE_include_directive : require
// GPU test of material_texture.glsl: one invocation per lookup.
// Input: vec4 header (lookups, first record vec4, first texel vec4, -), then per lookup
// vec4 (s, t, record index as float bits, -), records (4 vec4 each, MaterialTexture's
// bytes), texels. Output per lookup: vec4 (rgb, 0).
#include "generated/layouts.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_INPUT) readonly buffer KernelInput { vec4 data[]; } s_input;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_OUTPUT) writeonly buffer KernelOutput { vec4 data[]; } s_output;
layout(push_constant) uniform Push { uint count; } u_push;

vec4 material_texel(uint i) {
    return s_input.data[floatBitsToUint(s_input.data[0].z) + i];
}

MaterialTexture material_record(uint i) {
    uint base = floatBitsToUint(s_input.data[0].y) + 4u * i;
    uvec4 a = floatBitsToUint(s_input.data[base]);
    uvec4 b = floatBitsToUint(s_input.data[base + 1u]);
    return MaterialTexture(a.x, a.y, a.z, int(a.w), b.x, b.y, b.z, b.w, s_input.data[base + 2u], s_input.data[base + 3u]);
}

#include "material_texture.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.count) return;
    vec4 q = s_input.data[1u + i];
    s_output.data[i] = vec4(material_texture(floatBitsToUint(q.z), q.xy), 0.0);
}
