#ifndef RBVK_SHAPING_GLSL
#define RBVK_SHAPING_GLSL
// UsdLux ShapingAPI emission factor: the formula of usd_io.lights.Shaping.factor (its
// docstring gives the proposal's text), evaluated per light sample on the GPU.
// `cos_off_axis` is the cosine between the emission direction and the light's axis;
// `focus` <= 0 turns focus off; `cone` = (cutoff, smooth start, on, -), radians.

vec3 shaping_factor(float cos_off_axis, float focus, vec3 focus_tint, vec4 cone) {
    float c = clamp(cos_off_axis, -1.0, 1.0);
    vec3 f = vec3(1.0);
    if (focus > 0.0) f *= focus_tint + pow(abs(c), focus) * (vec3(1.0) - focus_tint);
    if (cone.z != 0.0) {
        float theta = acos(c);
        if (cone.x > cone.y) {
            float t = clamp((theta - cone.y) / (cone.x - cone.y), 0.0, 1.0);
            f *= 1.0 - t * t * (3.0 - 2.0 * t);
        } else if (theta > cone.x) {  // a hard cut; exactly at the cutoff counts as inside
            f = vec3(0.0);
        }
    }
    return f;
}

#endif
