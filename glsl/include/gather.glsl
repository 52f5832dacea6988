// Interleaved sampling with G-buffer splitting (Segovia et al. 2006). With an n x n
// interleave, pixel (x, y) belongs to class k = (x % n) + n (y % n) and gathers only the
// VPLs j with j % n^2 == k. The split G-buffer holds the n^2 classes as n x n blocks of
// ceil(W / n) x ceil(H / n) pixels each, so neighbouring gather threads share one VPL
// subset (coherent reads) while the frame's pixels stay interleaved.
#ifndef RBVK_GATHER_GLSL
#define RBVK_GATHER_GLSL

layout(push_constant) uniform GatherPushBlock { GatherPush s; } u_push;

uvec2 gather_block_size() {
    uint n = u_push.s.interleave;
    return uvec2((u_push.s.width + n - 1u) / n, (u_push.s.height + n - 1u) / n);
}

// Split-buffer texel of frame pixel p.
uvec2 gather_split_of(uvec2 p) {
    uint n = u_push.s.interleave;
    return uvec2(p.x % n, p.y % n) * gather_block_size() + p / n;
}

// Frame pixel of split-buffer texel q, and its class k.
uvec2 gather_pixel_of(uvec2 q, out uint k) {
    uint n = u_push.s.interleave;
    uvec2 block = q / gather_block_size();
    k = block.x + n * block.y;
    return (q % gather_block_size()) * n + block;
}

#endif
