// Light probes on a bundle (rbvk/passes/light_probes.py): each probe is a point in empty
// space that a bundle line passes (the line of the bundle pixel it projects into), and
// the fragments of that pixel's list just before and just after it along the line are
// the surfaces it sees along -d and +d. Per probe and half (direction slot parity) the
// SH L2 of the incident radiance is summed (weight 1 a sample: the host scales by
// 4 pi / samples), and per probe the rays that reached it and those that met a back
// side (a probe inside a closed mesh sees back sides only).
#ifndef RBVK_LIGHT_PROBE_GLSL
#define RBVK_LIGHT_PROBE_GLSL

#include "generated/layouts.glsl"
#include "sh.glsl"

layout(std430, set = LIGHT_PROBE_SET, binding = LIGHT_PROBE_BINDING_LIGHT_PROBE_POINTS) readonly buffer
LightProbePointBuffer {
    vec4 p[];  // [probe]: position (xyz, centre-relative; w = 1, 0 skips the probe)
} s_light_probe_points;

layout(std430, set = LIGHT_PROBE_SET, binding = LIGHT_PROBE_BINDING_LIGHT_PROBE_SH) buffer LightProbeShBuffer {
    float c[];  // [half][probe][coefficient 0..8][r, g, b]
} s_light_probe_sh;

layout(std430, set = LIGHT_PROBE_SET, binding = LIGHT_PROBE_BINDING_LIGHT_PROBE_COUNTS) buffer LightProbeCountBuffer {
    uint c[];  // [probe]: rays through it, rays that met a back side
} s_light_probe_counts;

uint light_probe_count() {
    return uint(s_light_probe_points.p.length());
}

// The probe's pixel in this tile of the bundle and its depth along d; false where
// another tile holds it (or the probe is skipped).
bool light_probe_pixel(uint probe, out ivec2 pixel, out float depth) {
    vec4 x = s_light_probe_points.p[probe];
    if (x.w == 0.0) return false;
    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    vec2 st = vec2(dot(x.xyz, BUNDLE.axis_u.xyz), dot(x.xyz, BUNDLE.axis_v.xyz)) - BUNDLE.jitter;
    pixel = ivec2(floor((st + BUNDLE.radius) / pixel_size)) - ivec2(u_push.tile.x0, u_push.tile.y0);
    depth = dot(x.xyz, BUNDLE.axis_d.xyz);
    return all(greaterThanEqual(pixel, ivec2(0))) && pixel.x < int(u_push.tile.width)
           && pixel.y < int(u_push.tile.height);
}

// Adds radiance arriving from direction `toward` (unit, from the probe to the source).
void light_probe_receive(uint probe, vec3 radiance, vec3 toward) {
    float y[SH_MAX_COEFFICIENTS];
    sh_l2(toward, y);
    uint base = 27u * ((u_push.tile.slot & 1u) * light_probe_count() + probe);
    for (uint k = 0u; k < 9u; k++) {
        atomicAdd(s_light_probe_sh.c[base + 3u * k], radiance.r * y[k]);
        atomicAdd(s_light_probe_sh.c[base + 3u * k + 1u], radiance.g * y[k]);
        atomicAdd(s_light_probe_sh.c[base + 3u * k + 2u], radiance.b * y[k]);
    }
}

#endif
