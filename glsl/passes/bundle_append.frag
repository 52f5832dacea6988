#version 450
#extension GL_GOOGLE_include_directive : require
// Linked-list append for input triangles: exact ray-plane depth.
#include "bundle_append.glsl"

void main() {
    append_fragment();
}
