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
// Compiled twice: passes/radiance_exchange.comp (irradiance) and
// passes/radiance_exchange_sh.comp (with the SH accumulators), by LIGHTMAP_SH.
#ifndef RBVK_RADIANCE_EXCHANGE_GLSL
#define RBVK_RADIANCE_EXCHANGE_GLSL
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

// A back-facing fragment's front side looks along +d and receives `incoming` from ahead.
void receive_from_ahead(uint texel, vec3 incoming, vec3 d) {
    receive(texel, incoming);
    receive_sh(texel, incoming, d, sh_sample_weight(dot(texel_normal(texel), d)));
}

// The waiting group of coincident back-facing fragments receives `incoming`: its first
// member's texel is at hand; the rare further members are found again along the list.
void flush_waiting(uint first_texel, bool first_deposits, uint first_node, uint count, vec3 incoming, ivec2 pixel,
                   vec3 d) {
    if (first_deposits) receive_from_ahead(first_texel, incoming, d);
    uint node = first_node;
    for (uint k = 1u; k < count; k++) {
        node = s_nodes.nodes[node].next;
        BundleNode n = s_nodes.nodes[node];
        uint cell;
        uint texel = texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell);
        if (cell_deposits(texel, cell)) receive_from_ahead(texel, incoming, d);
    }
}

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return;
    uint node = imageLoad(s_heads, pixel).x;
    if (node == NODE_NONE) return;
    g_chain = slot_chain();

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
    uint wait_node = NODE_NONE, wait_count = 0u, wait_texel = 0u;
    bool wait_deposits = false;
    while (true) {
        // one step past the last fragment, so the waiting group has one place to be served
        bool end = node == NODE_NONE;
        BundleNode n = s_nodes.nodes[end ? 0u : node];
        bool front = !end && (n.prim_facing & FACING_BIT) != 0u;
        uint cell = 0u, texel = 0u;
        if (!end) texel = texel_cell_of(n.prim_facing & PRIM_MASK, ray_point(pixel, n.depth), cell);
        // fragments of a texel's cut-off part (light-leak fix) receive nothing but still
        // pass on their texel's radiance
        bool deposits = !end && cell_deposits(texel, cell);
        bool grouped = !first && !end && front == prev_front && abs(n.depth - prev_depth) <= coplanar;
        if (front) {
            // receives from the previous fragment's side that faces +d, or the dome;
            // the light comes from -d
            if (!grouped) front_incoming = first ? dome_behind : (prev_front ? vec3(0.0) : source_radiance(prev_texel));
            if (deposits) {
                receive(texel, front_incoming);
                receive_sh(texel, front_incoming, -d, sh_sample_weight(-dot(texel_normal(texel), d)));
            }
        }
        // The waiting back-facing fragments' front sides look along +d at this fragment's
        // front (its radiance) or past the last one (the dome); at a back side they get
        // nothing, and nothing is deposited.
        if ((front || end) && wait_count > 0u) {
            flush_waiting(wait_texel, wait_deposits, wait_node, wait_count,
                          end ? dome_ahead : source_radiance(texel), pixel, d);
        }
        if (end) break;
        if (front || !grouped) wait_count = 0u;
        if (!front) {
            if (wait_count == 0u) {
                wait_node = node;
                wait_texel = texel;
                wait_deposits = deposits;
            }
            wait_count++;
        }
        prev_front = front;
        prev_texel = texel;
        prev_depth = n.depth;
        first = false;
        node = n.next;
    }
}

#endif
