#version 450
#extension GL_GOOGLE_include_directive : require
// Uniform tessellation level from the bundle parameters (the host chooses it so a
// displaced micro-triangle is no larger than a bundle pixel).
#include "bundle.glsl"

layout(vertices = 3) out;
layout(location = 0) in vec3 v_position[];
layout(location = 1) in vec3 v_normal[];
layout(location = 2) in vec2 v_uv[];
layout(location = 3) flat in uint v_triangle[];
layout(location = 0) out vec3 c_position[];
layout(location = 1) out vec3 c_normal[];
layout(location = 2) out vec2 c_uv[];
layout(location = 3) patch out uint c_triangle;

void main() {
    c_position[gl_InvocationID] = v_position[gl_InvocationID];
    c_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    c_uv[gl_InvocationID] = v_uv[gl_InvocationID];
    if (gl_InvocationID == 0) {
        c_triangle = v_triangle[0];
        float level = BUNDLE.tess_level;
        gl_TessLevelOuter[0] = level;
        gl_TessLevelOuter[1] = level;
        gl_TessLevelOuter[2] = level;
        gl_TessLevelInner[0] = level;
    }
}
