// Two-strategy multiple importance weights (Veach & Guibas 1995) of the bidirectional
// estimator, as rbvk/render/gi/mis.py defines them: q = n p (samples x density, one
// measure), weight of the strategy that took the sample = q_this^beta / (q_this^beta +
// q_other^beta), computed as 1 / (1 + (q_other / q_this)^beta) so huge densities do not
// overflow; an infinite q takes all the weight, two zero densities give 0.
#ifndef RBVK_MIS_GLSL
#define RBVK_MIS_GLSL

float mis_weight(float q_this, float q_other, float beta) {
    if (isinf(q_this)) return isinf(q_other) ? 0.5 : 1.0;
    if (isinf(q_other) || q_this <= 0.0) return 0.0;
    return 1.0 / (1.0 + pow(q_other / q_this, beta));
}

// Area densities at the bounce point y (see mis.py).
float mis_eye_area_pdf(float direction_pdf, float cos_y, float distance) {
    return direction_pdf * abs(cos_y) / (distance * distance);
}

#endif
