#version 450
#extension GL_GOOGLE_include_directive : require
// Light-leak test on one bundle: is a surface point enclosed (inside a closed mesh, or
// under geometry standing on its surface)? The bundle line through the point, looked
// along from the point into its front hemisphere (+d or -d, whichever the normal faces),
// first meets some fragment; a point with open space in front of it sees front faces or
// nothing, an enclosed one sees the back faces of what encloses it. Per point, counts the
// rays tested, the rays whose first fragment is a back face, and those whose back face is
// within BACKFACE_NEAR_PIXELS (the point is just behind a single-sided surface, through
// which a texel straddling it would leak). The point is lifted off
// its surface by 1.5 pixels first (as the distant-light pass does), so its own surface
// and coplanar neighbours, up to a pixel away across the ray, lie behind it; geometry
// resting on the surface (a box on a floor) then encloses the lifted point.
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = 64) in;
layout(std430, set = BACKFACE_SET, binding = BACKFACE_BINDING_PROBE_POINTS) readonly buffer ProbePointBuffer {
    vec4 p[];  // [point]: position (xyz, centre-relative), then unit normal (xyz; w = 1, 0 skips)
} s_probe_points;
layout(std430, set = BACKFACE_SET, binding = BACKFACE_BINDING_BACKFACE_COUNTS) buffer BackfaceCountBuffer {
    uint c[];  // [point]: rays tested, rays whose first fragment is a back face, of them those near
} s_backface_counts;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(s_probe_points.p.length()) / 2u) return;
    vec4 normal = s_probe_points.p[2u * i + 1u];
    vec3 d = BUNDLE.axis_d.xyz;
    float facing = dot(normal.xyz, d);
    if (normal.w == 0.0 || facing == 0.0) return;

    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    vec3 x = s_probe_points.p[2u * i].xyz + normal.xyz * (1.5 * pixel_size);
    vec2 st = vec2(dot(x, BUNDLE.axis_u.xyz), dot(x, BUNDLE.axis_v.xyz)) - BUNDLE.jitter;
    ivec2 pixel = ivec2(floor((st + BUNDLE.radius) / pixel_size)) - ivec2(u_push.tile.x0, u_push.tile.y0);
    if (any(lessThan(pixel, ivec2(0))) || pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) {
        return;  // another tile holds this point
    }
    float depth = dot(x, d);
    bool ahead = facing > 0.0;  // the front hemisphere's ray runs along +d (else along -d)
    // The list runs front to back (increasing depth). Along +d the first fragment beyond
    // the point is met first; along -d the last one before it.
    uint hit = NODE_NONE;
    uint node = imageLoad(s_heads, pixel).x;
    while (node != NODE_NONE) {
        BundleNode n = s_nodes.nodes[node];
        if (ahead && n.depth > depth) { hit = node; break; }
        if (!ahead) {
            if (n.depth >= depth) break;
            hit = node;
        }
        node = n.next;
    }
    atomicAdd(s_backface_counts.c[3u * i], 1u);
    if (hit == NODE_NONE) return;
    // FACING_BIT: the ray along +d meets the front side. Along -d the sides swap.
    BundleNode h = s_nodes.nodes[hit];
    if (((h.prim_facing & FACING_BIT) != 0u) == ahead) return;
    atomicAdd(s_backface_counts.c[3u * i + 1u], 1u);
    if (abs(h.depth - depth) <= float(BACKFACE_NEAR_PIXELS) * pixel_size) atomicAdd(s_backface_counts.c[3u * i + 2u], 1u);
}
