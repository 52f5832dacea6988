// Display transforms shared by the dynamic renderer's display image and (mirrored in
// numpy by rbvk/render/tonemap.py) the offline render's PNG.
#ifndef RBVK_TONEMAP_GLSL
#define RBVK_TONEMAP_GLSL

vec3 srgb_encode(vec3 linear) {
    vec3 c = clamp(linear, 0.0, 1.0);
    return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, greaterThan(c, vec3(0.0031308)));
}

// ACES filmic curve as fitted by Narkowicz (2015), with his 0.6 input scale: highlights
// roll off instead of clipping; mid grey 0.18 maps to about 0.15.
vec3 aces_fitted(vec3 x) {
    x = 0.6 * max(x, vec3(0.0));
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

#endif
