// Light-map resources shared by the passes that deposit light into atlas texels.
#ifndef RBVK_LIGHTMAP_GLSL
#define RBVK_LIGHTMAP_GLSL

#extension GL_EXT_shader_atomic_float : require
#include "bundle.glsl"
#include "sh.glsl"

layout(std140, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_EXCHANGE) uniform ExchangeParamsBlock {
    ExchangeParams x;
} u_exchange;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_TEXEL_PLANES) readonly buffer TexelPlaneBuffer {
    TexelPlane planes[];  // one a triangle (rbvk.passes.radiance_exchange.texel_planes)
} s_texel_planes;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_RADIANCE) readonly buffer RadianceBuffer {
    vec4 L[];  // [chain][texel] outgoing radiance of each texel's front side
} s_radiance;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_IRRADIANCE) buffer IrradianceBuffer {
    float e[];  // [chain][half][texel][r, g, b, samples]
} s_irradiance;

// Texel of the light map under the hit point of this pixel's ray with triangle `tri`, and
// the sub-cell of the texel it falls in (row-major, LIGHTMAP_SUPERSAMPLE^2 a texel). The
// atlas position is affine on the triangle's plane, so it is one plane per triangle
// (three vector loads, two dot products), not the corners' barycentrics.
uint texel_cell_of(uint tri, vec3 hit, out uint cell) {
    TexelPlane plane = s_texel_planes.planes[tri];
    vec3 offset = hit - plane.origin.xyz;
    vec2 texels = vec2(plane.origin.w + dot(plane.grad_x.xyz, offset), plane.grad_x.w + dot(plane.grad_y.xyz, offset));
    uvec2 size = uvec2(u_exchange.x.atlas_width, u_exchange.x.atlas_height);
    vec2 at = clamp(texels, vec2(0.0), vec2(size) - 1e-3);
    uvec2 t = uvec2(at);
    uvec2 sub = min(uvec2(fract(at) * float(LIGHTMAP_SUPERSAMPLE)), uvec2(LIGHTMAP_SUPERSAMPLE - 1));
    cell = sub.y * uint(LIGHTMAP_SUPERSAMPLE) + sub.x;
    return t.y * size.x + t.x;
}

uint texel_of(uint tri, vec3 hit) {
    uint cell;
    return texel_cell_of(tri, hit, cell);
}

// The chain this slot's direction serves: a batch may hold several independent chains of
// the stochastic iteration (rbvk.bake.iteration), chain_slots directions each, every chain
// with its own source radiance and half accumulators (one submission for all of them).
uint slot_chain() {
    return u_exchange.x.chain_slots == 0u ? 0u : u_push.tile.slot / u_exchange.x.chain_slots;
}

// The invocation's chain, set once by a pass that serves several (the radiance exchange:
// the division per deposit cost lavapipe, which has no vector integer division); 0 for
// passes of one chain.
uint g_chain = 0u;

// Outgoing radiance of `texel`'s front side in this invocation's chain.
vec3 source_radiance(uint texel) {
    return s_radiance.L[g_chain * u_exchange.x.texel_count + texel].rgb;
}

void receive(uint texel, vec3 radiance) {
    uint base = 4u * ((2u * g_chain + (u_push.tile.slot & 1u)) * u_exchange.x.texel_count + texel);
    atomicAdd(s_irradiance.e[base], radiance.r);
    atomicAdd(s_irradiance.e[base + 1u], radiance.g);
    atomicAdd(s_irradiance.e[base + 2u], radiance.b);
    // The sample count: no bake reads it, and on lavapipe every float atomic is a
    // compare-and-swap loop in the exchange pass, the bake's costliest stage.
    if (u_exchange.x.count_samples != 0u) atomicAdd(s_irradiance.e[base + 3u], 1.0);
}

layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_LIGHTMAP_POINTS) readonly buffer LightmapPointBuffer {
    vec4 p[];  // [texel]: sample point (xyz, centre-relative; w = its SH order), then normal (xyz; w = 0 if
               // uncovered, else 1 + the cut-off sub-cells, rbvk.bake.texel_validity)
} s_lightmap_points;

