// Append this fragment to its pixel's linked list (Yang et al. 2010).
// The counter counts every fragment; only those below node_capacity are written, so an
// overflow is detected by the host (appended > capacity) and never writes out of bounds.
//
// Depth: for input triangles (no tessellation) the pixel's ray is intersected exactly
// with the triangle's plane. Interpolated attributes are not precise enough: NVIDIA's
// interpolation was measured 0.007 off (0.4 % of the scene radius) on steep triangles,
// lavapipe's 4e-5. Tessellated triangles have no stored plane and use the interpolated
// depth (define BUNDLE_INTERPOLATED_DEPTH).
//
// Stochastic transparency (Enderton et al. 2010; define BUNDLE_STOCHASTIC_OPACITY): a
// fragment of a triangle with opacity a is kept with probability a, decided by a hash of
// (direction seed, pixel, triangle), so over many directions light behind it is
// transmitted by 1 - a on average, unbiased. A cutout is opacity 0 or 1 (set by the host).
// With BUNDLE_OPACITY_TEXTURE too (only when a material's opacity is a texture), a
// triangle with an opacity texture looks it up at the fragment's st (v_st, from the
// textured vertex / tessellation stage) instead: a cutout where opacityThreshold > 0,
// else the same stochastic decision with the texture's opacity.
#ifndef RBVK_BUNDLE_APPEND_GLSL
#define RBVK_BUNDLE_APPEND_GLSL

#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "bundle_fragment.glsl"

#ifndef BUNDLE_INTERPOLATED_DEPTH
layout(std430, set = 0, binding = BUNDLE_BINDING_PLANES) readonly buffer TrianglePlaneBuffer {
    TrianglePlane planes[];
} s_planes;

float fragment_depth() {
    vec4 plane = s_planes.planes[v_prim].plane;
    // gl_FragCoord.xy is the pixel centre (x + 0.5, y + 0.5) within the tile.
    vec2 st = pixel_plane_point(floor(gl_FragCoord.xy));
    float nd = dot(plane.xyz, BUNDLE.axis_d.xyz);
    float along = plane.w - st.x * dot(plane.xyz, BUNDLE.axis_u.xyz) - st.y * dot(plane.xyz, BUNDLE.axis_v.xyz);
    // A rasterized triangle has a nonzero projection, so nd != 0; the clamp only guards
    // the bounding sphere against round-off on nearly edge-on triangles.
    return clamp(along / nd, -BUNDLE.depth_radius, BUNDLE.depth_radius);
}
#else
float fragment_depth() {
    return v_depth;
}
#endif

#ifdef BUNDLE_STOCHASTIC_OPACITY
#include "hash.glsl"
layout(std430, set = 0, binding = BUNDLE_BINDING_OPACITY) readonly buffer OpacityBuffer {
    float a[];  // probability that a ray meets each triangle
} s_opacity;

#ifdef BUNDLE_OPACITY_TEXTURE
#include "bundle_opacity.glsl"
layout(location = 2) noperspective in vec2 v_st;
#endif

bool fragment_present() {
    uvec2 pixel = uvec2(gl_FragCoord.xy) + uvec2(u_push.tile.x0, u_push.tile.y0);  // tile-independent
    float u = hash_uniform(BUNDLE.seed, pixel, v_prim);
#ifdef BUNDLE_OPACITY_TEXTURE
    return opacity_present(v_prim, v_st, s_opacity.a[v_prim], u);
#else
    return u < s_opacity.a[v_prim];
#endif
}
#endif

void append_fragment() {
#ifdef BUNDLE_STOCHASTIC_OPACITY
    if (!fragment_present()) {
        return;
    }
#endif
    uint index = atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
    if (index >= BUNDLE.node_capacity) {
        return;
    }
    uint previous = imageAtomicExchange(s_heads, ivec2(gl_FragCoord.xy), index);
    uint facing = gl_FrontFacing ? FACING_BIT : 0u;
    s_nodes.nodes[index] = BundleNode(fragment_depth(), (v_prim & PRIM_MASK) | facing, previous);
}

#endif
