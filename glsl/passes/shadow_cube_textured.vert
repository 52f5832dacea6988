#version 450
#extension GL_GOOGLE_include_directive : require
// shadow_cube.vert for scenes with an opacity texture: also passes the triangle id and
// the opacity texture's st of each corner (perspective-correct) to the fragment stage.
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"
#include "shadow_opacity.glsl"

#include "shadow_sample.glsl"
layout(location = 0) in vec3 in_position;
layout(location = 0) flat out uint v_prim;
layout(location = 1) out vec2 v_st;

void main() {
    vec3 rel = in_position - SAMPLE.origin_near.xyz;
    gl_Position = cube_face_clip(rel, SAMPLE_FACE, SAMPLE.origin_near.w, SAMPLE.normal_far.w);
    v_prim = uint(gl_VertexIndex) / 3u;
    v_st = opacity_corner_st(v_prim, uint(gl_VertexIndex) % 3u);
}
