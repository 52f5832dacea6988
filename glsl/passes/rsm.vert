#version 450
#extension GL_GOOGLE_include_directive : require
// Reflective shadow map raster: the scene seen from the light (one cube face per draw).
#include "generated/layouts.glsl"
#include "rsm.glsl"

layout(push_constant) uniform RsmPushBlock { RsmPush s; } u_push;
layout(location = 0) in vec3 in_position;
layout(location = 0) flat out uint v_prim;

void main() {
    v_prim = uint(gl_VertexIndex) / 3u;  // non-indexed draw: three corners a triangle
    gl_Position = rsm_clip(u_push.s, in_position);
}
