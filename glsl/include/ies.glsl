#ifndef RBVK_IES_GLSL
#define RBVK_IES_GLSL
// UsdLux ShapingAPI IES profile factor: usd_io.lights.IesShaping.factor on the GPU (its
// docstring gives the angle conventions and the angleScale formula), bilinear in
// (vertical, horizontal) angle between the file's own angles. The includer defines the
// storage the table lives in (layout: rbvk/layouts.py IES_PROFILE_HEADER):
//   IesProfileHeader ies_header();   the head
//   float ies_data(uint i);          float i after the head: angles, then candela

const float IES_PI = 3.14159265358979;

// Largest interval start lo in [0, n - 2] with angle[lo] <= x (angles ascending from
// float `first`): a binary search, the bracket numpy's searchsorted gives.
uint ies_bracket(uint first, uint n, float x) {
    uint lo = 0u, hi = n - 1u;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) / 2u;
        if (ies_data(first + mid) <= x) lo = mid; else hi = mid;
    }
    return lo;
}

float ies_fraction(uint i, float x) {
    float a = ies_data(i), b = ies_data(i + 1u);
    return b > a ? clamp((x - a) / (b - a), 0.0, 1.0) : 0.0;
}

// The factor for the unit world emission direction w of a light with unit axis `axis`
// (its local -Z).
float ies_factor(vec3 w, vec3 axis) {
    IesProfileHeader h = ies_header();
    uint nv = h.counts.x, nh = h.counts.y;
    float ex = dot(w, h.frame_x_scale.xyz), ey = dot(w, h.frame_y_normalize.xyz);
    // atan of the two legs keeps precision near the axis, where acos of the cosine loses it
    float theta = atan(length(vec2(ex, ey)), dot(w, axis));
    float s = h.frame_x_scale.w;
    if (s > 0.0) theta /= s;
    else if (s < 0.0) theta = (theta - IES_PI) / -s + IES_PI;
    theta = clamp(theta, 0.0, IES_PI);
    if (theta < ies_data(0u) || theta > ies_data(nv - 1u)) return 0.0;  // outside the file's vertical range
    // azimuth of the direction towards the light (hdEmbree's): 0 along local -X, 90 degrees along -Y
    float phi = (ex == 0.0 && ey == 0.0) ? 0.0 : atan(-ey, -ex);
    if (phi < 0.0) phi += 2.0 * IES_PI;
    uint iv = ies_bracket(0u, nv, theta), ih = ies_bracket(nv, nh, phi);
    float tv = ies_fraction(iv, theta), th = ies_fraction(nv + ih, phi);
    uint row = nv + nh + ih * nv + iv;
    float lo = mix(ies_data(row), ies_data(row + 1u), tv);
    float hi = mix(ies_data(row + nv), ies_data(row + nv + 1u), tv);
    return mix(lo, hi, th) * h.frame_y_normalize.w;
}

#endif
