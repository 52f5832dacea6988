#version 450
#extension GL_GOOGLE_include_directive : require
// Stochastic transparency in the cube shadow map (as bundle_append.glsl): a fragment of
// a triangle with opacity a casts a shadow with probability a, hashed from (light
// sample, pixel, triangle), so over the samples the light through it is 1 - a. Such a
// triangle's id carries SHADOW_ID_NOT_OPAQUE: area_light.comp tests it by depth, at the
// receiver's own texel only (its presence was drawn for that texel).
#include "generated/layouts.glsl"
#include "hash.glsl"

#include "shadow_sample.glsl"
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY) readonly buffer ShadowOpacityBuffer {
    float a[];  // probability that a ray meets each triangle
} s_shadow_opacity;
layout(location = 0) flat in uint v_prim;
layout(location = 0) out uint out_id;  // as shadow_cube_id.frag, SHADOW_ID_NOT_OPAQUE where a < 1

void main() {
    if (hash_uniform(SAMPLE.sh_order.y, uvec2(gl_FragCoord.xy), v_prim) >= s_shadow_opacity.a[v_prim]) {
        discard;
    }
    out_id = (v_prim + 1u) | (s_shadow_opacity.a[v_prim] < 1.0 ? SHADOW_ID_NOT_OPAQUE : 0u);
}
