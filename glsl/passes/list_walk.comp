#version 450
#extension GL_GOOGLE_include_directive : require
// Walk every pixel's list: for each node find the nearest node in front of it (towards
// the ray origin) and behind it in (depth, triangle id) order, then relink the list
// front to back (head = nearest to the ray origin).
// Cost per pixel: O(k^2) node reads for a list of k nodes (each node scans its list).
// On lavapipe this beat an O(k^2) insertion sort in private arrays by 5x at k ~ 5
// (dynamically indexed arrays spill there), and it has no length limit.
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

// Longest list in this workgroup: one global atomic per group instead of per pixel
// (a per-pixel atomicMax on one address serialises the whole pass on lavapipe).
shared uint g_group_max;

bool before(float da, uint pa, float db, uint pb) {
    return da < db || (da == db && pa < pb);
}

// Walks one pixel's list; returns its length.
uint walk_pixel(ivec2 pixel) {
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return 0u;
    uint head = imageLoad(s_heads, pixel).x;
    if (head == NODE_NONE) return 0u;

    uint count = 0u;
    uint first = NODE_NONE;
    for (uint a = head; a != NODE_NONE; a = s_nodes.nodes[a].next) {
        float da = s_nodes.nodes[a].depth;
        uint pa = s_nodes.nodes[a].prim_facing & PRIM_MASK;
        uint front = NODE_NONE, behind = NODE_NONE;
        float df = 0.0, db = 0.0;
        uint pf = 0u, pb = 0u;
        for (uint b = head; b != NODE_NONE; b = s_nodes.nodes[b].next) {
            float d = s_nodes.nodes[b].depth;
            uint p = s_nodes.nodes[b].prim_facing & PRIM_MASK;
            if (before(d, p, da, pa)) {
                if (front == NODE_NONE || before(df, pf, d, p)) { front = b; df = d; pf = p; }
            } else if (before(da, pa, d, p)) {
                if (behind == NODE_NONE || before(d, p, db, pb)) { behind = b; db = d; pb = p; }
            }
        }
        s_neighbours.n[a] = NodeNeighbours(front, behind);
        if (front == NODE_NONE) first = a;
        count++;
    }
    // Relink only after every node is placed: relinking while scanning would change the
    // list being scanned.
    for (uint a = first; a != NODE_NONE; a = s_neighbours.n[a].behind) {
        s_nodes.nodes[a].next = s_neighbours.n[a].behind;
    }
    imageStore(s_heads, pixel, uvec4(first));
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


