// GPU VPL sampling from a reflective shadow map (the host version is rbvk/render/gi/vpl.py):
// texel weight w = rgb sum of its flux; the scan writes the inclusive prefix sum of w,
// each VPL draws u, finds the first texel whose prefix exceeds u W by binary search and
// carries that texel's flux x W / (N w).
#ifndef RBVK_VPL_SAMPLE_GLSL
#define RBVK_VPL_SAMPLE_GLSL

layout(push_constant) uniform VplSamplePushBlock { VplSamplePush s; } u_push;
layout(set = 0, binding = VPL_SAMPLE_BINDING_SAMPLE_FLUX, rgba32f) uniform readonly image2D s_sample_flux;
layout(std430, set = 0, binding = VPL_SAMPLE_BINDING_SAMPLE_CDF) buffer SampleCdfBuffer {
    float cdf[];  // [texel] inclusive prefix sum of the weights
} s_sample_cdf;

ivec2 sample_texel_xy(uint i) {
    return ivec2(i % u_push.s.width, i / u_push.s.width);
}

float sample_weight(uint i) {
    vec3 f = imageLoad(s_sample_flux, sample_texel_xy(i)).rgb;
    return f.r + f.g + f.b;
}

// PCG hash (O'Neill 2014, the RXS-M-XS output of one LCG step); vpl.py mirrors it.
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

#endif
