// The tone-mapping pass's body, compiled as tonemap.comp (clamp) and tonemap_aces.comp.
// Display image: exposed linear radiance clamped to [0, 1] (or through the ACES curve
// when TONEMAP_ACES is defined: tonemap_aces.comp) and sRGB-encoded (the same transfer
// function as the offline render's PNG), stored in an 8-bit UNORM image so a blit to a
// UNORM swapchain image shows exactly these values.
#include "generated/layouts.glsl"
#include "tonemap.glsl"

layout(local_size_x = FRAME_GROUP_SIZE, local_size_y = FRAME_GROUP_SIZE) in;
layout(set = 0, binding = FRAME_BINDING_FRAME_RADIANCE, rgba32f) uniform readonly image2D s_frame_radiance;
layout(set = 0, binding = FRAME_BINDING_DISPLAY, rgba8) uniform writeonly image2D s_display;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(s_display);
    if (px.x >= size.x || px.y >= size.y) return;
    vec3 l = imageLoad(s_frame_radiance, px).rgb;
#ifdef TONEMAP_ACES
    l = aces_fitted(l);
#endif
    imageStore(s_display, px, vec4(srgb_encode(l), 1.0));
}
