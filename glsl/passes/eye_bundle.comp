#version 450
#extension GL_GOOGLE_include_directive : require
// Eye subpaths of the bidirectional estimator along one ray-bundle (the seed's
// "bidirectional sampling with ray-bundles"): for every G-buffer point x, the bounce point
// y that x sees along this bundle's direction d, written into this direction's tile of
// the eye atlas (rbvk/passes/eye_bundle.py).
//
// x maps to exactly one bundle pixel: the one its projection onto the bundle plane falls
// in. That pixel's ray passes up to half a pixel diagonal (0.71 pixel) beside x (the
// seed's approximation, measured against the reference in BENCHMARKS.md). In the pixel's
// sorted list, x's own fragment is the node nearest x's depth, if within what that
// offset allows on x's plane (0.75 pixel x tan(theta_x), plus half a pixel); y is its
// neighbour on the side x's normal faces (+d when n_x . d > 0, else -d). When x's
// fragment is missing from the list (a triangle smaller than a bundle pixel), y is the
// first node beyond x's depth on that side. Surfaces are two-sided, as in the rest of the
// dynamic renderer (the G-buffer turns normals to the eye, the RSM to the light): y's
// normal is turned towards x. No neighbour: the ray leaves the scene (no bounce).
//
// Atlas texel of (x, direction): position = (y, cos_x), normal = (n_y, cos_y / |x y|^2),
// albedo = (albedo(y), 1); position.w = 0 where there is no bounce point. The direct
// light pass then lights the atlas as a G-buffer (rbvk/render/gi/eye_paths.py).
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, set = 0, binding = BUNDLE_BINDING_PLANES) readonly buffer TrianglePlaneBuffer {
    TrianglePlane planes[];
} s_planes;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_GB_POSITION) uniform sampler2D u_eye_gb_position;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_GB_NORMAL) uniform sampler2D u_eye_gb_normal;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_POSITION, rgba32f) uniform writeonly image2D s_eye_position;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_NORMAL, rgba32f) uniform writeonly image2D s_eye_normal;
layout(set = EYE_SET, binding = EYE_BINDING_EYE_ALBEDO, rgba32f) uniform writeonly image2D s_eye_albedo;
layout(std430, set = EYE_SET, binding = EYE_BINDING_EYE_TRIANGLE_ALBEDO) readonly buffer EyeTriangleAlbedoBuffer {
    vec4 albedo[];
} s_eye_triangle_albedo;

void main() {
    ivec2 p = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = textureSize(u_eye_gb_position, 0);
    if (p.x >= size.x || p.y >= size.y) return;
    int columns = imageSize(s_eye_position).x / size.x;
    int slot = int(u_push.tile.slot);
    ivec2 out_p = p + size * ivec2(slot % columns, slot / columns);
    vec4 x = texelFetch(u_eye_gb_position, p, 0);
    // x's bundle pixel, tile-local (a tiled bundle: only the tile holding it writes)
    vec3 d = BUNDLE.axis_d.xyz;
    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    vec2 st = vec2(dot(x.xyz, BUNDLE.axis_u.xyz), dot(x.xyz, BUNDLE.axis_v.xyz)) - BUNDLE.jitter;
    ivec2 pixel = ivec2(floor((st + BUNDLE.radius) / pixel_size)) - ivec2(u_push.tile.x0, u_push.tile.y0);
    bool inside = all(greaterThanEqual(pixel, ivec2(0))) && pixel.x < int(u_push.tile.width)
                  && pixel.y < int(u_push.tile.height);
    bool tiled = u_push.tile.width < BUNDLE.resolution || u_push.tile.height < BUNDLE.resolution;
    if (x.w != 0.0 && !inside && tiled) return;  // another tile's pixel
    imageStore(s_eye_position, out_p, vec4(0.0));
    if (x.w == 0.0 || !inside) return;
    vec3 nx = normalize(texelFetch(u_eye_gb_normal, p, 0).xyz);
    float cos_d = dot(nx, d);
    float cos_x = abs(cos_d);
    if (cos_x == 0.0) return;
    bool ahead = cos_d > 0.0;  // x looks along +d: y lies behind x's fragment (larger depth)
    float depth_x = dot(x.xyz, d);
    float tan_x = sqrt(max(1.0 - cos_x * cos_x, 0.0)) / cos_x;
    float tolerance = pixel_size * (0.75 * tan_x + 0.5) + 1e-5 * BUNDLE.depth_radius;

    // one walk: x's fragment (nearest depth within the tolerance), its list neighbours,
    // and the nearest nodes beyond x's depth on either side (when x's fragment is missing)
    uint node = imageLoad(s_heads, pixel).x, prev = NODE_NONE;
    uint anchor = NODE_NONE, anchor_prev = NODE_NONE, anchor_next = NODE_NONE;
    uint last_before = NODE_NONE, first_after = NODE_NONE;
    float best = tolerance;
    bool take_next = false;
    while (node != NODE_NONE) {
        BundleNode n = s_nodes.nodes[node];
        if (take_next) { anchor_next = node; take_next = false; }
        float err = n.depth - depth_x;
        if (abs(err) <= best) {
            best = abs(err);
            anchor = node;
            anchor_prev = prev;
            anchor_next = NODE_NONE;
            take_next = true;
        }
        if (err < 0.0) last_before = node;
        else if (first_after == NODE_NONE) first_after = node;
        prev = node;
        node = n.next;
    }
    uint y_node = anchor != NODE_NONE ? (ahead ? anchor_next : anchor_prev) : (ahead ? first_after : last_before);
    if (y_node == NODE_NONE) return;  // the ray leaves the scene
    BundleNode y = s_nodes.nodes[y_node];
    uint prim = y.prim_facing & PRIM_MASK;
    vec3 ny = s_planes.planes[prim].plane.xyz;
    if ((dot(ny, d) > 0.0) == ahead) ny = -ny;  // the side x sees
    float distance = abs(y.depth - depth_x);
    if (!(distance > 0.0)) return;
    vec2 plane_point = pixel_plane_point(vec2(pixel));
    vec3 y_pos = plane_point.x * BUNDLE.axis_u.xyz + plane_point.y * BUNDLE.axis_v.xyz + y.depth * d;
    float cos_y = abs(dot(ny, d));
    imageStore(s_eye_position, out_p, vec4(y_pos, cos_x));
    imageStore(s_eye_normal, out_p, vec4(ny, cos_y / (distance * distance)));
    imageStore(s_eye_albedo, out_p, vec4(s_eye_triangle_albedo.albedo[prim].rgb, 1.0));
}
