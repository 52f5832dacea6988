#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect shadow map visibility of (point, VPL) pairs: what the gather's lookup
// returns, for tests and debugging.
#include "generated/layouts.glsl"
#include "ism.glsl"

layout(local_size_x = 64) in;
layout(push_constant) uniform IsmPushBlock { IsmPush s; } u_push;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_QUERIES) readonly buffer IsmQueryBuffer {
    vec4 q[];  // [2 query] point (xyz, centre-relative), VPL index (w, as uint bits); [2 query + 1] normal
} s_ism_queries;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_VISIBLE) writeonly buffer IsmVisibleBuffer {
    float visible[];
} s_ism_visible;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= u_push.s.query_count) return;
    vec4 q = s_ism_queries.q[2u * i];
    vec3 n = s_ism_queries.q[2u * i + 1u].xyz;
    s_ism_visible.visible[i] = ism_visibility(floatBitsToUint(q.w), q.xyz, n, u_push.s.map_size, u_push.s.bias,
                                              u_push.s.slope_bias);
}
