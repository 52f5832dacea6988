#version 450
#extension GL_GOOGLE_include_directive : require
// Radiance exchange into the irradiance and SH accumulators (glsl/include/radiance_exchange.glsl),
// for bakes with SH light maps.
#define LIGHTMAP_SH 1
#include "radiance_exchange.glsl"
