#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect ray-bundle tracing, counting pass: fragments per block (bundle_count.frag's job).
#include "bundle_splat.glsl"

layout(std430, set = 0, binding = BUNDLE_BINDING_BLOCK_COUNTS) buffer BlockCountBuffer {
    uint counts[];
} s_block_counts;

void splat_emit(ivec2 local, ivec2 pixel, vec2 st, float depth, uint prim_facing) {
    uvec2 block = uvec2(pixel) >> BUNDLE.block_shift;
    atomicAdd(s_block_counts.counts[block.y * BUNDLE.blocks_per_row + block.x], 1u);
}
