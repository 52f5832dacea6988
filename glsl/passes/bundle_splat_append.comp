#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect ray-bundle tracing: append every covered pixel's fragment to its list (as
// bundle_append.glsl does for a triangle's; counted always, written below node_capacity).
// Overlapping discs of one triangle give a pixel the same fragment (same plane, same
// pixel: the same depth) several times; the one whose triangle was the last appended at
// that pixel is skipped. The points are sorted by triangle, so repeats mostly follow each
// other; those that do not (another triangle's fragment in between) stay, and the walk
// orders the copies side by side. So the lists are shorter than the count pass says
// (an upper bound: the node buffer never overflows).
#include "bundle_splat.glsl"

layout(set = SPLAT_SET, binding = SPLAT_BINDING_SPLAT_LAST, r32ui) uniform coherent uimage2D s_splat_last;

void splat_emit(ivec2 local, ivec2 pixel, float depth, uint prim_facing) {
    if (imageAtomicExchange(s_splat_last, local, prim_facing) == prim_facing) return;
    uint index = atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
    if (index >= BUNDLE.node_capacity) return;
    uint previous = imageAtomicExchange(s_heads, local, index);
    s_nodes.nodes[index] = BundleNode(depth, prim_facing, previous);
}
