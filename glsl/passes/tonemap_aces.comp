#version 450
#extension GL_GOOGLE_include_directive : require
// The display image through the ACES filmic curve (see tonemap_pass.glsl).
#define TONEMAP_ACES
#include "tonemap_pass.glsl"
