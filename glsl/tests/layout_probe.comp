#version 450
#extension GL_GOOGLE_include_directive : require
// Writes a distinct value into every field of LayoutProbe / BundleNode / TexelPlane
// so the host can check its numpy dtypes read them back at the right offsets.
#include "generated/layouts.glsl"

layout(local_size_x = 1) in;

layout(std430, set = 0, binding = PROBE_BINDING_PROBE) buffer LayoutProbeBuffer {
    LayoutProbe probes[4];
    BundleNode nodes[4];
    TexelPlane planes[4];
} s_probe;

void main() {
    for (uint i = 0u; i < 4u; i++) {
        s_probe.probes[i] = LayoutProbe(float(i) + 0.5, uvec2(10u + i, 20u + i), vec4(i, i + 1u, i + 2u, i + 3u),
                                        -int(i) - 1, 30u + i);
        s_probe.nodes[i] = BundleNode(float(i) * 0.25, FACING_BIT | i, 100u + i);
        float f = float(i);
        s_probe.planes[i] = TexelPlane(vec4(f, f + 1.0, f + 2.0, 200.0 + f), vec4(-f, -f, -f, 300.0 + f), vec4(vec3(0.5 * f), 0.0));
    }
}
