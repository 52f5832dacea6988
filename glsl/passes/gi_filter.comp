#version 450
#extension GL_GOOGLE_include_directive : require
// Geometry-aware filter that removes the interleave pattern: each pixel averages the
// gathered irradiance of the n x n window around it (shifted to stay inside the frame,
// so the window always holds every class once), weighting neighbour q by
// max(n_p . n_q, 0)^normal_power * exp(-((p_q - p_p) . n_p / plane_scale)^2) (same
// surface), then outgoing radiance = albedo / pi * E.
#include "generated/layouts.glsl"
#include "gather.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = GATHER_SET, binding = GATHER_BINDING_GBUFFER_POSITION) uniform sampler2D u_gbuffer_position;
layout(set = GATHER_SET, binding = GATHER_BINDING_GBUFFER_NORMAL) uniform sampler2D u_gbuffer_normal;
layout(set = GATHER_SET, binding = GATHER_BINDING_GBUFFER_ALBEDO) uniform sampler2D u_gbuffer_albedo;
layout(set = GATHER_SET, binding = GATHER_BINDING_GATHERED, rgba32f) uniform readonly image2D s_gathered;
layout(set = GATHER_SET, binding = GATHER_BINDING_INDIRECT, rgba32f) uniform writeonly image2D s_indirect;

const float PI = 3.14159265358979;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = ivec2(u_push.s.width, u_push.s.height);
    if (p.x >= size.x || p.y >= size.y) return;
    vec4 xp = texelFetch(u_gbuffer_position, p, 0);
    if (xp.w == 0.0) {
        imageStore(s_indirect, p, vec4(0.0));
        return;
    }
    vec3 np = texelFetch(u_gbuffer_normal, p, 0).xyz;
    int n = int(u_push.s.interleave);
    ivec2 start = clamp(p - n / 2, ivec2(0), max(size - n, ivec2(0)));
    ivec2 stop = min(start + n, size);
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    for (int y = start.y; y < stop.y; y++) {
        for (int x = start.x; x < stop.x; x++) {
            ivec2 q = ivec2(x, y);
            vec4 xq = texelFetch(u_gbuffer_position, q, 0);
            if (xq.w == 0.0) continue;
            vec3 nq = texelFetch(u_gbuffer_normal, q, 0).xyz;
            float off_plane = dot(xq.xyz - xp.xyz, np) / u_push.s.plane_scale;
            float w = pow(max(dot(np, nq), 0.0), u_push.s.normal_power) * exp(-off_plane * off_plane);
            sum += w * imageLoad(s_gathered, q).rgb;
            weight += w;
        }
    }
    vec3 albedo = texelFetch(u_gbuffer_albedo, p, 0).rgb;
    imageStore(s_indirect, p, vec4(albedo / PI * sum / max(weight, 1e-30), 1.0));
}
