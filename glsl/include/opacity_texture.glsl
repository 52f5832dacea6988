// Textured opacity per fragment: a UsdPreviewSurface `opacity` fed by a UsdUVTexture,
// looked up at the fragment's st (material_texture.glsl: UsdTransform2d applied on the
// host, wrap modes, the connected channel, texels raw), then the fragment is kept or
// dropped: with opacityThreshold > 0 a cutout (kept where opacity >= threshold, the
// spec's "opacity values less than the opacityThreshold will not be rendered"), else
// with probability = opacity (stochastic transparency, as for a constant opacity).
// The includer declares the buffers and defines their accessors:
//   vec4 material_texel(uint i);  MaterialTexture material_record(uint i);
//   OpacityTriangle opacity_triangle(uint prim);
#ifndef RBVK_OPACITY_TEXTURE_GLSL
#define RBVK_OPACITY_TEXTURE_GLSL

#include "material_texture.glsl"

// The opacity texture's st at corner 0, 1 or 2 of triangle `prim`.
vec2 opacity_corner_st(uint prim, uint corner) {
    OpacityTriangle o = opacity_triangle(prim);
    return corner == 0u ? o.st0 : (corner == 1u ? o.st1 : o.st2);
}

// Whether a fragment of `prim` at `st` is present; `a` is the triangle's constant
// opacity (used where it has no texture; the host makes constant cutouts 0 or 1) and
// `u` a uniform number in [0, 1) for the stochastic decision.
bool opacity_present(uint prim, vec2 st, float a, float u) {
    OpacityTriangle o = opacity_triangle(prim);
    if (o.texture >= 0) {
        float alpha = material_texture(uint(o.texture), st).x;
        if (o.threshold > 0.0) {
            return alpha >= o.threshold;
        }
        a = clamp(alpha, 0.0, 1.0);
    }
    return u < a;
}

#endif
