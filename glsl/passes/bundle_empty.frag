#version 450
#extension GL_GOOGLE_include_directive : require
// Benchmark reference: rasterization with an empty fragment shader.
#include "bundle_fragment.glsl"

void main() {
}
