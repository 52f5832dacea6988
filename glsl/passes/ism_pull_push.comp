#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect shadow maps, step 2: pull-push hole filling (Marroquim et al. 2007, as ISMs
// use it), one workgroup per map, the whole pyramid in shared memory. Pull: each coarser
// texel is the mean of its non-empty children; push: an empty texel takes its parent's
// value, coarse to fine, so holes between splats close at the scale of their size.
#include "generated/layouts.glsl"
#include "ism.glsl"

#define ISM_MAX_SIZE 64
#define ISM_PYRAMID 5461  // 64^2 + 32^2 + ... + 1
#define GROUP 256

layout(local_size_x = GROUP) in;
layout(push_constant) uniform IsmPushBlock { IsmPush s; } u_push;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_SPLAT) readonly buffer IsmSplatBuffer {
    uint bits[];
} s_ism_splat;

shared float pyramid[ISM_PYRAMID];

void main() {
    uint size = u_push.s.map_size, lid = gl_LocalInvocationIndex;
    uint base = gl_WorkGroupID.x * size * size;
    for (uint i = lid; i < size * size; i += GROUP) pyramid[i] = uintBitsToFloat(s_ism_splat.bits[base + i]);
    barrier();
    uint offset = 0u, edge = size;
    while (edge > 1u) {  // pull
        uint coarse = edge / 2u, next = offset + edge * edge;
        for (uint i = lid; i < coarse * coarse; i += GROUP) {
            uvec2 c = uvec2(i % coarse, i / coarse);
            float sum = 0.0, count = 0.0;
            for (uint k = 0u; k < 4u; k++) {
                float d = pyramid[offset + (2u * c.y + (k >> 1u)) * edge + 2u * c.x + (k & 1u)];
                if (!isinf(d)) { sum += d; count += 1.0; }
            }
            pyramid[next + i] = count > 0.0 ? sum / count : ISM_EMPTY;
        }
        barrier();
        offset = next;
        edge = coarse;
    }
    while (edge < size) {  // push
        uint fine = 2u * edge, fine_offset = offset - fine * fine;
        for (uint i = lid; i < fine * fine; i += GROUP) {
            if (isinf(pyramid[fine_offset + i])) {
                pyramid[fine_offset + i] = pyramid[offset + (i / fine / 2u) * edge + (i % fine) / 2u];
            }
        }
        barrier();
        offset = fine_offset;
        edge = fine;
    }
    for (uint i = lid; i < size * size; i += GROUP) s_ism_depth.d[base + i] = pyramid[i];
}
