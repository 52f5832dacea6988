#version 450
#extension GL_GOOGLE_include_directive : require
// Offline view of a bake: world positions through the USD camera's projection.
#include "generated/layouts.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec2 in_lightmap_uv;
layout(location = 2) in vec3 in_albedo;
layout(location = 3) in vec3 in_emission;
layout(location = 4) in vec4 in_normal_order;  // face normal (xyz), SH order of the mesh's light maps (w)
layout(location = 5) in vec2 in_albedo_st;  // the albedo texture's st (its UsdTransform2d applied)
layout(location = 6) in vec2 in_emission_st;
layout(location = 7) in vec2 in_opacity_st;  // the opacity texture's st (zeros without one)
layout(location = 8) in vec2 in_normal_st;  // the normal map's st (zeros without one)
layout(location = 0) out vec2 v_uv;
layout(location = 1) flat out vec3 v_albedo;
layout(location = 2) flat out vec3 v_emission;
layout(location = 3) flat out vec4 v_normal_order;
layout(location = 4) out vec2 v_albedo_st;
layout(location = 5) out vec2 v_emission_st;
layout(location = 6) flat out uint v_prim;
layout(location = 7) out vec2 v_opacity_st;
layout(location = 8) out vec2 v_normal_st;

void main() {
    vec4 p = vec4(in_position, 1.0);
    gl_Position = vec4(dot(u_push.r.row0, p), dot(u_push.r.row1, p), dot(u_push.r.row2, p), dot(u_push.r.row3, p));
    v_uv = in_lightmap_uv;
    v_albedo = in_albedo;
    v_emission = in_emission;
    v_normal_order = in_normal_order;
    v_albedo_st = in_albedo_st;
    v_emission_st = in_emission_st;
    v_opacity_st = in_opacity_st;
    v_normal_st = in_normal_st;
    v_prim = uint(gl_VertexIndex) / 3u;  // non-indexed triangle soup
}
