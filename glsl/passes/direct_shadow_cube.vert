#version 450
#extension GL_GOOGLE_include_directive : require
// Depth of the scene on one face of the cube shadow map around a point light sample.
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"

layout(push_constant) uniform DirectPushBlock { DirectPush d; } u_push;
layout(location = 0) in vec3 in_position;

void main() {
    vec3 rel = in_position - u_push.d.origin_near.xyz;
    gl_Position = cube_face_clip(rel, u_push.d.kind_face_size.y, u_push.d.origin_near.w, u_push.d.normal_far.w);
}
