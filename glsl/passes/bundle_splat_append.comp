#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect ray-bundle tracing: append every covered pixel's fragment to its list (as
// bundle_append.glsl does for a triangle's; counted always, written below node_capacity).
// Overlapping discs of one surface give a pixel the same fragment several times: the
// same depth for one triangle, nearly the same for its neighbours. A fragment is skipped
// when the last one splatted at its pixel (s_splat_last) faces the ray the same way and
// its plane meets the pixel's ray within SPLAT_MERGE_PIXELS bundle pixels of this depth
// (surface splatting's depth-epsilon merge: one surface, one node). The points are sorted
// by triangle, so repeats mostly follow each other; those that do not (another surface
// splatted in between) stay, and the walk orders the copies side by side. So the lists are
// shorter than the count pass says (an upper bound: the node buffer never overflows).
#include "bundle_splat.glsl"

layout(set = SPLAT_SET, binding = SPLAT_BINDING_SPLAT_LAST, r32ui) uniform coherent uimage2D s_splat_last;

void splat_emit(ivec2 local, ivec2 pixel, vec2 st, float depth, uint prim_facing) {
    uint last = imageAtomicExchange(s_splat_last, local, prim_facing);
    if (last == prim_facing) return;
    if (last != NODE_NONE && (last & FACING_BIT) == (prim_facing & FACING_BIT)) {
        float merge = float(SPLAT_MERGE_PIXELS) * 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
        if (abs(plane_depth(last & PRIM_MASK, st) - depth) <= merge) return;
    }
    uint index = atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
    if (index >= BUNDLE.node_capacity) return;
    uint previous = imageAtomicExchange(s_heads, local, index);
    s_nodes.nodes[index] = BundleNode(depth, prim_facing, previous);
}
