// Imperfect ray-bundle tracing (the seed's point-based approximation of the scene, as in
// imperfect shadow maps, Ritschel et al. 2008): instead of rasterizing triangles, every
// scene point is splatted into the bundle's per-pixel lists. A point stands for a disc of
// radius r in its triangle's plane; a bundle pixel is covered when its ray meets the disc
// (an ellipse on the image plane, of semi-axes r and r |n.d|, cut at SPLAT_MAX_REACH
// pixels from the centre's pixel). Each covered pixel gets one fragment with what a
// rasterized triangle gives it (bundle_append.glsl): the exact depth where the pixel's
// ray meets the triangle's plane, the triangle id and the facing bit, so the list walk
// and every consumer read the lists unchanged. Discs of one surface overlap: a pixel may
// hold several fragments of one surface at one depth (the append skips most repeats;
// the walk orders what remains side by side; consumers skip a plane they stand on).
//
// The variants (per-block count, total count, append) run this same loop and differ only
// in splat_emit; `precise` keeps the coverage bit-identical between them, so the count
// bounds the append from above. One invocation per point; the tile's push constants
// restrict it to the tile's pixels.
#ifndef RBVK_BUNDLE_SPLAT_GLSL
#define RBVK_BUNDLE_SPLAT_GLSL

#include "bundle.glsl"
#include "bundle_lists.glsl"

layout(local_size_x = 64) in;

layout(std430, set = 0, binding = BUNDLE_BINDING_PLANES) readonly buffer TrianglePlaneBuffer {
    TrianglePlane planes[];
} s_planes;

layout(std430, set = SPLAT_SET, binding = SPLAT_BINDING_SPLAT_POINTS) readonly buffer SplatPointBuffer {
    SplatPoint points[];
} s_splat_points;

// One fragment: `local` is the tile-local pixel, `pixel` the image-plane one, `st` its
// ray's plane coordinates.
void splat_emit(ivec2 local, ivec2 pixel, vec2 st, float depth, uint prim_facing);

// The depth at which the ray through plane point `st` meets triangle `prim`'s plane, as
// the triangle path computes it (bundle_append.glsl's fragment_depth).
float plane_depth(uint prim, vec2 st) {
    vec4 plane = s_planes.planes[prim].plane;
    float along = plane.w - st.x * dot(plane.xyz, BUNDLE.axis_u.xyz) - st.y * dot(plane.xyz, BUNDLE.axis_v.xyz);
    return clamp(along / dot(plane.xyz, BUNDLE.axis_d.xyz), -BUNDLE.depth_radius, BUNDLE.depth_radius);
}

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(s_splat_points.points.length())) return;
    SplatPoint point = s_splat_points.points[i];
    uint prim = point.prim.x;
    vec4 plane = s_planes.planes[prim].plane;
    precise float nu = dot(plane.xyz, BUNDLE.axis_u.xyz);
    precise float nv = dot(plane.xyz, BUNDLE.axis_v.xyz);
    precise float nd = dot(plane.xyz, BUNDLE.axis_d.xyz);
    // Edge-on (|n.d| < 1e-6, under 0.0001 degree from grazing): the disc's ellipse has no
    // area, and neither would a triangle's projection.
    if (abs(nd) < 1e-6) return;
    float r = point.position.w;
    int res = int(BUNDLE.resolution);
    precise float pixel_size = 2.0 * BUNDLE.radius / float(BUNDLE.resolution);
    precise float a = dot(point.position.xyz, BUNDLE.axis_u.xyz);  // the centre on the plane
    precise float b = dot(point.position.xyz, BUNDLE.axis_v.xyz);
    // The disc's extent along u and v: r sqrt(1 - (n.u)^2) and r sqrt(1 - (n.v)^2); the
    // pixel centres inside, (x + 0.5) pixel_size - radius + jitter, widened by 1e-3 pixel
    // so no rounding of the bound drops a pixel the disc test keeps.
    precise float eu = r * sqrt(max(1.0 - nu * nu, 0.0)) / pixel_size + 1e-3;
    precise float ev = r * sqrt(max(1.0 - nv * nv, 0.0)) / pixel_size + 1e-3;
    precise float cu = (a - BUNDLE.jitter.x + BUNDLE.radius) / pixel_size - 0.5;
    precise float cv = (b - BUNDLE.jitter.y + BUNDLE.radius) / pixel_size - 0.5;
    ivec2 centre = ivec2(floor(cu + 0.5), floor(cv + 0.5));
    ivec2 lo = max(max(ivec2(ceil(cu - eu), ceil(cv - ev)), centre - SPLAT_MAX_REACH), ivec2(0));
    ivec2 hi = min(min(ivec2(floor(cu + eu), floor(cv + ev)), centre + SPLAT_MAX_REACH), ivec2(res - 1));
    ivec2 tile0 = ivec2(u_push.tile.x0, u_push.tile.y0);
    lo = max(lo, tile0);
    hi = min(hi, tile0 + ivec2(u_push.tile.width, u_push.tile.height) - 1);
    uint facing = nd < 0.0 ? FACING_BIT : 0u;  // the ray meets the front side (as gl_FrontFacing)
    precise float r2 = r * r;
    for (int y = lo.y; y <= hi.y; y++) {
        for (int x = lo.x; x <= hi.x; x++) {
            // This pixel's ray meets the disc's plane at offsets (du, dv, dl) from its centre.
            precise vec2 st = (vec2(x, y) + 0.5) * pixel_size - BUNDLE.radius + BUNDLE.jitter;
            precise float du = st.x - a;
            precise float dv = st.y - b;
            precise float dl = -(du * nu + dv * nv) / nd;
            precise float q = du * du + dv * dv + dl * dl;
            if (q > r2) continue;
            splat_emit(ivec2(x, y) - tile0, ivec2(x, y), st, plane_depth(prim, st), (prim & PRIM_MASK) | facing);
        }
    }
}

#endif
