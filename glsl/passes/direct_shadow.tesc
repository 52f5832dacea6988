#version 450
#extension GL_GOOGLE_include_directive : require
// Shadow maps of tessellated meshes: the G-buffer's level of this frame (CASTER set).
#include "generated/layouts.glsl"

layout(std140, set = CASTER_SET, binding = CASTER_BINDING_CASTER_LEVEL) uniform CasterLevelBlock {
    TessellationLevel t;
} u_caster_level;
layout(vertices = 3) out;
layout(location = 0) in vec3 v_position[];
layout(location = 1) in vec3 v_normal[];
layout(location = 2) in vec4 v_surface[];
layout(location = 0) out vec3 c_position[];
layout(location = 1) out vec3 c_normal[];
layout(location = 2) out vec4 c_surface[];

void main() {
    c_position[gl_InvocationID] = v_position[gl_InvocationID];
    c_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    c_surface[gl_InvocationID] = v_surface[gl_InvocationID];
    if (gl_InvocationID == 0) {
        float level = u_caster_level.t.level.x;
        gl_TessLevelOuter[0] = level;
        gl_TessLevelOuter[1] = level;
        gl_TessLevelOuter[2] = level;
        gl_TessLevelInner[0] = level;
    }
}
