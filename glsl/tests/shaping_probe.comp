#version 450
#extension GL_GOOGLE_include_directive : require
// GPU test of shaping.glsl: one invocation per case.
// Input per case: 3 vec4 = (cos_off_axis, focus, -, -), (focus tint rgb, -), cone.
// Output per case: 1 vec4 = the RGB factor.
#include "generated/layouts.glsl"
#include "shaping.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_INPUT) readonly buffer KernelInput { vec4 data[]; } s_input;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_OUTPUT) writeonly buffer KernelOutput { vec4 data[]; } s_output;
layout(push_constant) uniform Push { uint count; } u_push;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.count) return;
    vec4 a = s_input.data[3u * i], tint = s_input.data[3u * i + 1u], cone = s_input.data[3u * i + 2u];
    s_output.data[i] = vec4(shaping_factor(a.x, a.y, tint.rgb, cone), 0.0);
}
