#version 450
#extension GL_GOOGLE_include_directive : require
// Linked-list append for tessellated triangles: interpolated depth (no stored plane).
#define BUNDLE_INTERPOLATED_DEPTH
#include "bundle_append.glsl"

void main() {
    append_fragment();
}
