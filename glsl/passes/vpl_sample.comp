#version 450
#extension GL_GOOGLE_include_directive : require
// GPU VPL sampling, step 2: VPL k draws u = hash(k, seed) in [0, 1), takes the first
// texel whose prefix sum exceeds u W (binary search; that texel's weight is > 0) and
// becomes a VPL there with flux Phi_texel W / (N w_texel) and normal.w = w_texel / area
// (reflected exitance, for MIS). No VPL when W = 0 (flux 0).
#include "generated/layouts.glsl"
#include "vpl_sample.glsl"

layout(local_size_x = 64) in;
layout(set = 0, binding = VPL_SAMPLE_BINDING_SAMPLE_POSITION, rgba32f) uniform readonly image2D s_sample_position;
layout(set = 0, binding = VPL_SAMPLE_BINDING_SAMPLE_NORMAL, rgba32f) uniform readonly image2D s_sample_normal;
layout(std430, set = 0, binding = VPL_SAMPLE_BINDING_SAMPLE_VPLS) writeonly buffer SampleVplBuffer {
    Vpl vpls[];
} s_sample_vpls;

void main() {
    uint k = gl_GlobalInvocationID.x, n = u_push.s.texel_count;
    if (k >= u_push.s.vpl_count) return;
    float total = s_sample_cdf.cdf[n - 1u];
    uint slot = u_push.s.vpl_offset + k;
    if (!(total > 0.0)) {
        s_sample_vpls.vpls[slot] = Vpl(vec4(0.0), vec4(0.0, 0.0, 1.0, 0.0), vec4(0.0));
        return;
    }
    float u = float(pcg_hash(k ^ pcg_hash(u_push.s.seed)) >> 8u) * (1.0 / 16777216.0);
    // below W even after rounding: the search always ends on a texel of weight > 0
    float target = min(u * total, uintBitsToFloat(floatBitsToUint(total) - 1u));
    uint lo = 0u, hi = n - 1u;
    while (lo < hi) {  // first i with cdf[i] > target
        uint mid = (lo + hi) / 2u;
        if (s_sample_cdf.cdf[mid] > target) hi = mid; else lo = mid + 1u;
    }
    ivec2 t = sample_texel_xy(lo);
    vec4 flux = imageLoad(s_sample_flux, t);  // w: the texel's surface area
    float w = flux.r + flux.g + flux.b;
    s_sample_vpls.vpls[slot] = Vpl(vec4(imageLoad(s_sample_position, t).xyz, 1.0),
                                   vec4(imageLoad(s_sample_normal, t).xyz, w / flux.w),
                                   vec4(flux.rgb * (total / (float(u_push.s.vpl_count) * w)), 0.0));
}
