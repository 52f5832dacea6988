#version 450
#extension GL_GOOGLE_include_directive : require
// Depth of the scene on one face of the cube shadow map around a light sample, and the
// triangle id (non-indexed triangle soup) for the fragment stage: shadow_cube_id.frag
// writes it, the stochastic-transparency variant also keeps or drops the fragment.
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"

#include "shadow_sample.glsl"
layout(location = 0) in vec3 in_position;
layout(location = 0) flat out uint v_prim;

void main() {
    vec3 rel = in_position - SAMPLE.origin_near.xyz;
    gl_Position = cube_face_clip(rel, SAMPLE_FACE, SAMPLE.origin_near.w, SAMPLE.normal_far.w);
    v_prim = uint(gl_VertexIndex) / 3u;
}
