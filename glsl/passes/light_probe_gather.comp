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
    vec3 from_ahead = dome_radiance(d), from_behind = dome_radiance(-d);
    if (ahead != NODE_NONE) {
        BundleNode n = s_nodes.nodes[ahead];
        uint cell;
        uint texel = texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell);
        bool front = (n.prim_facing & FACING_BIT) != 0u;
        from_ahead = front ? s_radiance.L[texel].rgb : vec3(0.0);
        back_sides += front ? 0u : 1u;
    }
    if (behind != NODE_NONE) {
        BundleNode n = s_nodes.nodes[behind];
        uint cell;
        uint texel = texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell);
        bool front = (n.prim_facing & FACING_BIT) != 0u;
        from_behind = front ? vec3(0.0) : s_radiance.L[texel].rgb;
        back_sides += front ? 1u : 0u;
    }
    light_probe_receive(probe, from_ahead, d);
    light_probe_receive(probe, from_behind, -d);
    atomicAdd(s_light_probe_counts.c[2u * probe], 2u);
    atomicAdd(s_light_probe_counts.c[2u * probe + 1u], back_sides);
}
