#version 450
#extension GL_GOOGLE_include_directive : require
// The display image, clamped (see tonemap_pass.glsl).
#include "tonemap_pass.glsl"
