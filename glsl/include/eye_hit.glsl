// The next surface along a ray-bundle from a point on a surface: what the eye subpaths
// of the bidirectional estimator take from a bundle's lists (glsl/passes/eye_bundle.comp
// explains the rules; glsl/passes/eye_bounce.comp reuses them on the kept bundles).
//
// Before including: `s_planes` (TrianglePlaneBuffer) and the macro EYE_HIT_NODE(i),
// which returns node i of the list being walked as a BundleNode (its `next` relative to
// the same storage as i).
#ifndef RBVK_EYE_HIT_GLSL
#define RBVK_EYE_HIT_GLSL

#include "generated/layouts.glsl"

// The bundle pixel (whole image plane) the centre-relative point x projects into.
ivec2 eye_hit_pixel(BundleParams b, vec3 x) {
    float pixel_size = 2.0 * b.radius / float(b.resolution);
    vec2 st = vec2(dot(x, b.axis_u.xyz), dot(x, b.axis_v.xyz)) - b.jitter;
    return ivec2(floor((st + b.radius) / pixel_size));
}

// From the list starting at `head`: the node nearest beyond x along w (= +d or -d, the
// side x's normal faces), the distance measured along x's own ray (the distance at which
// it meets each node's plane: exact for flat surfaces, and it keeps the neighbour wall
// near a concave corner); planes x's ray grazes keep the depth difference along the
// pixel's ray. NODE_NONE when the ray leaves the scene; `t_y` the distance.
uint eye_next_hit(uint head, vec3 x, float depth_x, bool ahead, vec3 w, float self_eps, out float t_y) {
    uint node = head, y_node = NODE_NONE;
    t_y = 1.0 / 0.0;
    while (node != NODE_NONE) {
        BundleNode n = EYE_HIT_NODE(node);
        vec4 plane = s_planes.planes[n.prim_facing & PRIM_MASK].plane;
        float along = ahead ? n.depth - depth_x : depth_x - n.depth;
        float facing = dot(plane.xyz, w);
        float t = abs(facing) > 1e-3 ? (plane.w - dot(plane.xyz, x)) / facing : along;
        if (t > self_eps && t < t_y) {
            t_y = t;
            y_node = node;
        }
        node = n.next;
    }
    return y_node;
}

#endif
