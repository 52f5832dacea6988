#version 450
#extension GL_GOOGLE_include_directive : require
// Append this fragment to its pixel's linked list (Yang et al. 2010).
// The counter counts every fragment; only those below node_capacity are written, so an
// overflow is detected by the host (appended > capacity) and never writes out of bounds.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "bundle_fragment.glsl"

void main() {
    uint index = atomicAdd(s_counters.c.appended, 1u);
    if (index >= u_params.p.node_capacity) {
        return;
    }
    uint previous = imageAtomicExchange(s_heads, ivec2(gl_FragCoord.xy), index);
    uint facing = gl_FrontFacing ? FACING_BIT : 0u;
    s_nodes.nodes[index] = BundleNode(v_depth, (v_prim & PRIM_MASK) | facing, previous);
}
