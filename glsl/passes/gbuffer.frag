#version 450
#extension GL_GOOGLE_include_directive : require
// G-buffer targets (rbvk/render/gbuffer.py): position (w = 1: a surface was hit),
// shading normal turned towards the eye (surfaces are shaded on the side one sees),
// linear albedo (a = opacity), emitted radiance, and the point's previous position with
// its object id (motion).
#include "generated/layouts.glsl"

layout(push_constant) uniform GBufferPushBlock { GBufferPush g; } u_push;
layout(location = 0) in vec3 v_position;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec3 v_albedo;
layout(location = 3) in vec3 v_emission;
layout(location = 4) in vec3 v_previous;
layout(location = 5) flat in float v_object;
layout(location = 0) out vec4 out_position;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_albedo;
layout(location = 3) out vec4 out_emission;
layout(location = 4) out vec4 out_motion;

void main() {
    vec3 n = normalize(v_normal);
    if (dot(n, u_push.g.eye.xyz - v_position) < 0.0) n = -n;
    out_position = vec4(v_position, 1.0);
    out_normal = vec4(n, 0.0);
    out_albedo = vec4(v_albedo, 1.0);
    out_emission = vec4(v_emission, 1.0);
    out_motion = vec4(v_previous, v_object);
}
