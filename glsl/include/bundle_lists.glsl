// The per-pixel linked lists: head-pointer image, node buffer, counters.
#ifndef RBVK_BUNDLE_LISTS_GLSL
#define RBVK_BUNDLE_LISTS_GLSL

#include "generated/layouts.glsl"

layout(set = 0, binding = BUNDLE_BINDING_HEADS, r32ui) uniform coherent uimage2D s_heads;

layout(std430, set = 0, binding = BUNDLE_BINDING_NODES) buffer BundleNodeBuffer {
    BundleNode nodes[];
} s_nodes;

layout(std430, set = 0, binding = BUNDLE_BINDING_COUNTERS) buffer BundleCounterBuffer {
    BundleCounters c[BATCH_SLOTS];  // one per direction slot of a batch
} s_counters;

#endif
