#version 450
#extension GL_GOOGLE_include_directive : require
// Stochastic transparency in the cube shadow map (as bundle_append.glsl): a fragment of
// a triangle with opacity a casts a shadow with probability a, hashed from (light
// sample, pixel, triangle), so over the samples the light through it is 1 - a.
#include "generated/layouts.glsl"
#include "hash.glsl"

layout(push_constant) uniform ShadowPushBlock { ShadowPush s; } u_push;
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY) readonly buffer ShadowOpacityBuffer {
    float a[];  // probability that a ray meets each triangle
} s_shadow_opacity;
layout(location = 0) flat in uint v_prim;

void main() {
    if (hash_uniform(u_push.s.sh_order.y, uvec2(gl_FragCoord.xy), v_prim) >= s_shadow_opacity.a[v_prim]) {
        discard;
    }
}
