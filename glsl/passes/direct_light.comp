#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light of one light sample at every G-buffer pixel, added to the frame's
// irradiance. A point sample y (a sphere's centre, or one of a few stratified points of
// a rect, disk or cylinder light) gives E = I cos_y cos_x / |x - y|^2 with I = L A / N
// (L pi r^2 for a sphere's centre) and cos_y = 1 for samples that emit all ways; a
// DistantLight gives E = E_facing max(0, n . s). Visibility comes from the sample's cube
// (or the light's orthographic) shadow map, the point lifted off its surface by a bias of
// two map texels at its distance plus a floor (power_bias.w). A point sample of a light
// with ShapingAPI cone or focus is weighed by their factor towards each receiver
// (glsl/include/shaping.glsl, the bake's formula), and one with an IES profile by the
// profile's (glsl/include/ies.glsl) from s_ies_profiles at the base its row names.
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"
#include "shaping.glsl"

layout(local_size_x = FRAME_GROUP_SIZE, local_size_y = FRAME_GROUP_SIZE) in;
layout(push_constant) uniform DirectPushBlock { DirectPush d; } u_push;
layout(set = 0, binding = FRAME_BINDING_GB_POSITION) uniform sampler2D u_gb_position;
layout(set = 0, binding = FRAME_BINDING_GB_NORMAL) uniform sampler2D u_gb_normal;
layout(set = 0, binding = FRAME_BINDING_CUBE_MAP) uniform sampler2D u_cube_map;
layout(set = 0, binding = FRAME_BINDING_ORTHO_MAP) uniform sampler2D u_ortho_map;
layout(set = 0, binding = FRAME_BINDING_FRAME_IRRADIANCE, rgba32f) uniform image2D s_frame_irradiance;
layout(std430, set = 0, binding = FRAME_BINDING_IES_PROFILES) readonly buffer IesProfilesBuffer {
    float values[];  // rbvk.passes.ies_tables: read only by a sample whose row2.w is its base + 1
} s_ies_profiles;
#define IES_VALUES s_ies_profiles.values
#include "ies_tables.glsl"

float cube_visibility(vec3 rel, vec3 n, float dist, uint size) {
    float near = u_push.d.origin_near.w, far = u_push.d.normal_far.w;
    float bias = 2.0 * (2.0 * dist / float(size)) + u_push.d.power_bias.w;
    vec3 lifted = rel + n * bias;
    uint face = cube_face_of(lifted);
    vec4 clip = cube_face_clip(lifted, face, near, far);
    vec2 ndc = clip.xy / clip.w;
    vec2 uv = vec2((float(face) + ndc.x * 0.5 + 0.5) / 6.0, ndc.y * 0.5 + 0.5);
    float blocker = cube_linear_depth(textureLod(u_cube_map, uv, 0.0).r, near, far);
    return clip.w > blocker + bias ? 0.0 : 1.0;
}

float ortho_visibility(vec3 x, vec3 n, uint size) {
    // clip z is (depth + radius) / (2 radius): row2 scaled so one map texel (2 radius / S
    // metres) is 2 / S of a unit length in clip x.
    float texel = 2.0 / (float(size) * length(u_push.d.row0.xyz));  // metres per texel
    float bias = 2.0 * texel + u_push.d.power_bias.w;
    vec4 p = vec4(x + n * bias, 1.0);
    vec3 clip = vec3(dot(u_push.d.row0, p), dot(u_push.d.row1, p), dot(u_push.d.row2, p));
    vec2 uv = clip.xy * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThan(uv, vec2(1.0)))) return 1.0;
    float blocker = textureLod(u_ortho_map, uv, 0.0).r;
    return clip.z > blocker + bias * length(u_push.d.row2.xyz) ? 0.0 : 1.0;
}

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(s_frame_irradiance);
    if (px.x >= size.x || px.y >= size.y) return;
    vec4 p = texelFetch(u_gb_position, px, 0);
    if (p.w == 0.0) return;
    vec3 n = normalize(texelFetch(u_gb_normal, px, 0).xyz);
    uvec4 info = u_push.d.kind_face_size;
    bool shadows = info.w != 0u;
    vec3 e;
    if (info.x == DIRECT_KIND_DISTANT) {
        float cos_x = dot(n, u_push.d.origin_near.xyz);
        if (cos_x <= 0.0) return;
        float v = shadows ? ortho_visibility(p.xyz, n, info.z) : 1.0;
        e = u_push.d.power_bias.rgb * (cos_x * v);
    } else {
        vec3 rel = p.xyz - u_push.d.origin_near.xyz;
        float d2 = dot(rel, rel);
        vec3 w = rel * inversesqrt(d2);  // from the light sample to the receiver
        float cos_x = dot(n, -w);
        vec3 ln = u_push.d.normal_far.xyz;
        float cos_y = dot(ln, ln) > 0.0 ? dot(ln, w) : 1.0;
        if (cos_x <= 0.0 || cos_y <= 0.0) return;
        float v = shadows ? cube_visibility(rel, n, sqrt(d2), info.z) : 1.0;
        e = u_push.d.power_bias.rgb * (cos_x * cos_y * v / d2);
        // zero rows (unshaped): focus and cone off, the factor 1
        e *= shaping_factor(dot(w, u_push.d.row0.xyz), u_push.d.row0.w, u_push.d.row1.rgb, u_push.d.row2);
        if (u_push.d.row2.w > 0.0) {  // the IES profile at base row2.w - 1 (glsl/include/ies_tables.glsl)
            g_ies_base = uint(u_push.d.row2.w) - 1u;
            e *= ies_factor(w, u_push.d.row0.xyz);
        }
    }
    imageStore(s_frame_irradiance, px, imageLoad(s_frame_irradiance, px) + vec4(e, 0.0));
}
