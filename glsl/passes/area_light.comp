#version 450
#extension GL_GOOGLE_include_directive : require
// Explicit sampling of an area light, one light sample at a time: each atlas texel's
// sample point x receives L cos_x cos_y (A / N) / |x - y|^2 from the light sample y when
// nothing crosses the segment between them (visible(): the cube shadow map around y
// gives the candidate triangles, tested exactly).
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"
#include "sh.glsl"
#include "shaping.glsl"

layout(local_size_x = 64) in;
#include "shadow_sample.glsl"
layout(set = 0, binding = SHADOW_BINDING_SHADOW_MAP) uniform sampler2D u_shadow_map;
layout(std430, set = 0, binding = SHADOW_BINDING_TEXEL_POINTS) readonly buffer TexelPointBuffer {
    vec4 p[];  // [texel]: position (xyz, centre-relative; w = its SH order), then normal (xyz; w = 1 if covered)
} s_texel_points;
layout(std430, set = 0, binding = SHADOW_BINDING_DIRECT) buffer DirectBuffer {
    vec4 e[];  // [half][texel] irradiance (rgb)
} s_direct;
layout(std430, set = 0, binding = SHADOW_BINDING_DIRECT_SH) buffer DirectShBuffer {
    vec4 c[];  // [half][texel][coefficient 0 .. (order + 1)^2 - 1] SH of incident radiance (rgb)
} s_direct_sh;
layout(std430, set = 0, binding = SHADOW_BINDING_IES_PROFILE) readonly buffer IesProfileBuffer {
    IesProfileHeader header;
    float data[];  // angles and candela (rbvk/layouts.py IES_PROFILE_HEADER); read only when shaping_cone.w is 1
} s_ies_profile;

IesProfileHeader ies_header() { return s_ies_profile.header; }
float ies_data(uint i) { return s_ies_profile.data[i]; }

#include "ies.glsl"

layout(set = 0, binding = SHADOW_BINDING_SHADOW_IDS) uniform usampler2D u_shadow_ids;
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_TRIANGLES) readonly buffer ShadowTriangleBuffer {
    float v[];  // [9 triangle + 3 corner + axis] centre-relative corners, as the raster draws them
} s_shadow_triangles;

layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_ADJACENCY) readonly buffer ShadowAdjacencyBuffer {
    uvec4 across[];  // [triangle] 1 + the triangle across each edge (0: none); w unused
} s_shadow_adjacency;

vec3 corner(uint t, uint k) {
    uint b = 9u * t + 3u * k;
    return vec3(s_shadow_triangles.v[b], s_shadow_triangles.v[b + 1u], s_shadow_triangles.v[b + 2u]);
}

// Whether triangle t crosses the open segment y + s d, s in (eps, 1 - eps) (Moller-
// Trumbore; both sides), and in `on_plane` whether the receiver y + d lies in its plane
// within `plane_eps` (the receiver's own surface, or one continuing it).
bool segment_crosses(uint t, vec3 y, vec3 d, float plane_eps, out bool on_plane) {
    vec3 a = corner(t, 0u), e1 = corner(t, 1u) - a, e2 = corner(t, 2u) - a;
    vec3 n = cross(e1, e2);
    float n_len = length(n);
    on_plane = n_len > 0.0 && abs(dot(n, y + d - a)) <= plane_eps * n_len;
    vec3 p = cross(d, e2);
    float det = dot(e1, p);
    if (abs(det) <= 1e-7 * n_len * length(d)) return false;  // parallel (or degenerate)
    float inv = 1.0 / det;
    vec3 s = y - a;
    float u = dot(s, p) * inv;
    if (u < 0.0 || u > 1.0) return false;
    vec3 q = cross(s, e1);
    float v = dot(d, q) * inv;
    if (v < 0.0 || u + v > 1.0) return false;
    float along = dot(e2, q) * inv;
    return along > 1e-4 && along < 1.0 - 1e-4;
}

// Texel (x, y in the 6 S x S image) and face of direction `dir` from the light sample.
ivec2 cube_texel(vec3 dir, float size, out uint face) {
    face = cube_face_of(dir);
    vec4 clip = cube_face_clip(dir, face, 1.0, 2.0);
    vec2 t = clamp(floor((clip.xy / clip.w * 0.5 + 0.5) * size), vec2(0.0), vec2(size - 1.0));
    return ivec2(int(t.x) + int(face) * int(size), int(t.y));
}

