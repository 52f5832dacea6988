// Cube shadow maps as six faces side by side in one depth image (6 S x S texels).
// Face f looks from the light sample along +X, -X, +Y, -Y, +Z, -Z; both the raster and
// the lookup use these functions, so they cannot disagree on the projection.
#ifndef RBVK_CUBE_SHADOW_GLSL
#define RBVK_CUBE_SHADOW_GLSL

void cube_face_basis(uint face, out vec3 forward, out vec3 right, out vec3 up) {
    uint axis = face >> 1u;
    float sign = (face & 1u) == 0u ? 1.0 : -1.0;
    forward = vec3(0.0);
    forward[axis] = sign;
    right = vec3(0.0);
    right[(axis + 1u) % 3u] = 1.0;
    up = cross(forward, right);
}

// Clip position of `rel` (point minus light sample) on face `face`: a 90-degree frustum,
// depth z_ndc = far (z - near) / ((far - near) z), 0 at near and 1 at far.
vec4 cube_face_clip(vec3 rel, uint face, float near, float far) {
    vec3 forward, right, up;
    cube_face_basis(face, forward, right, up);
    float z = dot(rel, forward);
    return vec4(dot(rel, right), dot(rel, up), far / (far - near) * (z - near), z);
}

uint cube_face_of(vec3 rel) {
    vec3 a = abs(rel);
    uint axis = (a.x >= a.y && a.x >= a.z) ? 0u : (a.y >= a.z ? 1u : 2u);
    return 2u * axis + (rel[axis] >= 0.0 ? 0u : 1u);
}

// Distance along the face axis from a stored depth value.
float cube_linear_depth(float stored, float near, float far) {
    return near * far / (far - stored * (far - near));
}

#endif
