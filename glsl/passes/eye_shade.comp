#version 450
#extension GL_GOOGLE_include_directive : require
// The eye half of the bidirectional estimator: per G-buffer point x, the one-bounce
// irradiance its K eye directions bring, each weighted by its MIS weight against the VPL
// strategy (rbvk/render/gi/mis.py):
//   E_eye(x) = (1 / K) sum_k w_eye(y_k) L_o(y_k) cos_x / p_w,  L_o(y) = albedo(y) / pi E_direct(y),
// p_w the solid-angle density of one direction at x (1 / (2 pi): a uniform bundle
// direction d used as +d or -d, whichever x faces). Densities in area measure at y:
//   q_eye = K p_w cos_y / |x y|^2           (the atlas' normal.w holds cos_y / |x y|^2)
//   q_vpl = m |albedo(y) E_direct(y)| / W   (m: VPLs x's interleave class gathers; W the
//           VPLs' total flux, N x the rgb sum of any VPL's, as the sampler makes them equal)
// exactly the two densities the gather weighs its VPL connections with, so the weights of
// a path sum to one. Where there are no VPLs (W = 0) the eye strategy takes all.
// With multi-bounce eye paths (`bounce_light`), each path's light of bounces 2..K
// (glsl/passes/eye_bounce.comp, in exitance units like albedo x E_direct) is added with
// weight 1: no other strategy samples those paths.
#include "generated/layouts.glsl"
#include "mis.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(push_constant) uniform EyeShadePushBlock { EyeShadePush s; } u_push;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_VPLS) readonly buffer IsmVplBuffer { Vpl vpls[]; } s_ism_vpls;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_POSITION, rgba32f) uniform readonly image2D s_eye_position;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_NORMAL, rgba32f) uniform readonly image2D s_eye_normal;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_ALBEDO, rgba32f) uniform readonly image2D s_eye_albedo;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_DIRECT, rgba32f) uniform readonly image2D s_eye_direct;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_IRRADIANCE, rgba32f) uniform writeonly image2D s_eye_irradiance;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_GATHERED, rgba32f) uniform image2D s_eye_gathered;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_BOUNCE_RADIANCE, rgba32f) uniform readonly image2D s_eye_bounce_radiance;

const float PI = 3.14159265358979;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = ivec2(u_push.s.width, u_push.s.height);
    if (p.x >= size.x || p.y >= size.y) return;
    uint n = u_push.s.interleave, stride = n * n, total = u_push.s.vpl_count;
    uint k = uint(p.x) % n + n * (uint(p.y) % n);
    uint members = total > k ? (total - k + stride - 1u) / stride : 0u;
    float flux_total = 0.0;
    if (total > 0u) {
        vec4 f = s_ism_vpls.vpls[0].flux;
        flux_total = float(total) * (f.r + f.g + f.b);
    }
    float q_eye_scale = float(u_push.s.directions) * u_push.s.direction_pdf;
    float per_sample = 1.0 / (float(u_push.s.directions) * u_push.s.direction_pdf);
    vec3 e = vec3(0.0);
    for (uint j = 0u; j < u_push.s.directions; j++) {
        ivec2 q = p + size * ivec2(j % u_push.s.columns, j / u_push.s.columns);
        vec4 y = imageLoad(s_eye_position, q);
        if (y.w == 0.0) continue;
        vec3 exitance = imageLoad(s_eye_albedo, q).rgb * imageLoad(s_eye_direct, q).rgb;
        float weight = 1.0;
        if (u_push.s.mis != 0u) {
            float q_vpl = flux_total > 0.0 ? float(members) * (exitance.r + exitance.g + exitance.b) / flux_total : 0.0;
            weight = mis_weight(q_eye_scale * imageLoad(s_eye_normal, q).w, q_vpl, u_push.s.mis_beta);
        }
        vec3 longer = u_push.s.bounce_light != 0u ? imageLoad(s_eye_bounce_radiance, q).rgb : vec3(0.0);
        e += (exitance * weight + longer) * (y.w / PI);
    }
    e *= per_sample;
    imageStore(s_eye_irradiance, p, vec4(e, 1.0));
    if (u_push.s.add_to_gathered != 0u) {
        imageStore(s_eye_gathered, p, imageLoad(s_eye_gathered, p) + vec4(e, 0.0));
    }
}
