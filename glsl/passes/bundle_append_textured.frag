#version 450
#extension GL_GOOGLE_include_directive : require
// Linked-list append with textured opacity: each fragment is kept by its triangle's
// opacity texture at its st (a cutout, or stochastically), or its constant opacity
// (bundle_append.glsl, opacity_texture.glsl).
#define BUNDLE_STOCHASTIC_OPACITY
#define BUNDLE_OPACITY_TEXTURE
#include "bundle_append.glsl"

void main() {
    append_fragment();
}
