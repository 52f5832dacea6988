// The light sample a cube shadow map and its texel lookup serve: the area-light pass
// records a batch's samples once (rbvk/passes/area_light.py) and writes their records into
// s_shadow_samples each run, so the push constants say only which record, and which face.
#ifndef RBVK_SHADOW_SAMPLE_GLSL
#define RBVK_SHADOW_SAMPLE_GLSL

layout(push_constant) uniform ShadowPushBlock { ShadowPush p; } u_push;
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_SAMPLES) readonly buffer ShadowSampleBuffer {
    ShadowSample s[];
} s_shadow_samples;

#define SAMPLE s_shadow_samples.s[u_push.p.sample_face.x]
#define SAMPLE_FACE u_push.p.sample_face.y

#endif
