#version 450
#extension GL_GOOGLE_include_directive : require
// Outgoing radiance of a diffuse surface lit by its baked irradiance (L0 light maps):
// albedo / pi * E + emission, times the camera's linear exposure.
#include "generated/layouts.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(set = 0, binding = RENDER_BINDING_IRRADIANCE) uniform sampler2D u_irradiance;
layout(location = 0) in vec2 v_uv;
layout(location = 1) flat in vec3 v_albedo;
layout(location = 2) flat in vec3 v_emission;
layout(location = 0) out vec4 out_color;

void main() {
    vec3 e = textureLod(u_irradiance, v_uv, 0.0).rgb;
    out_color = vec4((v_albedo / 3.14159265358979 * e + v_emission) * u_push.r.exposure.x, 1.0);
}
