#version 450
#extension GL_GOOGLE_include_directive : require
// Walk every pixel's list: sort it front to back in (depth, triangle id) order (head =
// nearest to the ray origin) and record each node's neighbours along the ray.
// The sort is an insertion sort of the linked list in place: each node is taken off the
// unsorted list and linked into the sorted one, at its tail or head at once (a list
// appended in depth order, either way round), else after a scan from the head. Cost per
// pixel: k node reads for a list already in order, about k^2 / 4 for a random one; the
// earlier walk read k^2 nodes always (each node scanned its whole list). Sorting in
// private arrays instead was 5x slower on lavapipe at k ~ 5 (dynamically indexed arrays
// spill there); this has no length limit.
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

// Longest list in this workgroup: one global atomic per group instead of per pixel
// (a per-pixel atomicMax on one address serialises the whole pass on lavapipe).
shared uint g_group_max;

bool before(float da, uint pa, float db, uint pb) {
    return da < db || (da == db && pa < pb);
}

// Sorts one pixel's list and writes its neighbours; returns its length.
uint walk_pixel(ivec2 pixel) {
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return 0u;
    uint node = imageLoad(s_heads, pixel).x;
    if (node == NODE_NONE) return 0u;

    // the sorted list so far: its head and tail, with their keys
    uint head = node, tail = node;
    BundleNode first = s_nodes.nodes[node];
    float head_depth = first.depth, tail_depth = first.depth;
    uint head_prim = first.prim_facing & PRIM_MASK, tail_prim = head_prim;
    uint count = 1u;
    node = first.next;
    s_nodes.nodes[head].next = NODE_NONE;
    while (node != NODE_NONE) {
        BundleNode n = s_nodes.nodes[node];
        uint rest = n.next, prim = n.prim_facing & PRIM_MASK;
        if (!before(n.depth, prim, tail_depth, tail_prim)) {  // at or behind the tail: append
            s_nodes.nodes[tail].next = node;
            s_nodes.nodes[node].next = NODE_NONE;
            tail = node;
            tail_depth = n.depth;
            tail_prim = prim;
        } else if (before(n.depth, prim, head_depth, head_prim)) {  // in front of the head
            s_nodes.nodes[node].next = head;
            head = node;
            head_depth = n.depth;
            head_prim = prim;
        } else {  // strictly between: after the last node not behind it
            uint at = head;
            uint after = s_nodes.nodes[at].next;
            while (true) {
                BundleNode m = s_nodes.nodes[after];
                if (before(n.depth, prim, m.depth, m.prim_facing & PRIM_MASK)) break;
                at = after;
                after = m.next;
            }
            s_nodes.nodes[node].next = after;
            s_nodes.nodes[at].next = node;
        }
        count++;
        node = rest;
    }
    imageStore(s_heads, pixel, uvec4(head));
    return count;
}

void main() {
    if (gl_LocalInvocationIndex == 0u) g_group_max = 0u;
    barrier();
    uint count = walk_pixel(ivec2(gl_GlobalInvocationID.xy));
    atomicMax(g_group_max, count);
    barrier();
    if (gl_LocalInvocationIndex == 0u && g_group_max > 0u) atomicMax(s_counters.c[u_push.tile.slot].max_list, g_group_max);
}


