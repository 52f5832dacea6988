#version 450
#extension GL_GOOGLE_include_directive : require
// Eye subpaths of the bidirectional estimator along one ray-bundle (the seed's
// "bidirectional sampling with ray-bundles"): for every G-buffer point x, the bounce point
// y that x sees along this bundle's direction d, written into this direction's tile of
// the eye atlas (rbvk/passes/eye_bundle.py).
//
// x maps to exactly one bundle pixel: the one its projection onto the bundle plane falls
// in. That pixel's ray passes up to half a pixel diagonal (0.71 pixel) beside x (the
// seed's approximation). Its sorted list holds every surface that ray crosses; x's own
// fragment is the node whose plane holds x, and y is the nearest node beyond it on the
// side x's normal faces (+d when n_x . d > 0, else -d). "Nearest" is measured along x's
// own ray: the distance at which it meets each node's plane, which removes the offset
// for flat surfaces, and keeps y when the pixel's ray misses x's surface near a concave
// corner (it then crosses the neighbour wall before x's depth). Surfaces are two-sided,
// as in the rest of the dynamic renderer (the G-buffer turns normals to the eye, the RSM
// to the light): y's normal is turned towards x. No node beyond: the ray leaves the scene.
//
// Atlas texel of (x, direction): position = (y, cos_x), normal = (n_y, cos_y / |x y|^2),
// albedo = (albedo(y), triangle of y); position.w = 0 where there is no bounce point. The direct
// light pass then lights the atlas as a G-buffer (rbvk/render/gi/eye_paths.py).
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, set = 0, binding = BUNDLE_BINDING_PLANES) readonly buffer TrianglePlaneBuffer {
    TrianglePlane planes[];
} s_planes;
#define EYE_HIT_NODE(i) s_nodes.nodes[i]
#include "eye_hit.glsl"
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
    ivec2 pixel = eye_hit_pixel(BUNDLE, x.xyz) - ivec2(u_push.tile.x0, u_push.tile.y0);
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
    bool ahead = cos_d > 0.0;  // x looks along +d (larger depths), else along -d
    float depth_x = dot(x.xyz, d);
    vec3 w = ahead ? d : -d;

    // Every node of the list is a surface the pixel's ray crosses within 0.71 pixel of
    // x's ray (eye_hit.glsl says how y is chosen among them).
    float self_eps = 1e-4 * BUNDLE.depth_radius;
    float t_y;
    uint y_node = eye_next_hit(imageLoad(s_heads, pixel).x, x.xyz, depth_x, ahead, w, self_eps, t_y);
    if (y_node == NODE_NONE) return;  // the ray leaves the scene
    uint prim = s_nodes.nodes[y_node].prim_facing & PRIM_MASK;
    vec3 ny = s_planes.planes[prim].plane.xyz;
    if (dot(ny, w) > 0.0) ny = -ny;  // the side x sees
    vec3 y_pos = x.xyz + t_y * w;
    float distance = t_y;
    float cos_y = abs(dot(ny, d));
    imageStore(s_eye_position, out_p, vec4(y_pos, cos_x));
    imageStore(s_eye_normal, out_p, vec4(ny, cos_y / (distance * distance)));
    imageStore(s_eye_albedo, out_p, vec4(s_eye_triangle_albedo.albedo[prim].rgb, float(prim)));
}
