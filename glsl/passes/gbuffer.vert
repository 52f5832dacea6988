#version 450
#extension GL_GOOGLE_include_directive : require
// G-buffer raster of the dynamic renderer: centre-relative positions through the
// camera's centre-relative world-to-clip matrix; surface data passed on unchanged (the
// previous position is interpolated like the position, so it follows the same surface point).
#include "generated/layouts.glsl"

layout(push_constant) uniform GBufferPushBlock { GBufferPush g; } u_push;
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec3 in_albedo;
layout(location = 3) in vec3 in_emission;
layout(location = 4) in vec4 in_previous;  // position at the previous frame (xyz), object id (w)
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec3 v_albedo;
layout(location = 3) out vec3 v_emission;
layout(location = 4) out vec3 v_previous;
layout(location = 5) flat out float v_object;  // flat: ids compare exactly

void main() {
    vec4 p = vec4(in_position, 1.0);
    gl_Position = vec4(dot(u_push.g.row0, p), dot(u_push.g.row1, p), dot(u_push.g.row2, p), dot(u_push.g.row3, p));
    v_position = in_position;
    v_normal = in_normal;
    v_albedo = in_albedo;
    v_emission = in_emission;
    v_previous = in_previous.xyz;
    v_object = in_previous.w;
}
