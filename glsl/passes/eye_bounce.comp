#version 450
#extension GL_GOOGLE_include_directive : require
// Multi-bounce eye subpaths by reusing the frame's ray-bundles (the seed's "multi-bounce
// rendering": every bundle is kept; a path continues in a randomly chosen one, so any
// number of interreflections needs no further visibility test). One invocation per eye
// atlas texel, i.e. per path (G-buffer point x0, first direction k).
//
// Step `bounce` = b >= 2: from the path's vertex y_{b-1} (the first atlas for b = 2, else
// the path atlas) choose one of the K kept bundles, j, with probability proportional to
// c_j = |n . d_j| (cosine selection among the frame's discrete directions), and find y_b
// in bundle j's lists exactly as the first bounce finds y_1 (eye_hit.glsl: project
// y_{b-1} into the bundle, locate its own fragment by depth, take the neighbour on the
// side its normal faces). Weights: the K directions, each used as +d or -d towards the
// normal's side, are a quadrature of the hemisphere with weight 2 pi / K each (the
// frame's random rotation makes each one uniform), so choosing j with P(j) = c_j / sum c
// estimates
//   L(y) = albedo / pi  integral L_in cos dw   by   albedo (2 / K) sum_i c_i  L_in(d_j),
// and the path throughput T_b = prod_{m < b} albedo(y_m) (2 / K) sum c at y_m. The bundle
// that brought the path stays a candidate (it leads back towards the previous vertex):
// leaving it out would leave a hole in the quadrature exactly where |n . d| is largest
// on average (measured: bounce 2 3 % low in the sphere furnace).
// A vertex found in a bundle lies where the previous vertex's own ray meets the plane of
// the triangle the pixel's ray hit (up to 0.71 pixel beside it), which may be beyond that
// triangle's edge, just off the surface, where the next walk would take the neighbouring
// triangle a millimetre away for a hit (measured: an eighth of the second vertices inside
// a tessellated sphere). So every vertex is moved to the nearest point of its triangle
// before it continues (the first bounce's atlas keeps its triangle in albedo.w).
// Each vertex connects to the lights as y_1 does (the direct pass lights the path atlas as
// a G-buffer); the step adds the previous vertex's  T albedo E_direct  to the bounce
// radiance (pi x radiance towards x0 through y_1), and `accumulate_only` adds the last.
// Paths of two or more bounces have no VPL strategy (the VPLs are one bounce from the
// light), so their MIS weight is 1 (rbvk/render/gi/mis.py).
#include "generated/layouts.glsl"
#include "hash.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(push_constant) uniform EyeBouncePushBlock { EyeBouncePush s; } u_push;
layout(std140, set = 0, binding = BUNDLE_BINDING_PARAMS) uniform BundleParamsBlock {
    BundleParams p[BATCH_SLOTS];
} u_params;
layout(std430, set = 0, binding = BUNDLE_BINDING_PLANES) readonly buffer TrianglePlaneBuffer {
    TrianglePlane planes[];
} s_planes;
layout(std430, set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_HEADS) readonly buffer BounceHeadBuffer {
    uint heads[];
} s_bounce_heads;
layout(std430, set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_NODES) readonly buffer BounceNodeBuffer {
    BundleNode nodes[];
} s_bounce_nodes;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_FIRST_POSITION, rgba32f) uniform readonly image2D s_bounce_first_position;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_FIRST_NORMAL, rgba32f) uniform readonly image2D s_bounce_first_normal;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_FIRST_ALBEDO, rgba32f) uniform readonly image2D s_bounce_first_albedo;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_POSITION, rgba32f) uniform image2D s_bounce_position;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_NORMAL, rgba32f) uniform image2D s_bounce_normal;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_ALBEDO, rgba32f) uniform image2D s_bounce_albedo;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_DIRECT, rgba32f) uniform readonly image2D s_bounce_direct;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_THROUGHPUT, rgba32f) uniform image2D s_bounce_throughput;
layout(set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_RADIANCE, rgba32f) uniform image2D s_bounce_radiance;
layout(std430, set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_TRIANGLE_ALBEDO) readonly buffer BounceTriangleAlbedoBuffer {
    vec4 albedo[];
} s_bounce_triangle_albedo;

layout(std430, set = EYE_BOUNCE_SET, binding = EYE_BOUNCE_BINDING_BOUNCE_TRIANGLES) readonly buffer BounceTriangleBuffer {
    vec4 corners[];  // 3 a triangle, centre-relative
} s_bounce_triangles;

uint g_node_base;  // the walked bundle's first node in the archive
#define EYE_HIT_NODE(i) s_bounce_nodes.nodes[g_node_base + (i)]
#include "eye_hit.glsl"

