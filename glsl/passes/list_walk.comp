#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_arithmetic : require
#extension GL_KHR_shader_subgroup_basic : require
// Walk every pixel's list: sort it front to back in (depth, triangle id) order (head =
// nearest to the ray origin), relinking its nodes in place.
// A list of up to SORT_REGISTERS nodes (nearly every list of a real scene) is read into
// registers and sorted by a fixed sorting network: no branch depends on the keys, so
// neighbouring pixels run in lock step (lavapipe's SIMD lanes, a GPU's warp) and no
// node is read twice. Longer lists are insertion-sorted as linked lists in place (tail
// and head at once, else a scan from the head: about k^2 / 4 node reads). Indexing the
// registers only by constants keeps them registers: dynamically indexed private arrays
// spill on lavapipe, where an insertion sort in them was 5x slower than a list scan.
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;


bool before(float da, uint pa, float db, uint pb) {
    return da < db || (da == db && pa < pb);
}

// Insertion sort of the linked list at `node`, in place; returns the sorted head and adds
// the nodes after the first to `count`.
uint insertion_sorted(uint node, inout uint count) {
    uint head = node, tail = node;
    BundleNode first = s_nodes.nodes[node];
    float head_depth = first.depth, tail_depth = first.depth;
    uint head_prim = first.prim_facing & PRIM_MASK, tail_prim = head_prim;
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
        node = rest;
        count++;
    }
    return head;
}

#define SORT_REGISTERS 8
float g_depth[SORT_REGISTERS];
uint g_prim[SORT_REGISTERS], g_node[SORT_REGISTERS];

// Reads node `node` into register I (constant), or the empty key (behind everything).
#define LOAD(I) if (node != NODE_NONE) { BundleNode n = s_nodes.nodes[node]; g_depth[I] = n.depth; \
    g_prim[I] = n.prim_facing & PRIM_MASK; g_node[I] = node; node = n.next; count++; } \
    else { g_depth[I] = uintBitsToFloat(0x7f800000u); g_prim[I] = PRIM_MASK; g_node[I] = NODE_NONE; }
// Compare-exchange of registers A < B (constants): the one in front ends in A.
#define CE(A, B) { bool swap = before(g_depth[B], g_prim[B], g_depth[A], g_prim[A]); \
    float d = g_depth[A]; uint p = g_prim[A], q = g_node[A]; \
    g_depth[A] = swap ? g_depth[B] : d; g_prim[A] = swap ? g_prim[B] : p; g_node[A] = swap ? g_node[B] : q; \
    g_depth[B] = swap ? d : g_depth[B]; g_prim[B] = swap ? p : g_prim[B]; g_node[B] = swap ? q : g_node[B]; }
// Links register I's node to register I + 1's (NODE_NONE past the list's end).
#define LINK(I) if (I < count) s_nodes.nodes[g_node[I]].next = g_node[I + 1];

// Sorts one pixel's list; returns its length.
uint walk_pixel(ivec2 pixel) {
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return 0u;
    uint head = imageLoad(s_heads, pixel).x;
    if (head == NODE_NONE) return 0u;

    uint node = head, count = 0u;
    LOAD(0) LOAD(1) LOAD(2) LOAD(3) LOAD(4) LOAD(5) LOAD(6) LOAD(7)
    if (node == NODE_NONE) {
        // Batcher's odd-even merge sort of 8 (19 comparators), the padding behind every node
        CE(0, 1) CE(2, 3) CE(4, 5) CE(6, 7) CE(0, 2) CE(1, 3) CE(4, 6) CE(5, 7) CE(1, 2) CE(5, 6)
        CE(0, 4) CE(3, 7) CE(1, 5) CE(2, 6) CE(1, 4) CE(3, 6) CE(2, 4) CE(3, 5) CE(3, 4)
        LINK(0) LINK(1) LINK(2) LINK(3) LINK(4) LINK(5) LINK(6)
        if (count == uint(SORT_REGISTERS)) s_nodes.nodes[g_node[SORT_REGISTERS - 1]].next = NODE_NONE;
        head = g_node[0];
    } else {
        count = 1u;  // the head; insertion_sorted counts the rest as it sorts them
        head = insertion_sorted(head, count);
    }
    imageStore(s_heads, pixel, uvec4(head));
    return count;
}

void main() {
    uint count = walk_pixel(ivec2(gl_GlobalInvocationID.xy));
    // The longest list: one global atomic per subgroup (a per-pixel atomicMax on one
    // address serialises the pass on lavapipe; a workgroup's shared maximum needs two
    // barriers, which cost lavapipe as much as the sort). RayBundleTracer checks the
    // device has subgroup arithmetic.
    uint longest = subgroupMax(count);
    if (subgroupElect() && longest > 0u) atomicMax(s_counters.c[u_push.tile.slot].max_list, longest);
}
