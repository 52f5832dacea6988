#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light from a DistantLight: the light itself is a bundle along its direction of
// travel, and the bundle's first fragment of each ray is a shadow map. Every atlas
// texel's sample point is projected onto the bundle's image plane; it is lit when no
// fragment lies in front of it (its depth is within the bias of the first one), and
// then receives the light's perpendicular irradiance times its cosine. One invocation a
// texel; texels outside this tile are left to the tile that holds them.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"

layout(local_size_x = 64) in;

void main() {
    uint texel = gl_GlobalInvocationID.x;
    if (texel >= u_exchange.x.texel_count) return;
    vec4 normal = s_lightmap_points.p[2u * texel + 1u];
    if (normal.w == 0.0) return;
    vec3 d = BUNDLE.axis_d.xyz;
    float cosine = -dot(normal.xyz, d);
    if (cosine <= 0.0) return;

    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    // Lifted off its surface (normal offset) so the surface's own fragments, up to a
    // pixel away, never shadow it.
    vec3 x = s_lightmap_points.p[2u * texel].xyz + normal.xyz * (1.5 * pixel_size);
    vec2 st = vec2(dot(x, BUNDLE.axis_u.xyz), dot(x, BUNDLE.axis_v.xyz)) - BUNDLE.jitter;
    ivec2 pixel = ivec2(floor((st + BUNDLE.radius) / pixel_size)) - ivec2(u_push.tile.x0, u_push.tile.y0);
    if (any(lessThan(pixel, ivec2(0))) || pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) {
        return;
    }
    uint head = imageLoad(s_heads, pixel).x;  // lists run front to back after the walk
    if (head != NODE_NONE && dot(x, d) > s_nodes.nodes[head].depth + 0.5 * pixel_size) return;
    receive(texel, u_exchange.x.light_irradiance.rgb * cosine);
    // incident radiance integrated over the sun: its perpendicular irradiance, from -d
    receive_sh(texel, u_exchange.x.light_irradiance.rgb, -d, 1.0);
}
