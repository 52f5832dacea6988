#version 450
#extension GL_GOOGLE_include_directive : require
// mis.glsl on the GPU: weights of both strategies for given (q_vpl, q_eye, beta).
#include "generated/layouts.glsl"
#include "mis.glsl"

layout(local_size_x = 64) in;
layout(push_constant) uniform Push { uint count; } u_push;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_INPUT) readonly buffer KernelInput { vec4 v[]; } s_input;
layout(std430, set = 0, binding = KERNEL_TEST_BINDING_OUTPUT) writeonly buffer KernelOutput { vec4 v[]; } s_output;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.count) return;
    vec4 q = s_input.v[i];  // q_vpl, q_eye, beta, eye sample's (p_w, cos_y, distance) packed below
    vec4 geo = s_input.v[u_push.count + i];
    s_output.v[i] = vec4(mis_weight(q.x, q.y, q.z), mis_weight(q.y, q.x, q.z),
                         mis_eye_area_pdf(geo.x, geo.y, geo.z), 0.0);
}
