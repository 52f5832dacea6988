#version 450
#extension GL_GOOGLE_include_directive : require
// bundle.tese for the textured-opacity append variant: also passes the opacity st.
#define BUNDLE_OPACITY_TEXTURE
#include "bundle_tessellate.glsl"
