// Real spherical harmonics up to L2 in Sloan's order (index l(l+1)+m), in the stage's
// world axes, with the signs of Ramamoorthi & Hanrahan 2001 (no Condon-Shortley phase),
// the seed's basis Y_lm = sqrt(2) K_lm cos(m phi) P_lm (m > 0), sqrt(2) K_lm sin(-m phi)
// P_l-m (m < 0), K_l0 P_l0 (m = 0), theta from +z:
//   Y00 = 0.282095; Y1-1 = 0.488603 y, Y10 = 0.488603 z, Y11 = 0.488603 x;
//   Y2-2 = 1.092548 xy, Y2-1 = 1.092548 yz, Y20 = 0.315392 (3 z^2 - 1),
//   Y21 = 1.092548 xz, Y22 = 0.546274 (x^2 - y^2).
#ifndef RBVK_SH_GLSL
#define RBVK_SH_GLSL

#include "generated/layouts.glsl"  // SH_MAX_COEFFICIENTS

vec4 sh_l1(vec3 w) {
    return vec4(0.282095, 0.488603 * w.y, 0.488603 * w.z, 0.488603 * w.x);
}

// All nine L2 basis functions at unit direction w; an order-o light map uses the first
// (o + 1)^2 of them.
void sh_l2(vec3 w, out float y[SH_MAX_COEFFICIENTS]) {
    vec4 l1 = sh_l1(w);
    y[0] = l1.x; y[1] = l1.y; y[2] = l1.z; y[3] = l1.w;
    y[4] = 1.092548 * w.x * w.y;
    y[5] = 1.092548 * w.y * w.z;
    y[6] = 0.315392 * (3.0 * w.z * w.z - 1.0);
    y[7] = 1.092548 * w.x * w.z;
    y[8] = 0.546274 * (w.x * w.x - w.y * w.y);
}

// Coefficients of an order-o light map: 1, 4 or 9.
uint sh_coefficients(uint order) {
    return (order + 1u) * (order + 1u);
}

// Coefficients a texel of SH order `texel_order` (its mesh's; 0: it has no SH maps, only
// the irradiance map) receives in a bake of order `bake_order` (its buffer's stride).
uint sh_texel_coefficients(float texel_order, uint bake_order) {
    uint order = min(uint(texel_order), bake_order);
    return order == 0u ? 0u : sh_coefficients(order);
}

// Cosine-lobe convolution of band l (Ramamoorthi & Hanrahan 2001): irradiance for normal
// n is sum_lm A_l c_lm Y_lm(n) with A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4.
float sh_cosine_lobe(uint k) {
    return k == 0u ? 3.14159265358979 : (k < 4u ? 2.09439510239320 : 0.78539816339745);
}

// Weight turning a cosine-distributed sample into one of the plain projection of incident
// radiance (int L Y dw): 1 / cos, clamped at 1/100 so the few grazing samples cannot blow
// the variance up (the clamp loses the incident light within 0.6 degrees of the horizon
// but half: about 0.5 % of a uniform sky).
float sh_sample_weight(float cosine) {
    return 1.0 / max(cosine, 0.01);
}

#endif
