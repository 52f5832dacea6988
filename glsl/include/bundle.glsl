// Resources and projection shared by every ray-bundle pass.
// A bundle looks along axis_d; the image plane spans [-radius, radius] along axis_u
// (pixel x) and axis_v (pixel y) around its centre, shifted by `jitter` (a sector's
// focus centre plus the sub-pixel jitter) from the scene's centre. Positions arrive relative to the bounding-sphere centre
// (subtracted in float64 on the host), which keeps depth precise far from the origin.
#ifndef RBVK_BUNDLE_GLSL
#define RBVK_BUNDLE_GLSL

#include "generated/layouts.glsl"

// One parameter slot per direction of a batch; the push constants say which slot (and
// which tile) a pass works on, so one recorded command buffer serves many directions.
layout(std140, set = 0, binding = BUNDLE_BINDING_PARAMS) uniform BundleParamsBlock {
    BundleParams p[BATCH_SLOTS];
} u_params;

layout(push_constant) uniform TilePushBlock {
    TilePush tile;
} u_push;

#define BUNDLE u_params.p[u_push.tile.slot]

// Plane coordinates (s, t) of the centre of pixel `pixel` (tile-local) of this bundle.
vec2 pixel_plane_point(vec2 pixel) {
    float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    return (pixel + 0.5 + vec2(u_push.tile.x0, u_push.tile.y0)) * pixel_size - BUNDLE.radius + BUNDLE.jitter;
}

// Clip-space position of a centre-relative point on the whole image plane, and its depth.
// Tiles differ only in the viewport (the plane shifted by the tile origin), so the same
// vertex lands on the same sub-pixel position in every tile.
// z is a constant: the passes use no depth test and no depth attachment, so a fixed z
// inside [0, 1] means no fragment is ever clipped by depth (displaced geometry included).
vec4 bundle_clip_position(vec3 p, out float depth) {
    float s = dot(p, BUNDLE.axis_u.xyz) - BUNDLE.jitter.x;
    float t = dot(p, BUNDLE.axis_v.xyz) - BUNDLE.jitter.y;
    depth = dot(p, BUNDLE.axis_d.xyz);
    return vec4(vec2(s, t) / BUNDLE.radius, 0.5, 1.0);
}

#endif
