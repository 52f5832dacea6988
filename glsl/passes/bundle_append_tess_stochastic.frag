#version 450
#extension GL_GOOGLE_include_directive : require
// Linked-list append for tessellated triangles with stochastic transparency: each fragment
// is kept with its triangle's opacity as probability (bundle_append.glsl).
#define BUNDLE_INTERPOLATED_DEPTH
#define BUNDLE_STOCHASTIC_OPACITY
#include "bundle_append.glsl"

void main() {
    append_fragment();
}
