// Append this fragment to its pixel's linked list (Yang et al. 2010).
// The counter counts every fragment; only those below node_capacity are written, so an
// overflow is detected by the host (appended > capacity) and never writes out of bounds.
//
// Depth: for input triangles (no tessellation) the pixel's ray is intersected exactly
// with the triangle's plane. Interpolated attributes are not precise enough: NVIDIA's
// interpolation was measured 0.007 off (0.4 % of the scene radius) on steep triangles,
// lavapipe's 4e-5. Tessellated triangles have no stored plane and use the interpolated
// depth (define BUNDLE_INTERPOLATED_DEPTH).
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

void append_fragment() {
    uint index = atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
    if (index >= BUNDLE.node_capacity) {
        return;
    }
    uint previous = imageAtomicExchange(s_heads, ivec2(gl_FragCoord.xy), index);
    uint facing = gl_FrontFacing ? FACING_BIT : 0u;
    s_nodes.nodes[index] = BundleNode(fragment_depth(), (v_prim & PRIM_MASK) | facing, previous);
}

#endif
