#version 450
#extension GL_GOOGLE_include_directive : require
// Radiance exchange along one bundle (Hermes et al. 2010; the seed's RADIANCE EXCHANGE):
// walking a pixel's list front to back, consecutive fragments a (in front) and b see
// each other through empty space. A surface receives through its front side only:
//   - b front-facing (its normal points towards a): b receives a's outgoing radiance
//     towards +d, which leaves a's front side only if a is back-facing (else a's back);
//   - a back-facing (normal towards b): a receives b's outgoing radiance towards -d;
//   - the first fragment, if front-facing, and the last, if back-facing, see the dome.
// Back sides emit nothing (single-sided surfaces). Each received sample adds its
// radiance to the receiving texel's accumulator of this direction's half (even/odd
// direction slots), which the host scales by 2 pi a_pixel / (N A_texel): the hit density
// of a bundle on a surface is |cos| / a_pixel, so no cosine appears here, and each line
// serves both +d and -d, so N bundles sample 2N directions.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

const uint MAX_COPLANAR = 8u;  // coincident back-facing fragments one ray serves at once

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return;
    uint node = imageLoad(s_heads, pixel).x;
    if (node == NODE_NONE) return;

    vec3 d = BUNDLE.axis_d.xyz;
    // Light travelling along +d arrives from the dome in direction -d, and vice versa.
    vec3 dome_behind = dome_radiance(-BUNDLE.axis_d.xyz), dome_ahead = dome_radiance(BUNDLE.axis_d.xyz);

    // Coincident surfaces (coplanar faces, z-fighting) must not shadow each other:
    // consecutive fragments of one facing within this depth form a group whose members
    // all receive what the group's outermost member would.
    float coplanar = 0.01 * 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    // The lists are sorted front to back by the walk.
    bool prev_front = false;  // previous fragment's facing
    uint prev_texel = 0u;
    float prev_depth = 0.0;
    bool first = true;
    vec3 front_incoming = vec3(0.0);  // what the current front-facing group receives
    // back-facing group waiting for the fragment behind it (its front sides look along +d)
    uint waiting[MAX_COPLANAR];
    uint waiting_count = 0u;
    while (node != NODE_NONE) {
        BundleNode n = s_nodes.nodes[node];
        bool front = (n.prim_facing & FACING_BIT) != 0u;
        uint cell;
        uint texel = texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell);
        // fragments of a texel's cut-off part (light-leak fix) receive nothing but still
        // pass on their texel's radiance
        bool deposits = cell_deposits(texel, cell);
        bool grouped = !first && front == prev_front && abs(n.depth - prev_depth) <= coplanar;
        if (front) {
            // receives from the previous fragment's side that faces +d, or the dome;
            // the light comes from -d
            if (!grouped) front_incoming = first ? dome_behind : (prev_front ? vec3(0.0) : s_radiance.L[prev_texel].rgb);
            if (deposits) {
                receive(texel, front_incoming);
                receive_sh(texel, front_incoming, -d, sh_sample_weight(-dot(texel_normal(texel), d)));
            }
        }
        if (!(grouped && !front)) {
            // the waiting back-facing fragments' front sides look at this one (+d)
            vec3 incoming = front ? s_radiance.L[texel].rgb : vec3(0.0);
            for (uint k = 0u; k < waiting_count; k++) {
                receive(waiting[k], incoming);
                receive_sh(waiting[k], incoming, d, sh_sample_weight(dot(texel_normal(waiting[k]), d)));
            }
            waiting_count = 0u;
        }
        if (!front && deposits && waiting_count < MAX_COPLANAR) waiting[waiting_count++] = texel;
        prev_front = front;
        prev_texel = texel;
        prev_depth = n.depth;
        first = false;
        node = n.next;
    }
    for (uint k = 0u; k < waiting_count; k++) {
        // the last fragments' front sides see the dome along +d
        receive(waiting[k], dome_ahead);
        receive_sh(waiting[k], dome_ahead, d, sh_sample_weight(dot(texel_normal(waiting[k]), d)));
    }
}
