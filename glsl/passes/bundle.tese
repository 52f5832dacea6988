#version 450
#extension GL_GOOGLE_include_directive : require
// Phong tessellation and height-map displacement, then the bundle projection.
// `ccw` keeps the input winding, so front-facing still means dot(n, d) < 0.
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

void main() {
    vec3 b = gl_TessCoord;
    vec3 p = surface_point(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1], c_normal[2],
                           c_uv[0], c_uv[1], c_uv[2], b, BUNDLE.phong_alpha, BUNDLE.displacement_scale,
                           u_height_map);
    gl_Position = bundle_clip_position(p, v_depth);
    v_prim = c_triangle;  // the patch's input triangle
}
