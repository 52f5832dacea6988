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
layout(location = 0) out vec2 v_uv;
layout(location = 1) flat out vec3 v_albedo;
layout(location = 2) flat out vec3 v_emission;
layout(location = 3) flat out vec4 v_normal_order;

void main() {
    vec4 p = vec4(in_position, 1.0);
    gl_Position = vec4(dot(u_push.r.row0, p), dot(u_push.r.row1, p), dot(u_push.r.row2, p), dot(u_push.r.row3, p));
    v_uv = in_lightmap_uv;
    v_albedo = in_albedo;
    v_emission = in_emission;
    v_normal_order = in_normal_order;
}
