#version 450
#extension GL_GOOGLE_include_directive : require
// Depth of the scene seen along a DistantLight: an orthographic map over the scene's
// bounding sphere (rows of its centre-relative world-to-clip matrix in the push block).
#include "generated/layouts.glsl"

layout(push_constant) uniform DirectPushBlock { DirectPush d; } u_push;
layout(location = 0) in vec3 in_position;

void main() {
    vec4 p = vec4(in_position, 1.0);
    gl_Position = vec4(dot(u_push.d.row0, p), dot(u_push.d.row1, p), dot(u_push.d.row2, p), dot(u_push.d.row3, p));
}
