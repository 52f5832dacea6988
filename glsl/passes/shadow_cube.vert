#version 450
#extension GL_GOOGLE_include_directive : require
// Depth of the scene on one face of the cube shadow map around a light sample.
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"

layout(push_constant) uniform ShadowPushBlock { ShadowPush s; } u_push;
layout(location = 0) in vec3 in_position;

void main() {
    vec3 rel = in_position - u_push.s.origin_near.xyz;
    gl_Position = cube_face_clip(rel, u_push.s.face_size_count_half.x, u_push.s.origin_near.w, u_push.s.normal_far.w);
}
