#version 450
#extension GL_GOOGLE_include_directive : require
// Outgoing radiance of a diffuse surface lit by its bake: albedo / pi * E + emission,
// times the camera's linear exposure. E is the baked irradiance map (L0), or, where the
// mesh has SH light maps (order v_normal_order.w), the cosine-lobe convolution of the
// incident radiance's SH coefficients at the pixel's normal (Ramamoorthi & Hanrahan 2001),
// clamped at zero (an L2 reconstruction rings slightly negative below the horizon).
#include "generated/layouts.glsl"
#include "sh.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(set = 0, binding = RENDER_BINDING_IRRADIANCE) uniform sampler2D u_irradiance;
layout(set = 0, binding = RENDER_BINDING_SH) uniform sampler2D u_sh;
layout(location = 0) in vec2 v_uv;
layout(location = 1) flat in vec3 v_albedo;
layout(location = 2) flat in vec3 v_emission;
layout(location = 3) flat in vec4 v_normal_order;
layout(location = 0) out vec4 out_color;

// Irradiance from the coefficient maps laid side by side in u_sh (grid of columns x rows
// maps); each lookup is clamped half a texel inside its map so bilinear taps never reach
// the neighbouring coefficient.
vec3 sh_irradiance(vec2 uv, vec3 normal, uint order) {
    float y[SH_MAX_COEFFICIENTS];
    sh_l2(normalize(normal), y);
    uvec2 grid = u_push.r.sh_grid.yz;
    vec2 cell = vec2(textureSize(u_sh, 0)) / vec2(grid);
    vec2 inside = clamp(uv * cell, vec2(0.5), cell - 0.5);
    vec3 e = vec3(0.0);
    for (uint k = 0u; k < sh_coefficients(order); k++) {
        vec2 corner = vec2(float(k % grid.x), float(k / grid.x)) * cell;
        e += sh_cosine_lobe(k) * y[k] * textureLod(u_sh, (corner + inside) / (cell * vec2(grid)), 0.0).rgb;
    }
    return max(e, vec3(0.0));
}

void main() {
    uint order = min(uint(v_normal_order.w + 0.5), u_push.r.sh_grid.x);
    vec3 e = order == 0u ? textureLod(u_irradiance, v_uv, 0.0).rgb : sh_irradiance(v_uv, v_normal_order.xyz, order);
    out_color = vec4((v_albedo / 3.14159265358979 * e + v_emission) * u_push.r.exposure.x, 1.0);
}
