#version 450
#extension GL_GOOGLE_include_directive : require
// Light probes, gathered along one bundle (glsl/include/light_probe.glsl): the probe
// receives from the fragment just after it along the line (light travelling -d, from
// direction +d) and from the one just before it (light travelling +d, from -d). A
// fragment shows its outgoing radiance (the light-map target's s_radiance: emission
// plus reflected light, the bake's solution) only where the probe sees its front side:
// the fragment ahead when it is front-facing, the one behind when it is back-facing;
// a back side sends nothing (single-sided surfaces) and counts as a back-side sighting.
// No fragment on a side: the DomeLight's radiance from that direction.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"
#include "light_probe.glsl"

layout(local_size_x = 64) in;

// The radiance the probe receives from fragment `node` of its pixel: the fragment's
// texel's outgoing radiance where the probe sees its front side (a fragment ahead that is
// front-facing, one behind that is back-facing: `front_seen` is which facing shows its
// front to the probe), else nothing, and that back side counts in `back_sides`.
vec3 seen_radiance(uint node, ivec2 pixel, bool front_seen, inout uint back_sides) {
    BundleNode n = s_nodes.nodes[node];
    if (((n.prim_facing & FACING_BIT) != 0u) != front_seen) {
        back_sides++;
        return vec3(0.0);
    }
    uint cell;
    return s_radiance.L[texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell)].rgb;
}

void main() {
    uint probe = gl_GlobalInvocationID.x;
    if (probe >= light_probe_count()) return;
    ivec2 pixel;
    float depth;
    if (!light_probe_pixel(probe, pixel, depth)) return;
    vec3 d = BUNDLE.axis_d.xyz;
    // The list runs front to back (increasing depth along d).
    uint behind = NODE_NONE, ahead = imageLoad(s_heads, pixel).x;
    while (ahead != NODE_NONE && s_nodes.nodes[ahead].depth < depth) {
        behind = ahead;
        ahead = s_nodes.nodes[ahead].next;
    }
    uint back_sides = 0u;
    vec3 from_ahead = ahead == NODE_NONE ? dome_radiance(d) : seen_radiance(ahead, pixel, true, back_sides);
    vec3 from_behind = behind == NODE_NONE ? dome_radiance(-d) : seen_radiance(behind, pixel, false, back_sides);
    light_probe_receive(probe, from_ahead, d);
    light_probe_receive(probe, from_behind, -d);
    atomicAdd(s_light_probe_counts.c[2u * probe], 2u);
    atomicAdd(s_light_probe_counts.c[2u * probe + 1u], back_sides);
}
