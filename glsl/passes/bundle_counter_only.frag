#version 450
#extension GL_GOOGLE_include_directive : require
// Benchmark reference: one global atomic per fragment and nothing else.
#include "bundle.glsl"
#include "bundle_fragment.glsl"
#include "bundle_lists.glsl"

void main() {
    atomicAdd(s_counters.c[u_push.tile.slot].appended, 1u);
}
