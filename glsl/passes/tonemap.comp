#version 450
#extension GL_GOOGLE_include_directive : require
// Display image: exposed linear radiance clamped to [0, 1] and sRGB-encoded (the same
// transfer function as the offline render's PNG), stored in an 8-bit UNORM image so a
// blit to a UNORM swapchain image shows exactly these values.
#include "generated/layouts.glsl"

layout(local_size_x = FRAME_GROUP_SIZE, local_size_y = FRAME_GROUP_SIZE) in;
layout(set = 0, binding = FRAME_BINDING_FRAME_RADIANCE, rgba32f) uniform readonly image2D s_frame_radiance;
layout(set = 0, binding = FRAME_BINDING_DISPLAY, rgba8) uniform writeonly image2D s_display;

vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, greaterThan(c, vec3(0.0031308)));
}

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(s_display);
    if (px.x >= size.x || px.y >= size.y) return;
    vec3 l = imageLoad(s_frame_radiance, px).rgb;
    imageStore(s_display, px, vec4(srgb_encode(l), 1.0));
}
