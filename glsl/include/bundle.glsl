// Resources and projection shared by every ray-bundle pass.
// A bundle looks along axis_d; the image plane spans [-radius, radius] along axis_u
// (pixel x) and axis_v (pixel y). Positions arrive relative to the bounding-sphere centre
// (subtracted in float64 on the host), which keeps depth precise far from the origin.
#ifndef RBVK_BUNDLE_GLSL
#define RBVK_BUNDLE_GLSL

#include "generated/layouts.glsl"

layout(std140, set = 0, binding = BUNDLE_BINDING_PARAMS) uniform BundleParamsBlock {
    BundleParams p;
} u_params;

layout(push_constant) uniform TilePushBlock {
    TilePush tile;
} u_push;

// Clip-space position of a centre-relative point on the whole image plane, and its depth.
// Tiles differ only in the viewport (the plane shifted by the tile origin), so the same
// vertex lands on the same sub-pixel position in every tile.
// z is a constant: the passes use no depth test and no depth attachment, so a fixed z
// inside [0, 1] means no fragment is ever clipped by depth (displaced geometry included).
vec4 bundle_clip_position(vec3 p, out float depth) {
    float s = dot(p, u_params.p.axis_u.xyz);
    float t = dot(p, u_params.p.axis_v.xyz);
    depth = dot(p, u_params.p.axis_d.xyz);
    return vec4(vec2(s, t) / u_params.p.radius, 0.5, 1.0);
}

#endif
