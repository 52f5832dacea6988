#version 450
#extension GL_GOOGLE_include_directive : require
// Linked-list append for tessellated triangles with textured opacity (bundle_append.glsl).
#define BUNDLE_INTERPOLATED_DEPTH
#define BUNDLE_STOCHASTIC_OPACITY
#define BUNDLE_OPACITY_TEXTURE
#include "bundle_append.glsl"

void main() {
    append_fragment();
}
