// Surface refinement shared by the bake's bundles and the renderer: Phong tessellation
// (Boubekeur and Alexa 2008) and height-map displacement along the interpolated normal.
#ifndef RBVK_TESSELLATION_GLSL
#define RBVK_TESSELLATION_GLSL

// Point of the Phong-tessellated triangle at barycentrics b: the linear point blended
// (by alpha) with the barycentric mix of its projections onto the three vertex tangent
// planes. alpha = 0 gives the flat triangle; 0.75 is the authors' usual value.
vec3 phong_tessellate(vec3 p0, vec3 p1, vec3 p2, vec3 n0, vec3 n1, vec3 n2, vec3 b, float alpha) {
    vec3 p = b.x * p0 + b.y * p1 + b.z * p2;
    vec3 q0 = p - dot(p - p0, n0) * n0;
    vec3 q1 = p - dot(p - p1, n1) * n1;
    vec3 q2 = p - dot(p - p2, n2) * n2;
    return mix(p, b.x * q0 + b.y * q1 + b.z * q2, alpha);
}

// Offset along the unit normal by scale * height.
vec3 displace(vec3 p, vec3 unit_normal, float height, float scale) {
    return p + unit_normal * (height * scale);
}

#endif
