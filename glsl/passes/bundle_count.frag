#version 450
#extension GL_GOOGLE_include_directive : require
// Counting pass: fragments per block of 2^block_shift pixels, so the host sizes the node
// buffer from a count and plans tiles that each fit one storage-buffer binding.
#include "bundle.glsl"
#include "bundle_fragment.glsl"

layout(std430, set = 0, binding = BUNDLE_BINDING_BLOCK_COUNTS) buffer BlockCountBuffer {
    uint counts[];
} s_block_counts;

void main() {
    uvec2 pixel = uvec2(gl_FragCoord.xy) + uvec2(u_push.tile.x0, u_push.tile.y0);
    uvec2 block = pixel >> BUNDLE.block_shift;
    atomicAdd(s_block_counts.counts[block.y * BUNDLE.blocks_per_row + block.x], 1u);
}
