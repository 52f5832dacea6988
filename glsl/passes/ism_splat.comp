#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect shadow maps, step 1: every scene point (of the map's subset) is splatted into
// every VPL's paraboloid map, keeping the nearest distance (atomicMin on the float's
// bits: non-negative floats order like their bit patterns). A point stands for a disc of
// radius point_radius; its splat covers the texels that disc spans at its distance (the
// paraboloid has (S / 2) / (1 + cos theta) texels a radian), up to 7 x 7, so that near
// surfaces, whose points are sparse in the map, leave no holes for farther points to
// show through.
#include "generated/layouts.glsl"
#include "ism.glsl"

layout(local_size_x = 64) in;
layout(push_constant) uniform IsmPushBlock { IsmPush s; } u_push;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_POINTS) readonly buffer IsmPointBuffer {
    vec4 p[];  // [point] centre-relative position (xyz)
} s_ism_points;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_SPLAT) buffer IsmSplatBuffer {
    uint bits[];  // [vpl][texel] floatBitsToUint(distance); +inf bits where empty
} s_ism_splat;

void main() {
    uint i = gl_GlobalInvocationID.x, vpl = gl_WorkGroupID.y;
    if (i >= u_push.s.point_count || i % u_push.s.point_stride != vpl % u_push.s.point_stride) return;
    Vpl v = s_ism_vpls.vpls[vpl];
    vec3 d = s_ism_points.p[i].xyz - v.position.xyz;
    float dist = length(d);
    if (dist <= 0.0) return;
    vec3 dir = d / dist;
    if (dot(dir, v.normal.xyz) <= 0.0) return;  // behind the VPL's surface (and the surface itself)
    uint size = u_push.s.map_size;
    uint centre = ism_texel(v.normal.xyz, dir, size);
    float texels = u_push.s.point_radius / dist * 0.5 * float(size) / (1.0 + dot(dir, v.normal.xyz));
    int reach = min(int(texels), 3);
    ivec2 c = ivec2(centre % size, centre / size);
    uint bits = floatBitsToUint(dist), base = vpl * size * size;
    for (int y = max(c.y - reach, 0); y <= min(c.y + reach, int(size) - 1); y++) {
        for (int x = max(c.x - reach, 0); x <= min(c.x + reach, int(size) - 1); x++) {
            atomicMin(s_ism_splat.bits[base + uint(y) * size + uint(x)], bits);
        }
    }
}
