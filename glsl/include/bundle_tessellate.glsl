// The bundle tessellation-evaluation stage (bundle.tese, bundle_textured.tese): Phong
// tessellation and height-map displacement, then the bundle projection. `ccw` keeps the
// input winding, so front-facing still means dot(n, d) < 0. With BUNDLE_OPACITY_TEXTURE
// it also passes the opacity texture's st at the micro-vertex's barycentrics on the
// input triangle (the textured-opacity append variant).
#ifndef RBVK_BUNDLE_TESSELLATE_GLSL
#define RBVK_BUNDLE_TESSELLATE_GLSL
#include "bundle.glsl"
#include "tessellation.glsl"

layout(triangles, equal_spacing, ccw) in;
layout(location = 0) in vec3 c_position[];
layout(location = 1) in vec3 c_normal[];
layout(location = 2) in vec2 c_uv[];
layout(location = 3) patch in uint c_triangle;
layout(location = 0) noperspective out float v_depth;
layout(location = 1) flat out uint v_prim;

layout(set = 0, binding = BUNDLE_BINDING_HEIGHT_MAP) uniform sampler2D u_height_map;
#ifdef BUNDLE_OPACITY_TEXTURE
#include "bundle_opacity.glsl"
layout(location = 2) noperspective out vec2 v_st;
#endif

void main() {
    vec3 b = gl_TessCoord;
    vec3 p = surface_point(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1], c_normal[2],
                           c_uv[0], c_uv[1], c_uv[2], b, BUNDLE.phong_alpha, BUNDLE.displacement_scale,
                           u_height_map);
    gl_Position = bundle_clip_position(p, v_depth);
    v_prim = c_triangle;  // the patch's input triangle
#ifdef BUNDLE_OPACITY_TEXTURE
    v_st = b.x * opacity_corner_st(c_triangle, 0u) + b.y * opacity_corner_st(c_triangle, 1u)
         + b.z * opacity_corner_st(c_triangle, 2u);
#endif
}

#endif
