#version 450
#extension GL_GOOGLE_include_directive : require
// Radiance exchange into the irradiance accumulators alone (glsl/include/radiance_exchange.glsl):
// the bakes whose light maps are L0 never pay for the SH projection.
#define LIGHTMAP_SH 0
#include "radiance_exchange.glsl"