// The point of triangle `prim` nearest to p (Ericson, Real-Time Collision Detection 5.1.5).
vec3 nearest_on_triangle(vec3 p, uint prim) {
    vec3 a = s_bounce_triangles.corners[3u * prim].xyz, b = s_bounce_triangles.corners[3u * prim + 1u].xyz,
         c = s_bounce_triangles.corners[3u * prim + 2u].xyz;
    vec3 ab = b - a, ac = c - a, ap = p - a;
    float d1 = dot(ab, ap), d2 = dot(ac, ap);
    if (d1 <= 0.0 && d2 <= 0.0) return a;
    vec3 bp = p - b;
    float d3 = dot(ab, bp), d4 = dot(ac, bp);
    if (d3 >= 0.0 && d4 <= d3) return b;
    float vc = d1 * d4 - d3 * d2;
    if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) return a + d1 / (d1 - d3) * ab;
    vec3 cp = p - c;
    float d5 = dot(ab, cp), d6 = dot(ac, cp);
    if (d6 >= 0.0 && d5 <= d6) return c;
    float vb = d5 * d2 - d1 * d6;
    if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) return a + d2 / (d2 - d6) * ac;
    float va = d3 * d6 - d5 * d4;
    if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) return b + (d4 - d3) / ((d4 - d3) + (d5 - d6)) * (c - b);
    float denom = 1.0 / (va + vb + vc);
    return a + ab * (vb * denom) + ac * (vc * denom);
}

void main() {
    ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    ivec2 tile = ivec2(u_push.s.width, u_push.s.height);
    ivec2 t = q / tile;
    uint k = uint(t.x) + u_push.s.columns * uint(t.y);
    if (any(greaterThanEqual(q, imageSize(s_bounce_position))) || k >= u_push.s.directions) return;

    // The previous vertex: y_1 from the first bounce's atlas, else the path atlas.
    vec3 throughput = vec3(1.0), x, n, albedo;
    bool alive;
    if (u_push.s.bounce == 2u && u_push.s.accumulate_only == 0u) {
        vec4 first = imageLoad(s_bounce_first_position, q);
        vec4 first_albedo = imageLoad(s_bounce_first_albedo, q);
        alive = first.w != 0.0;
        x = alive ? nearest_on_triangle(first.xyz, uint(first_albedo.w)) : first.xyz;
        n = imageLoad(s_bounce_first_normal, q).xyz;
        albedo = first_albedo.rgb;
        imageStore(s_bounce_radiance, q, vec4(0.0));
    } else {
        vec4 here = imageLoad(s_bounce_position, q);
        vec4 carried = imageLoad(s_bounce_throughput, q);
        alive = here.w != 0.0;
        x = here.xyz;
        n = imageLoad(s_bounce_normal, q).xyz;
        albedo = imageLoad(s_bounce_albedo, q).rgb;
        throughput = carried.rgb;
        if (alive) {  // this vertex's connection to the lights
            vec3 light = throughput * albedo * imageLoad(s_bounce_direct, q).rgb;
            imageStore(s_bounce_radiance, q, imageLoad(s_bounce_radiance, q) + vec4(light, 0.0));
        }
    }
    if (u_push.s.accumulate_only != 0u) return;
    imageStore(s_bounce_position, q, vec4(0.0));
    if (!alive) return;

    // Cosine selection among the kept bundles.
    float cos_sum = 0.0;
    for (uint j = 0u; j < u_push.s.directions; j++) cos_sum += abs(dot(n, u_params.p[j].axis_d.xyz));
    if (cos_sum <= 0.0) return;
    float u = hash_uniform(u_push.s.seed + pcg_hash(u_push.s.bounce), uvec2(q), k) * cos_sum;
    uint chosen = 0u;
    for (uint j = 0u; j < u_push.s.directions; j++) {
        chosen = j;  // the last one takes any rounding remainder
        u -= abs(dot(n, u_params.p[j].axis_d.xyz));
        if (u < 0.0) break;
    }
    BundleParams b = u_params.p[chosen];
    vec3 d = b.axis_d.xyz;
    float cos_d = dot(n, d);
    if (cos_d == 0.0) return;
    bool ahead = cos_d > 0.0;
    vec3 w = ahead ? d : -d;
    ivec2 pixel = eye_hit_pixel(b, x);
    int r = int(b.resolution);
    if (any(lessThan(pixel, ivec2(0))) || any(greaterThanEqual(pixel, ivec2(r)))) return;
    g_node_base = chosen * u_push.s.node_stride;
    uint head = s_bounce_heads.heads[chosen * uint(r * r) + uint(pixel.y * r + pixel.x)];
    float t_y;
    uint y_node = eye_next_hit(head, x, dot(x, d), ahead, w, 1e-4 * b.depth_radius, t_y);
    if (y_node == NODE_NONE) return;  // the path leaves the scene
    uint prim = EYE_HIT_NODE(y_node).prim_facing & PRIM_MASK;
    vec3 ny = s_planes.planes[prim].plane.xyz;
    if (dot(ny, w) > 0.0) ny = -ny;  // the side the previous vertex sees
    throughput *= albedo * (2.0 / float(u_push.s.directions)) * cos_sum;
    imageStore(s_bounce_position, q, vec4(nearest_on_triangle(x + t_y * w, prim), 1.0));
    imageStore(s_bounce_normal, q, vec4(ny, 0.0));
    imageStore(s_bounce_albedo, q, vec4(s_bounce_triangle_albedo.albedo[prim].rgb, 1.0));
    imageStore(s_bounce_throughput, q, vec4(throughput, float(chosen)));
}
