// Integer hashing for decisions that must be random yet reproducible on any device.
#ifndef RBVK_HASH_GLSL
#define RBVK_HASH_GLSL

// PCG-RXS-M-XS 32-bit hash (Jarzynski & Olano 2020, "Hash Functions for GPU Rendering").
uint pcg_hash(uint v) {
    uint state = v * 747796405u + 2891336453u;
    uint word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}

// A uniform number in [0, 1) from a direction's seed, a pixel and a primitive: nested
// hashing, so every component changes every bit of the result.
float hash_uniform(uint seed, uvec2 pixel, uint prim) {
    uint h = pcg_hash(seed + pcg_hash(pixel.x + pcg_hash(pixel.y + pcg_hash(prim))));
    return float(h >> 8u) * (1.0 / 16777216.0);
}

#endif
