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

// The refined surface at barycentrics b of a patch with corners p, unit corner normals
// n and height-map uvs: the Phong point moved along the interpolated unit normal by
// scale * height (rbvk/bundle/tessellation.py surface_points mirrors it).
vec3 surface_point(vec3 p0, vec3 p1, vec3 p2, vec3 n0, vec3 n1, vec3 n2, vec2 uv0, vec2 uv1, vec2 uv2, vec3 b,
                   float alpha, float scale, sampler2D height_map) {
    vec3 p = phong_tessellate(p0, p1, p2, n0, n1, n2, b, alpha);
    if (scale != 0.0) {
        vec3 n = normalize(b.x * n0 + b.y * n1 + b.z * n2);
        p = displace(p, n, textureLod(height_map, b.x * uv0 + b.y * uv1 + b.z * uv2, 0.0).r, scale);
    }
    return p;
}

// Unit normal of surface_point at b by central differences over +-step (barycentric
// units) along both patch edges, oriented as the patch's winding (surface_frames).
vec3 surface_normal(vec3 p0, vec3 p1, vec3 p2, vec3 n0, vec3 n1, vec3 n2, vec2 uv0, vec2 uv1, vec2 uv2, vec3 b,
                    float alpha, float scale, sampler2D height_map, float step) {
    vec3 e1 = step * vec3(-1.0, 1.0, 0.0), e2 = step * vec3(-1.0, 0.0, 1.0);
    vec3 d1 = surface_point(p0, p1, p2, n0, n1, n2, uv0, uv1, uv2, b + e1, alpha, scale, height_map)
            - surface_point(p0, p1, p2, n0, n1, n2, uv0, uv1, uv2, b - e1, alpha, scale, height_map);
    vec3 d2 = surface_point(p0, p1, p2, n0, n1, n2, uv0, uv1, uv2, b + e2, alpha, scale, height_map)
            - surface_point(p0, p1, p2, n0, n1, n2, uv0, uv1, uv2, b - e2, alpha, scale, height_map);
    return normalize(cross(d1, d2));
}

#endif
