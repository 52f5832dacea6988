#version 450
#extension GL_GOOGLE_include_directive : require
// Phong tessellation and height-map displacement of the bake (tessellation.glsl, the
// same functions as bundle.tese), then the camera's projection.
#include "generated/layouts.glsl"
#include "tessellation.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(triangles, equal_spacing, ccw) in;
layout(location = 0) in vec3 c_position[];
layout(location = 1) in vec2 c_lightmap_uv[];
layout(location = 2) in vec3 c_albedo[];
layout(location = 3) in vec3 c_emission[];
layout(location = 4) in vec3 c_normal[];
layout(location = 5) in vec2 c_height_uv[];
layout(location = 6) in vec4 c_normal_order[];
layout(location = 7) in vec2 c_albedo_st[];
layout(location = 8) in vec2 c_emission_st[];
layout(location = 9) in uint c_prim[];
layout(location = 10) in vec2 c_opacity_st[];
layout(location = 11) in vec2 c_normal_st[];
layout(location = 0) out vec2 v_uv;
layout(location = 1) flat out vec3 v_albedo;
layout(location = 2) flat out vec3 v_emission;
layout(location = 3) flat out vec4 v_normal_order;  // the face's normal for SH maps, as the plain path
layout(location = 4) out vec2 v_albedo_st;
layout(location = 5) out vec2 v_emission_st;
layout(location = 6) flat out uint v_prim;
layout(location = 7) out vec2 v_opacity_st;
layout(location = 8) out vec2 v_normal_st;

layout(set = 0, binding = RENDER_BINDING_DISPLACEMENT_HEIGHTS) uniform sampler2D u_displacement_heights;

void main() {
    vec3 b = gl_TessCoord;
    vec3 p = surface_point(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1], c_normal[2],
                           c_height_uv[0], c_height_uv[1], c_height_uv[2], b, u_push.r.tessellation.y,
                           u_push.r.tessellation.z, u_displacement_heights);
    vec4 q = vec4(p, 1.0);
    gl_Position = vec4(dot(u_push.r.row0, q), dot(u_push.r.row1, q), dot(u_push.r.row2, q), dot(u_push.r.row3, q));
    v_uv = b.x * c_lightmap_uv[0] + b.y * c_lightmap_uv[1] + b.z * c_lightmap_uv[2];
    v_albedo = c_albedo[0];
    v_emission = c_emission[0];
    v_normal_order = c_normal_order[0];
    v_albedo_st = b.x * c_albedo_st[0] + b.y * c_albedo_st[1] + b.z * c_albedo_st[2];
    v_emission_st = b.x * c_emission_st[0] + b.y * c_emission_st[1] + b.z * c_emission_st[2];
    v_prim = c_prim[0];
    v_opacity_st = b.x * c_opacity_st[0] + b.y * c_opacity_st[1] + b.z * c_opacity_st[2];
    v_normal_st = b.x * c_normal_st[0] + b.y * c_normal_st[1] + b.z * c_normal_st[2];
}
