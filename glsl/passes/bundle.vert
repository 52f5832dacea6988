#version 450
#extension GL_GOOGLE_include_directive : require
// Bundle vertex stage without tessellation: project each corner of a non-indexed
// triangle soup; the triangle id is gl_VertexIndex / 3, passed flat (so the fragment
// stage needs no gl_PrimitiveID and hence no geometry-shader feature).
#include "bundle.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 0) noperspective out float v_depth;
layout(location = 1) flat out uint v_prim;

void main() {
    gl_Position = bundle_clip_position(in_position, v_depth);
    v_prim = uint(gl_VertexIndex) / 3u;
}