// Visibility of receiver x = light sample + rel (unit normal n, distance dist) in the
// cube shadow map of S x S faces. The map only proposes the blockers: the triangles
// nearest the light in the 2 x 2 texels whose centres surround x's direction (across a
// face edge through their directions), each tested exactly against the segment, so
// shadow edges, contacts and joins are exact, with no bias, at any map resolution. A
// blocker none of them is (one that covers none of those texel centres) is caught when
// it lies across an edge of a proposed triangle in front of x (in opaque scenes: a
// block's side seen edge-on beyond its top), or where all four texels hold surfaces
// well in front of x (by two texels' footprint at x plus the floor bias) that do not
// continue x's own plane. A non-opaque triangle's presence was drawn per texel
// (stochastic transparency), so it is tested only at the texel of x lifted off its
// surface by that bias, by depth, as before.
bool visible(vec3 rel, vec3 n, float dist, float size) {
    vec3 y = SAMPLE.origin_near.xyz;
    float near = SAMPLE.origin_near.w, far = SAMPLE.normal_far.w;
    float bias = 2.0 * (2.0 * dist / size) + SAMPLE.radiance.w;
    if (SAMPLE.sh_order.z != 0u) {  // the scene has non-opaque surfaces
        uint face;
        vec3 lifted = rel + n * bias;
        ivec2 at = cube_texel(lifted, size, face);
        if ((texelFetch(u_shadow_ids, at, 0).r & SHADOW_ID_NOT_OPAQUE) != 0u) {
            vec3 fwd, right, up;
            cube_face_basis(face, fwd, right, up);
            if (dot(lifted, fwd) > cube_linear_depth(texelFetch(u_shadow_map, at, 0).r, near, far) + bias) return false;
        }
    }
    uint centre_face = cube_face_of(rel);
    vec3 fwd, right, up;
    cube_face_basis(centre_face, fwd, right, up);
    float z = dot(rel, fwd);
    vec2 ndc = vec2(dot(rel, right), dot(rel, up)) / z;
    vec2 corner00 = floor((ndc * 0.5 + 0.5) * size - 0.5);  // the 2 x 2 texels whose centres surround x's
    bool all_in_front = true;
    uint ids[4];
    bool fronts[4];  // the texel holds a surface well in front of x, not continuing its plane
    for (int k = 0; k < 4; k++) {
        vec2 grid = corner00 + vec2(float(k & 1), float(k >> 1));
        uint f = centre_face;
        ivec2 texel = ivec2(grid) + ivec2(int(f) * int(size), 0);
        if (any(lessThan(grid, vec2(0.0))) || any(greaterThanEqual(grid, vec2(size)))) {
            // beyond x's face: that texel centre's direction, on the face it falls on
            vec2 c = (grid + 0.5) / size * 2.0 - 1.0;
            texel = cube_texel(fwd + c.x * right + c.y * up, size, f);
        }
        uint raw = texelFetch(u_shadow_ids, texel, 0).r;
        ids[k] = raw;
        fronts[k] = false;
        if (raw == 0u) {  // nothing there: open to the far plane
            all_in_front = false;
            continue;
        }
        int same = -1;
        for (int j = 0; j < k; j++) same = ids[j] == raw ? j : same;
        if (same >= 0) {
            fronts[k] = fronts[same];
        } else {
            uint t = (raw & ~SHADOW_ID_NOT_OPAQUE) - 1u;
            bool opaque = (raw & SHADOW_ID_NOT_OPAQUE) == 0u, on_plane;
            if (segment_crosses(t, y, rel, bias, on_plane) && opaque) return false;
            vec3 ff = fwd, rr, uu;
            if (f != centre_face) cube_face_basis(f, ff, rr, uu);
            float blocker = cube_linear_depth(texelFetch(u_shadow_map, texel, 0).r, near, far);
            fronts[k] = !on_plane && blocker < dot(rel, ff) - bias;
            // A surface in front of x that the segment just misses: the segment may pass
            // its edge into a triangle across it that covers no texel centre here (a
            // block's side seen nearly edge-on from above its top). In opaque scenes
            // (the neighbours' opacity is not at hand otherwise).
            if (fronts[k] && opaque && SAMPLE.sh_order.z == 0u) {
                uvec4 across = s_shadow_adjacency.across[t];
                for (int e = 0; e < 3; e++) {
                    bool ignored;
                    if (across[e] != 0u && segment_crosses(across[e] - 1u, y, rel, bias, ignored)) return false;
                }
            }
        }
        all_in_front = all_in_front && fronts[k];
    }
    return !all_in_front;
}

void main() {
    uint texel = gl_GlobalInvocationID.x;
    uvec4 info = SAMPLE.face_size_count_half;
    if (texel >= info.z) return;
    vec4 normal = s_texel_points.p[2u * texel + 1u];
    if (normal.w == 0.0) return;
    vec3 x = s_texel_points.p[2u * texel].xyz;
    vec3 rel = x - SAMPLE.origin_near.xyz;
    float d2 = dot(rel, rel);
    if (!(d2 > 0.0)) return;  // a receiver on the sample point itself has no direction
    vec3 w = rel * inversesqrt(d2);  // from the light sample to the receiver
    float cos_x = dot(normal.xyz, -w);
    vec3 ln = SAMPLE.normal_far.xyz;
    float cos_y = dot(ln, ln) > 0.0 ? dot(ln, w) : 1.0;
    if (cos_x <= 0.0 || cos_y <= 0.0) return;

    if (!visible(rel, normal.xyz, sqrt(d2), float(info.y))) return;
    uint slot = info.w * info.z + texel;
    // radiance times the sample's solid angle, times the ShapingAPI factor (cone, focus,
    // IES profile) of direction w
    vec4 axis_focus = SAMPLE.shaping_axis_focus;
    vec3 shaped = shaping_factor(dot(w, axis_focus.xyz), axis_focus.w, SAMPLE.shaping_tint.rgb, SAMPLE.shaping_cone);
    if (SAMPLE.shaping_cone.w != 0.0) shaped *= ies_factor(w, axis_focus.xyz);
    vec3 solid = SAMPLE.radiance.rgb * shaped * (cos_y / d2);
    s_direct.e[slot].rgb += solid * cos_x;
    if (SAMPLE.sh_order.x != 0u) {
        float y[SH_MAX_COEFFICIENTS];
        sh_l2(-w, y);  // towards the light
        uint n = sh_coefficients(SAMPLE.sh_order.x);
        uint own = sh_texel_coefficients(s_texel_points.p[2u * texel].w, SAMPLE.sh_order.x);
        for (uint k = 0u; k < own; k++) s_direct_sh.c[n * slot + k].rgb += solid * y[k];
    }
}
