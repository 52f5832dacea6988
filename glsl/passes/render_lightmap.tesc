#version 450
#extension GL_GOOGLE_include_directive : require
// Uniform tessellation level of the render (the host chooses it so a displaced
// micro-triangle is no larger than a pixel where the surface is nearest the camera).
#include "generated/layouts.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(vertices = 3) out;
layout(location = 0) in vec3 v_position[];
layout(location = 1) in vec2 v_lightmap_uv[];
layout(location = 2) in vec3 v_albedo[];
layout(location = 3) in vec3 v_emission[];
layout(location = 4) in vec3 v_normal[];
layout(location = 5) in vec2 v_height_uv[];
layout(location = 6) in vec4 v_normal_order[];
layout(location = 7) in vec2 v_albedo_st[];
layout(location = 8) in vec2 v_emission_st[];
layout(location = 9) flat in uint v_prim[];
layout(location = 10) in vec2 v_opacity_st[];
layout(location = 11) in vec2 v_normal_st[];
layout(location = 0) out vec3 c_position[];
layout(location = 1) out vec2 c_lightmap_uv[];
layout(location = 2) out vec3 c_albedo[];
layout(location = 3) out vec3 c_emission[];
layout(location = 4) out vec3 c_normal[];
layout(location = 5) out vec2 c_height_uv[];
layout(location = 6) out vec4 c_normal_order[];
layout(location = 7) out vec2 c_albedo_st[];
layout(location = 8) out vec2 c_emission_st[];
layout(location = 9) out uint c_prim[];
layout(location = 10) out vec2 c_opacity_st[];
layout(location = 11) out vec2 c_normal_st[];

void main() {
    c_position[gl_InvocationID] = v_position[gl_InvocationID];
    c_lightmap_uv[gl_InvocationID] = v_lightmap_uv[gl_InvocationID];
    c_albedo[gl_InvocationID] = v_albedo[gl_InvocationID];
    c_emission[gl_InvocationID] = v_emission[gl_InvocationID];
    c_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    c_height_uv[gl_InvocationID] = v_height_uv[gl_InvocationID];
    c_normal_order[gl_InvocationID] = v_normal_order[gl_InvocationID];
    c_albedo_st[gl_InvocationID] = v_albedo_st[gl_InvocationID];
    c_emission_st[gl_InvocationID] = v_emission_st[gl_InvocationID];
    c_prim[gl_InvocationID] = v_prim[gl_InvocationID];
    c_opacity_st[gl_InvocationID] = v_opacity_st[gl_InvocationID];
    c_normal_st[gl_InvocationID] = v_normal_st[gl_InvocationID];
    if (gl_InvocationID == 0) {
        float level = u_push.r.tessellation.x;
        gl_TessLevelOuter[0] = level;
        gl_TessLevelOuter[1] = level;
        gl_TessLevelOuter[2] = level;
        gl_TessLevelInner[0] = level;
    }
}
