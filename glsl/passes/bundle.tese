#version 450
#extension GL_GOOGLE_include_directive : require
// Phong tessellation and height-map displacement, then the bundle projection.
#include "bundle_tessellate.glsl"
