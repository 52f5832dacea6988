#version 450
#extension GL_GOOGLE_include_directive : require
// Outgoing radiance of each pixel, times the exposure: a Lambertian surface of albedo
// rho under irradiance E leaves L = rho / pi E (UsdPreviewSurface diffuse), plus its
// emission, plus rho L_dome for an unoccluded constant DomeLight (its irradiance is
// pi L_dome), plus the GI stage's indirect radiance when there is one (flags.x). Pixels
// with no surface show the background radiance: the DomeLight's, times its lat-long
// texture along the pixel's ray when it has one (background.w; the layout of
// usd_io.lights.dome_direction_to_pixel, as glsl/include/lightmap.glsl's dome_radiance).
#include "generated/layouts.glsl"

layout(local_size_x = FRAME_GROUP_SIZE, local_size_y = FRAME_GROUP_SIZE) in;
layout(push_constant) uniform ComposePushBlock { ComposePush c; } u_push;
layout(set = 0, binding = FRAME_BINDING_GB_POSITION) uniform sampler2D u_gb_position;
layout(set = 0, binding = FRAME_BINDING_GB_ALBEDO) uniform sampler2D u_gb_albedo;
layout(set = 0, binding = FRAME_BINDING_GB_EMISSION) uniform sampler2D u_gb_emission;
layout(set = 0, binding = FRAME_BINDING_FRAME_IRRADIANCE, rgba32f) uniform readonly image2D s_frame_irradiance;
layout(set = 0, binding = FRAME_BINDING_FRAME_RADIANCE, rgba32f) uniform writeonly image2D s_frame_radiance;
layout(set = 0, binding = FRAME_BINDING_INDIRECT) uniform sampler2D u_indirect;
layout(set = 0, binding = FRAME_BINDING_SKY) uniform sampler2D u_sky;

const float kPi = 3.14159265358979;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(s_frame_radiance);
    if (px.x >= size.x || px.y >= size.y) return;
    vec3 l = u_push.c.background.rgb;
    if (u_push.c.background.w != 0.0) {
        vec2 p = vec2(px) + 0.5;  // the pixel's centre
        vec3 d = normalize(u_push.c.sky_origin.xyz + p.x * u_push.c.sky_x.xyz + p.y * u_push.c.sky_y.xyz);
        float u = fract(0.5 - atan(d.x, d.z) / (2.0 * kPi));
        float v = acos(clamp(d.y, -1.0, 1.0)) / kPi;
        l *= textureLod(u_sky, vec2(u, v), 0.0).rgb;
    }
    if (texelFetch(u_gb_position, px, 0).w != 0.0) {
        vec3 albedo = texelFetch(u_gb_albedo, px, 0).rgb;
        vec3 e = imageLoad(s_frame_irradiance, px).rgb;
        l = albedo / kPi * e + texelFetch(u_gb_emission, px, 0).rgb + albedo * u_push.c.ambient.rgb;
        if (u_push.c.flags.x != 0u) l += texelFetch(u_indirect, px, 0).rgb;
    }
    imageStore(s_frame_radiance, px, vec4(l * u_push.c.exposure.x, 1.0));
}
