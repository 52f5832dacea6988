#version 450
#extension GL_GOOGLE_include_directive : require
// G-buffer splitting: copy each pixel's position and normal to its class's block.
#include "generated/layouts.glsl"
#include "gather.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(set = GATHER_SET, binding = GATHER_BINDING_GBUFFER_POSITION) uniform sampler2D u_gbuffer_position;
layout(set = GATHER_SET, binding = GATHER_BINDING_GBUFFER_NORMAL) uniform sampler2D u_gbuffer_normal;
layout(set = GATHER_SET, binding = GATHER_BINDING_SPLIT_POSITION, rgba32f) uniform writeonly image2D s_split_position;
layout(set = GATHER_SET, binding = GATHER_BINDING_SPLIT_NORMAL, rgba32f) uniform writeonly image2D s_split_normal;

void main() {
    uvec2 p = gl_GlobalInvocationID.xy;
    if (p.x >= u_push.s.width || p.y >= u_push.s.height) return;
    ivec2 q = ivec2(gather_split_of(p));
    imageStore(s_split_position, q, texelFetch(u_gbuffer_position, ivec2(p), 0));
    imageStore(s_split_normal, q, vec4(texelFetch(u_gbuffer_normal, ivec2(p), 0).xyz, 0.0));
}
