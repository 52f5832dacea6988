#version 450
#extension GL_GOOGLE_include_directive : require
// GPU VPL sampling, step 1: inclusive prefix sum of the RSM texel weights, one
// workgroup: each thread sums a contiguous chunk, one thread scans the chunk totals in
// order, then each thread writes offset + its chunk's running partial sums. The chunk
// offsets are computed with exactly the float additions that give each chunk's last
// value, so the sums never decrease across a chunk boundary.
#include "generated/layouts.glsl"
#include "vpl_sample.glsl"

#define GROUP 256
layout(local_size_x = GROUP) in;
shared float totals[GROUP];

void main() {
    uint lid = gl_LocalInvocationIndex, n = u_push.s.texel_count;
    uint chunk = (n + GROUP - 1u) / GROUP, begin = lid * chunk, end = min(begin + chunk, n);
    float sum = 0.0;
    for (uint i = begin; i < end; i++) sum += sample_weight(i);
    totals[lid] = sum;
    barrier();
    if (lid == 0u) {  // exclusive scan, in order (256 additions)
        float offset = 0.0;
        for (uint l = 0u; l < GROUP; l++) {
            float chunk_sum = totals[l];
            totals[l] = offset;
            offset = offset + chunk_sum;
        }
    }
    barrier();
    float offset = totals[lid], partial = 0.0;
    for (uint i = begin; i < end; i++) {
        partial += sample_weight(i);
        s_sample_cdf.cdf[i] = offset + partial;
    }
}
