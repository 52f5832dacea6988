// Real spherical harmonics up to L1 in Sloan's order (index l(l+1)+m), in the stage's
// world axes: Y00 = 0.282095, Y1-1 = 0.488603 y, Y10 = 0.488603 z, Y11 = 0.488603 x.
#ifndef RBVK_SH_GLSL
#define RBVK_SH_GLSL

vec4 sh_l1(vec3 w) {
    return vec4(0.282095, 0.488603 * w.y, 0.488603 * w.z, 0.488603 * w.x);
}

// Weight turning a cosine-distributed sample into one of the plain projection of incident
// radiance (int L Y dw): 1 / cos, clamped at 1/100 so the few grazing samples cannot blow
// the variance up (the clamp loses the incident light within 0.6 degrees of the horizon
// but half: about 0.5 % of a uniform sky).
float sh_sample_weight(float cosine) {
    return 1.0 / max(cosine, 0.01);
}

#endif
