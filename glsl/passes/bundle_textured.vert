#version 450
#extension GL_GOOGLE_include_directive : require
// bundle.vert for the textured-opacity append variant: also passes the opacity
// texture's st of each corner (noperspective: the projection is orthographic).
#include "bundle.glsl"
#include "bundle_opacity.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 0) noperspective out float v_depth;
layout(location = 1) flat out uint v_prim;
layout(location = 2) noperspective out vec2 v_st;

void main() {
    gl_Position = bundle_clip_position(in_position, v_depth);
    v_prim = uint(gl_VertexIndex) / 3u;
    v_st = opacity_corner_st(v_prim, uint(gl_VertexIndex) % 3u);
}
