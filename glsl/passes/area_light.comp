#version 450
#extension GL_GOOGLE_include_directive : require
// Explicit sampling of an area light, one light sample at a time: each atlas texel's
// sample point x receives L cos_x cos_y (A / N) / |x - y|^2 from the light sample y when
// the cube shadow map around y sees x (distance along the face axis within the bias).
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"
#include "sh.glsl"
#include "shaping.glsl"

layout(local_size_x = 64) in;
layout(push_constant) uniform ShadowPushBlock { ShadowPush s; } u_push;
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

void main() {
    uint texel = gl_GlobalInvocationID.x;
    uvec4 info = u_push.s.face_size_count_half;
    if (texel >= info.z) return;
    vec4 normal = s_texel_points.p[2u * texel + 1u];
    if (normal.w == 0.0) return;
    vec3 x = s_texel_points.p[2u * texel].xyz;
    vec3 rel = x - u_push.s.origin_near.xyz;
    float d2 = dot(rel, rel);
    if (!(d2 > 0.0)) return;  // a receiver on the sample point itself has no direction
    vec3 w = rel * inversesqrt(d2);  // from the light sample to the receiver
    float cos_x = dot(normal.xyz, -w);
    vec3 ln = u_push.s.normal_far.xyz;
    float cos_y = dot(ln, ln) > 0.0 ? dot(ln, w) : 1.0;
    if (cos_x <= 0.0 || cos_y <= 0.0) return;

    // Visibility of the point lifted off its surface (no self-shadowing); the radiometry
    // above uses the point itself. The bias is two shadow-map texels at the receiver's
    // distance (a 90-degree face of S texels spans 2 z / S per texel there) plus the
    // floor in radiance.w: a fixed bias larger than a thin wall lets light through it.
    float near = u_push.s.origin_near.w, far = u_push.s.normal_far.w;
    float bias = 2.0 * (2.0 * sqrt(d2) / float(info.y)) + u_push.s.radiance.w;
    vec3 lifted = rel + normal.xyz * bias;
    uint face = cube_face_of(lifted);
    vec4 clip = cube_face_clip(lifted, face, near, far);
    vec2 ndc = clip.xy / clip.w;
    vec2 uv = vec2((float(face) + ndc.x * 0.5 + 0.5) / 6.0, ndc.y * 0.5 + 0.5);
    float blocker = cube_linear_depth(textureLod(u_shadow_map, uv, 0.0).r, near, far);
    if (clip.w > blocker + bias) return;
    uint slot = info.w * info.z + texel;
    // radiance times the sample's solid angle, times the ShapingAPI factor (cone, focus,
    // IES profile) of direction w
    vec4 axis_focus = u_push.s.shaping_axis_focus;
    vec3 shaped = shaping_factor(dot(w, axis_focus.xyz), axis_focus.w, u_push.s.shaping_tint.rgb, u_push.s.shaping_cone);
    if (u_push.s.shaping_cone.w != 0.0) shaped *= ies_factor(w, axis_focus.xyz);
    vec3 solid = u_push.s.radiance.rgb * shaped * (cos_y / d2);
    s_direct.e[slot].rgb += solid * cos_x;
    if (u_push.s.sh_order.x != 0u) {
        float y[SH_MAX_COEFFICIENTS];
        sh_l2(-w, y);  // towards the light
        uint n = sh_coefficients(u_push.s.sh_order.x);
        uint own = sh_texel_coefficients(s_texel_points.p[2u * texel].w, u_push.s.sh_order.x);
        for (uint k = 0u; k < own; k++) s_direct_sh.c[n * slot + k].rgb += solid * y[k];
    }
}
