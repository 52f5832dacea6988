#ifndef RBVK_IES_TABLES_GLSL
#define RBVK_IES_TABLES_GLSL
// IES profiles in one float buffer, each an IesProfileHeader (IES_HEAD_FLOATS floats,
// its counts stored as uint bits) followed by its angles and candela
// (rbvk.passes.ies_tables.IesTables lays them out). The includer defines IES_VALUES as
// the buffer's float array and sets g_ies_base to a profile's first float before calling
// ies_factor (glsl/include/ies.glsl).

uint g_ies_base = 0u;

IesProfileHeader ies_header() {
    uint b = g_ies_base;
    IesProfileHeader h;
    h.frame_x_scale = vec4(IES_VALUES[b], IES_VALUES[b + 1u], IES_VALUES[b + 2u], IES_VALUES[b + 3u]);
    h.frame_y_normalize = vec4(IES_VALUES[b + 4u], IES_VALUES[b + 5u], IES_VALUES[b + 6u], IES_VALUES[b + 7u]);
    h.counts = uvec4(floatBitsToUint(IES_VALUES[b + 8u]), floatBitsToUint(IES_VALUES[b + 9u]),
                     floatBitsToUint(IES_VALUES[b + 10u]), floatBitsToUint(IES_VALUES[b + 11u]));
    return h;
}

float ies_data(uint i) { return IES_VALUES[g_ies_base + uint(IES_HEAD_FLOATS) + i]; }

#include "ies.glsl"

#endif
