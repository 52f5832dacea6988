#version 450
#extension GL_GOOGLE_include_directive : require
// GPU test of ies.glsl: one invocation per direction.
// Input: the profile head (3 vec4, IesProfileHeader's), the light's axis (vec4), the
// table (floats, padded to whole vec4), then one vec4 per direction (xyz, unit, world).
// Output per direction: vec4 (factor, 0, 0, 0).
#include "generated/layouts.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_INPUT) readonly buffer KernelInput { vec4 data[]; } s_input;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_OUTPUT) writeonly buffer KernelOutput { vec4 data[]; } s_output;
layout(push_constant) uniform Push { uint count; uint first_direction; } u_push;

IesProfileHeader ies_header() {
    return IesProfileHeader(s_input.data[0], s_input.data[1], floatBitsToUint(s_input.data[2]));
}

float ies_data(uint i) {
    uint k = 16u + i;  // after the head and the axis
    return s_input.data[k / 4u][k % 4u];
}

#include "ies.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.count) return;
    vec3 w = s_input.data[u_push.first_direction + i].xyz;
    s_output.data[i] = vec4(ies_factor(w, s_input.data[3].xyz), 0.0, 0.0, 0.0);
}
