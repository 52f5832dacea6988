#version 450
#extension GL_GOOGLE_include_directive : require
// VPL gather over the split G-buffer: the irradiance at each surface point from its
// class's VPLs, E = (M / m) sum_j Phi_j cos_j cos_x / (pi d^2) V_ism(j, x), M VPLs of
// which the class has m (n = 1: every pixel, every VPL). No clamp: the singularity next
// to a VPL is left to the estimator that combines this one with others (MIS). The
// result goes straight back to the pixel's frame position (the split is undone here).
// With mis_eye_density > 0 each connection is weighted by the VPL strategy's MIS weight
// against the ray-bundle eye strategy (rbvk/render/gi/mis.py): q_vpl = m p_vpl(y) with
// m the class's VPL count and p_vpl = exitance / W (normal.w over N x the VPL's rgb flux),
// q_eye = (directions x p_w) |cos_y| / d^2. The eye strategy then owns what is left.
#include "generated/layouts.glsl"
#include "ism.glsl"
#include "gather.glsl"
#include "mis.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = GATHER_SET, binding = GATHER_BINDING_SPLIT_POSITION, rgba32f) uniform readonly image2D s_split_position;
layout(set = GATHER_SET, binding = GATHER_BINDING_SPLIT_NORMAL, rgba32f) uniform readonly image2D s_split_normal;
layout(set = GATHER_SET, binding = GATHER_BINDING_GATHERED, rgba32f) uniform writeonly image2D s_gathered;

const float PI = 3.14159265358979;

void main() {
    uvec2 q = gl_GlobalInvocationID.xy;
    uint k;
    uvec2 p = gather_pixel_of(q, k);
    uint n = u_push.s.interleave;
    if (q.x >= n * gather_block_size().x || q.y >= n * gather_block_size().y) return;
    if (p.x >= u_push.s.width || p.y >= u_push.s.height) return;
    vec4 x = imageLoad(s_split_position, ivec2(q));
    if (x.w == 0.0) {
        imageStore(s_gathered, ivec2(p), vec4(0.0));
        return;
    }
    vec3 nx = imageLoad(s_split_normal, ivec2(q)).xyz;
    uint stride = n * n, total = u_push.s.vpl_count;
    uint members = total > k ? (total - k + stride - 1u) / stride : 0u;
    vec3 e = vec3(0.0);
    for (uint j = k; j < total; j += stride) {
        Vpl v = s_ism_vpls.vpls[j];
        vec3 d = x.xyz - v.position.xyz;
        float d2 = dot(d, d);
        if (!(d2 > 0.0)) continue;  // the receiver is the VPL's own point: it lies in its plane, cos_j = 0
        vec3 w = d * inversesqrt(d2);
        float cos_j = dot(v.normal.xyz, w), cos_x = -dot(nx, w);
        if (cos_j <= 0.0 || cos_x <= 0.0) continue;
        float visible = ism_visibility(j, x.xyz, nx, u_push.s.ism_size, u_push.s.ism_bias, u_push.s.ism_slope_bias);
        float weight = 1.0;
        if (u_push.s.mis_eye_density > 0.0) {
            float q_vpl = float(members) / float(total) * v.normal.w / (v.flux.r + v.flux.g + v.flux.b);
            float q_eye = u_push.s.mis_eye_density * cos_j / d2;
            weight = mis_weight(q_vpl, q_eye, u_push.s.mis_beta);
        }
        e += v.flux.rgb * (weight * visible * cos_j * cos_x / (PI * d2));
    }
    float scale = members > 0u ? float(total) / float(members) : 0.0;
    imageStore(s_gathered, ivec2(p), vec4(e * scale, 1.0));
}
