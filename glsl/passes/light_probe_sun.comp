#version 450
#extension GL_GOOGLE_include_directive : require
// Light probes lit by a DistantLight: the bundle runs along the light's direction of
// travel d, so its list is the light's shadow map (as in distant_light.comp): a probe in
// front of every fragment of its pixel receives the light's perpendicular irradiance
// (u_exchange's light_irradiance, the light's radiance integrated over its disk) from
// direction -d. One sample a bundle; the host divides by the bundles.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"
#include "light_probe.glsl"

layout(local_size_x = 64) in;

void main() {
    uint probe = gl_GlobalInvocationID.x;
    if (probe >= light_probe_count()) return;
    ivec2 pixel;
    float depth;
    if (!light_probe_pixel(probe, pixel, depth)) return;
    uint head = imageLoad(s_heads, pixel).x;
    if (head != NODE_NONE && s_nodes.nodes[head].depth < depth) return;
    light_probe_receive(probe, u_exchange.x.light_irradiance.rgb, -BUNDLE.axis_d.xyz);
}
