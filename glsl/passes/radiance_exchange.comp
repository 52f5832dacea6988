#version 450
#extension GL_GOOGLE_include_directive : require
#extension GL_EXT_shader_atomic_float : require
// Radiance exchange along one bundle (Hermes et al. 2010; the seed's RADIANCE EXCHANGE):
// walking a pixel's list front to back, consecutive fragments a (in front) and b see
// each other through empty space. A surface receives through its front side only:
//   - b front-facing (its normal points towards a): b receives a's outgoing radiance
//     towards +d, which leaves a's front side only if a is back-facing (else a's back);
//   - a back-facing (normal towards b): a receives b's outgoing radiance towards -d;
//   - the first fragment, if front-facing, and the last, if back-facing, see the dome.
// Back sides emit nothing (single-sided surfaces). Each received sample adds its
// radiance to the receiving texel's accumulator of this direction's half (even/odd
// direction slots), which the host scales by 2 pi a_pixel / (N A_texel): the hit density
// of a bundle on a surface is |cos| / a_pixel, so no cosine appears here, and each line
// serves both +d and -d, so N bundles sample 2N directions.
#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

layout(std140, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_EXCHANGE) uniform ExchangeParamsBlock {
    ExchangeParams x;
} u_exchange;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_POSITIONS) readonly buffer PositionBuffer {
    float p[];  // 9 floats a triangle, centre-relative, as the vertex buffer
} s_positions;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_LIGHTMAP_UVS) readonly buffer LightmapUvBuffer {
    vec2 uv[];  // 3 a triangle, in [0, 1]^2 of the atlas
} s_lightmap_uvs;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_RADIANCE) readonly buffer RadianceBuffer {
    vec4 L[];  // outgoing radiance of each texel's front side
} s_radiance;
layout(std430, set = EXCHANGE_SET, binding = EXCHANGE_BINDING_IRRADIANCE) buffer IrradianceBuffer {
    float e[];  // [half][texel][r, g, b, samples]
} s_irradiance;

vec3 vertex(uint tri, uint k) {
    uint base = 9u * tri + 3u * k;
    return vec3(s_positions.p[base], s_positions.p[base + 1u], s_positions.p[base + 2u]);
}

// Texel of the light map under the hit point of this pixel's ray with triangle `tri`.
uint texel_of(uint tri, vec3 hit) {
    vec3 a = vertex(tri, 0u), b = vertex(tri, 1u), c = vertex(tri, 2u);
    vec3 e0 = b - a, e1 = c - a, ep = hit - a;
    float d00 = dot(e0, e0), d01 = dot(e0, e1), d11 = dot(e1, e1);
    float d20 = dot(ep, e0), d21 = dot(ep, e1);
    float denom = d00 * d11 - d01 * d01;
    float w1 = (d11 * d20 - d01 * d21) / denom;
    float w2 = (d00 * d21 - d01 * d20) / denom;
    vec2 uv = (1.0 - w1 - w2) * s_lightmap_uvs.uv[3u * tri] + w1 * s_lightmap_uvs.uv[3u * tri + 1u]
              + w2 * s_lightmap_uvs.uv[3u * tri + 2u];
    uvec2 size = uvec2(u_exchange.x.atlas_width, u_exchange.x.atlas_height);
    uvec2 t = uvec2(clamp(uv * vec2(size), vec2(0.0), vec2(size) - 1.0));
    return t.y * size.x + t.x;
}

void receive(uint texel, vec3 radiance) {
    uint base = 4u * ((u_push.tile.slot & 1u) * u_exchange.x.texel_count + texel);
    atomicAdd(s_irradiance.e[base], radiance.r);
    atomicAdd(s_irradiance.e[base + 1u], radiance.g);
    atomicAdd(s_irradiance.e[base + 2u], radiance.b);
    atomicAdd(s_irradiance.e[base + 3u], 1.0);
}

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return;
    uint node = imageLoad(s_heads, pixel).x;
    if (node == NODE_NONE) return;

    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    vec2 st = (vec2(pixel) + 0.5 + vec2(u_push.tile.x0, u_push.tile.y0)) * pixel_size - BUNDLE.radius;
    vec3 ray = st.x * BUNDLE.axis_u.xyz + st.y * BUNDLE.axis_v.xyz;
    vec3 d = BUNDLE.axis_d.xyz;
    vec3 dome = u_exchange.x.dome_radiance.rgb;

    // The lists are sorted front to back by the walk.
    bool prev_front = false;  // previous fragment's facing
    uint prev_texel = 0u;
    bool first = true;
    while (node != NODE_NONE) {
        BundleNode n = s_nodes.nodes[node];
        bool front = (n.prim_facing & FACING_BIT) != 0u;
        uint texel = texel_of(n.prim_facing & PRIM_MASK, ray + n.depth * d);
        if (front) {
            // receives from the previous fragment's side that faces +d, or the dome
            vec3 incoming = first ? dome : (prev_front ? vec3(0.0) : s_radiance.L[prev_texel].rgb);
            receive(texel, incoming);
        }
        if (!first && !prev_front) {
            // the previous fragment is back-facing: its front side looks at this one
            receive(prev_texel, front ? s_radiance.L[texel].rgb : vec3(0.0));
        }
        prev_front = front;
        prev_texel = texel;
        first = false;
        node = n.next;
    }
    if (!prev_front) {
        receive(prev_texel, dome);  // the last fragment's front side sees the dome along +d
    }
}
