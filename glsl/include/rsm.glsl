// Reflective shadow map projections (Dachsbacher & Stamminger 2005), shared by the raster
// and the resolve so the two cannot disagree. A DistantLight's map is orthographic over
// the scene's bounding sphere; a local light's is a cube of six 90-degree perspective
// faces side by side (cube_shadow.glsl) in the light's own frame; rect and disk lights
// emit towards local -z only, so their +z face (4) is never drawn (a hemicube).
#ifndef RBVK_RSM_GLSL
#define RBVK_RSM_GLSL

#include "cube_shadow.glsl"
#include "shaping.glsl"

vec3 rsm_to_light(RsmPush s, vec3 p) {
    vec3 r = p - s.origin_radius.xyz;
    return vec3(dot(r, s.axis_x.xyz), dot(r, s.axis_y.xyz), dot(r, s.axis_z.xyz));
}

vec3 rsm_to_world(RsmPush s, vec3 q) {
    return q.x * s.axis_x.xyz + q.y * s.axis_y.xyz + q.z * s.axis_z.xyz;
}

vec4 rsm_clip(RsmPush s, vec3 p) {
    vec3 q = rsm_to_light(s, p);
    if (s.mode_face_size.x == RSM_DISTANT) {
        float r = s.origin_radius.w;
        return vec4(q.xy / r, 0.5 + 0.5 * q.z / r, 1.0);
    }
    return cube_face_clip(q, s.mode_face_size.y, s.near_far.x, s.near_far.y);
}

// Solid angle of the face rectangle [x0, x1] x [y0, y1] at unit distance (signed corner sum).
float rsm_face_solid_angle(vec2 lo, vec2 hi) {
    return atan(lo.x * lo.y, sqrt(dot(lo, lo) + 1.0)) - atan(lo.x * hi.y, sqrt(lo.x * lo.x + hi.y * hi.y + 1.0))
         - atan(hi.x * lo.y, sqrt(hi.x * hi.x + lo.y * lo.y + 1.0)) + atan(hi.x * hi.y, sqrt(dot(hi, hi) + 1.0));
}

// ShapingAPI's factor (cone, focus, focusTint; shaping.glsl) on a local light's emission
// towards the light-frame direction `q`: its axis is local -z. The parameters ride in the
// push's spare components (RSM_PUSH's field docs); zeros there give 1. An includer that
// defines RSM_IES (the resolve, with s_rsm_ies and ies_tables.glsl) applies the light's
// IES profile too.
vec3 rsm_shaping(RsmPush s, vec3 q) {
    vec3 tint = vec3(s.axis_y.w, s.axis_z.w, s.power.w);
    vec4 cone = vec4(s.near_far.z, s.near_far.w, float(s.mode_face_size.w & 1u), 0.0);
    vec3 f = shaping_factor(-q.z, s.axis_x.w, tint, cone);
#ifdef RSM_IES
    if ((s.mode_face_size.w & 2u) != 0u) {
        g_ies_base = 0u;
        f *= ies_factor(rsm_to_world(s, q), -s.axis_z.xyz);
    }
#endif
    return f;
}

// The ray through texel `t` (centre) of the map: origin and unit direction (world,
// centre-relative), the power it carries before the surface's albedo (irradiance times
// the texel's area when distant, intensity times its solid angle when local) and that
// area or solid angle (`extent`: m^2 across the beam, or sr).
void rsm_texel_ray(RsmPush s, uvec2 t, out vec3 origin, out vec3 dir, out vec3 power, out float extent) {
    float size = float(s.mode_face_size.z);
    if (s.mode_face_size.x == RSM_DISTANT) {
        float r = s.origin_radius.w;
        vec2 ndc = (vec2(t) + 0.5) / size * 2.0 - 1.0;
        origin = rsm_to_world(s, vec3(ndc * r, -2.0 * r));
        dir = s.axis_z.xyz;
        float edge = 2.0 * r / size;
        extent = edge * edge;
        power = s.power.rgb * extent;
        return;
    }
    uint face = t.x / s.mode_face_size.z;
    vec2 local = vec2(float(t.x % s.mode_face_size.z), float(t.y));
    vec2 lo = local / size * 2.0 - 1.0, hi = (local + 1.0) / size * 2.0 - 1.0;
    vec2 ndc = 0.5 * (lo + hi);
    vec3 forward, right, up;
    cube_face_basis(face, forward, right, up);
    vec3 q = normalize(forward + ndc.x * right + ndc.y * up);
    origin = s.origin_radius.xyz;
    dir = rsm_to_world(s, q);
    float lobe = s.mode_face_size.x == RSM_COSINE ? max(-q.z, 0.0) : 1.0;
    extent = rsm_face_solid_angle(lo, hi);
    power = s.power.rgb * lobe * extent * rsm_shaping(s, q);
}

#endif
