#version 450
#extension GL_GOOGLE_include_directive : require
// Textured opacity in the cube shadow map (as shadow_cube_stochastic.frag, per fragment
// at its st: opacity_texture.glsl): a cutout casts no shadow where opacity < threshold;
// otherwise a fragment casts one with probability = opacity, hashed from (light sample,
// pixel, triangle).
#include "generated/layouts.glsl"
#include "hash.glsl"
#include "shadow_opacity.glsl"

#include "shadow_sample.glsl"
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY) readonly buffer ShadowOpacityBuffer {
    float a[];  // the triangle's constant opacity (where it has no texture)
} s_shadow_opacity;
layout(location = 0) flat in uint v_prim;
layout(location = 0) out uint out_id;  // as shadow_cube_id.frag, SHADOW_ID_NOT_OPAQUE where a < 1
layout(location = 1) in vec2 v_st;

void main() {
    float u = hash_uniform(SAMPLE.sh_order.y, uvec2(gl_FragCoord.xy), v_prim);
    if (!opacity_present(v_prim, v_st, s_shadow_opacity.a[v_prim], u)) {
        discard;
    }
    // textured (a cutout, or a per-fragment probability) or partial: not opaque
    bool opaque = opacity_triangle(v_prim).texture < 0 && s_shadow_opacity.a[v_prim] >= 1.0;
    out_id = (v_prim + 1u) | (opaque ? 0u : SHADOW_ID_NOT_OPAQUE);
}