// Whether a fragment in sub-cell `cell` of `texel` deposits into it: the normal's w is 1
// plus the bits of the sub-cells the light-leak fix cut off (enclosed, or beyond a wall),
// 0 for uncovered and invalid texels.
bool cell_deposits(uint texel, uint cell) {
    float w = s_lightmap_points.p[2u * texel + 1u].w;
    return w != 0.0 && (((uint(w) - 1u) >> cell) & 1u) == 0u;
}

layout(set = EXCHANGE_SET, binding = EXCHANGE_BINDING_DOME) uniform sampler2D u_dome;

layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_SH) buffer ShBuffer {
    float c[];  // [half][texel][coefficient 0 .. (sh_order + 1)^2 - 1][r, g, b]
} s_sh;

// Whether receive_sh projects at all. A pass compiled with LIGHTMAP_SH 0 carries no SH
// code: on lavapipe its mere presence (a dynamically indexed local array) halves the
// exchange's speed even when sh_order is 0 at run time (BENCHMARKS.md section 39).
#ifndef LIGHTMAP_SH
#define LIGHTMAP_SH 1
#endif

// Adds the SH projection (order u_exchange.x.sh_order) of radiance arriving from
// direction `toward` (unit), with the per-sample weight `weight` (1 / cos for
// cosine-distributed bundle hits).
void receive_sh(uint texel, vec3 radiance, vec3 toward, float weight) {
#if LIGHTMAP_SH
    if (u_exchange.x.sh_order == 0u) return;
    float y[SH_MAX_COEFFICIENTS];
    sh_l2(toward, y);
    uint n = sh_coefficients(u_exchange.x.sh_order);
    uint base = 3u * n * ((u_push.tile.slot & 1u) * u_exchange.x.texel_count + texel);
    // the texel's own order (its mesh's): higher coefficients stay zero
    uint own = sh_texel_coefficients(s_lightmap_points.p[2u * texel].w, u_exchange.x.sh_order);
    for (uint k = 0u; k < own; k++) {
        float yk = y[k] * weight;
        atomicAdd(s_sh.c[base + 3u * k], radiance.r * yk);
        atomicAdd(s_sh.c[base + 3u * k + 1u], radiance.g * yk);
        atomicAdd(s_sh.c[base + 3u * k + 2u], radiance.b * yk);
    }
#endif
}

// The texel's sample-point normal (w = 1 where covered).
vec3 texel_normal(uint texel) {
    return s_lightmap_points.p[2u * texel + 1u].xyz;
}

// Radiance of the DomeLight arriving from world direction `toward` (unit, pointing at the
// dome). Lat-long layout of usd_io.lights.dome_direction_to_pixel: +Y pole at the top
// row, +Z at the centre column, +X at u = 0.25.
vec3 dome_radiance(vec3 toward) {
    vec3 scale = u_exchange.x.dome_radiance.rgb;
    if (u_exchange.x.dome_textured == 0u) return scale;
    vec3 l = normalize(toward.x * u_exchange.x.dome_row0.xyz + toward.y * u_exchange.x.dome_row1.xyz
                       + toward.z * u_exchange.x.dome_row2.xyz);
    float u = fract(0.5 - atan(l.x, l.z) / (2.0 * 3.14159265358979));
    float v = acos(clamp(l.y, -1.0, 1.0)) / 3.14159265358979;
    return scale * textureLod(u_dome, vec2(u, v), 0.0).rgb;
}

// Point of this pixel's ray at `depth`, centre-relative.
vec3 ray_point(ivec2 pixel, float depth) {
    vec2 st = pixel_plane_point(vec2(pixel));
    return st.x * BUNDLE.axis_u.xyz + st.y * BUNDLE.axis_v.xyz + depth * BUNDLE.axis_d.xyz;
}

#endif
