#version 450
#extension GL_GOOGLE_include_directive : require
// GPU test of tessellation.glsl: one invocation per case.
// Input per case: 8 vec4 = p0, p1, p2, n0, n1, n2, (b, alpha), (height, scale, -, -).
// Output per case: 2 vec4 = phong point, displaced phong point.
#include "generated/layouts.glsl"
#include "tessellation.glsl"

layout(local_size_x = 64) in;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_INPUT) readonly buffer KernelInput { vec4 data[]; } s_input;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_OUTPUT) writeonly buffer KernelOutput { vec4 data[]; } s_output;
layout(push_constant) uniform Push { uint count; } u_push;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.count) return;
    vec4 v[8];
    for (int k = 0; k < 8; k++) v[k] = s_input.data[8u * i + uint(k)];
    vec3 p = phong_tessellate(v[0].xyz, v[1].xyz, v[2].xyz, v[3].xyz, v[4].xyz, v[5].xyz, v[6].xyz, v[6].w);
    vec3 n = normalize(v[6].x * v[3].xyz + v[6].y * v[4].xyz + v[6].z * v[5].xyz);
    s_output.data[2u * i] = vec4(p, 0.0);
    s_output.data[2u * i + 1u] = vec4(displace(p, n, v[7].x, v[7].y), 0.0);
}
