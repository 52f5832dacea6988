#version 450
#extension GL_GOOGLE_include_directive : require
// Imperfect ray-bundle tracing: only the total fragment count (the batch's exact count).
#include "bundle_splat.glsl"

void splat_emit(ivec2 local, ivec2 pixel, vec2 st, float depth, uint prim_facing) {
    atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
}
