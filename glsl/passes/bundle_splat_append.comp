#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect ray-bundle tracing: append every covered pixel's fragment to its list (as
// bundle_append.glsl does for a triangle's; counted always, written below node_capacity).
#include "bundle_splat.glsl"

void splat_emit(ivec2 local, ivec2 pixel, float depth, uint prim_facing) {
    uint index = atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
    if (index >= BUNDLE.node_capacity) return;
    uint previous = imageAtomicExchange(s_heads, local, index);
    s_nodes.nodes[index] = BundleNode(depth, prim_facing, previous);
}
