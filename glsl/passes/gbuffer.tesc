#version 450
#extension GL_GOOGLE_include_directive : require
// Uniform tessellation level of the G-buffer (the host chooses it each frame so a
// micro-triangle is no larger than a pixel where the tessellated meshes come nearest).
#include "generated/layouts.glsl"

layout(push_constant) uniform GBufferPushBlock { GBufferPush g; } u_push;
layout(vertices = 3) out;
layout(location = 0) in vec3 v_position[];
layout(location = 1) in vec3 v_albedo[];
layout(location = 2) in vec3 v_emission[];
layout(location = 3) in vec4 v_previous[];
layout(location = 4) in vec3 v_normal[];
layout(location = 5) in vec3 v_previous_normal[];
layout(location = 6) in vec4 v_surface[];
layout(location = 0) out vec3 c_position[];
layout(location = 1) out vec3 c_albedo[];
layout(location = 2) out vec3 c_emission[];
layout(location = 3) out vec4 c_previous[];
layout(location = 4) out vec3 c_normal[];
layout(location = 5) out vec3 c_previous_normal[];
layout(location = 6) out vec4 c_surface[];

void main() {
    c_position[gl_InvocationID] = v_position[gl_InvocationID];
    c_albedo[gl_InvocationID] = v_albedo[gl_InvocationID];
    c_emission[gl_InvocationID] = v_emission[gl_InvocationID];
    c_previous[gl_InvocationID] = v_previous[gl_InvocationID];
    c_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    c_previous_normal[gl_InvocationID] = v_previous_normal[gl_InvocationID];
    c_surface[gl_InvocationID] = v_surface[gl_InvocationID];
    if (gl_InvocationID == 0) {
        float level = u_push.g.tessellation.x;
        gl_TessLevelOuter[0] = level;
        gl_TessLevelOuter[1] = level;
        gl_TessLevelOuter[2] = level;
        gl_TessLevelInner[0] = level;
    }
}
