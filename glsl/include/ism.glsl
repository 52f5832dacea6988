// Imperfect shadow maps (Ritschel et al. 2008): one paraboloid depth map of S x S texels
// per VPL over the hemisphere its normal faces, stored [vpl][y][x] in s_ism_depth, each
// texel the distance from the VPL to the nearest scene point splatted there (after
// pull-push hole filling; +inf where nothing is). The splat and the lookup share
// ism_texel, so they cannot disagree on the projection.
#ifndef RBVK_ISM_GLSL
#define RBVK_ISM_GLSL

layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_VPLS) readonly buffer IsmVplBuffer {
    Vpl vpls[];
} s_ism_vpls;
layout(std430, set = ISM_SET, binding = ISM_BINDING_ISM_DEPTH) buffer IsmDepthBuffer {
    float d[];  // [vpl][texel] distance (m)
} s_ism_depth;

#define ISM_EMPTY uintBitsToFloat(0x7F800000u)  // +inf: no point landed

// Tangent frame of a unit normal (Duff et al. 2017: continuous except at n.z = -1 exactly).
void ism_basis(vec3 n, out vec3 t, out vec3 b) {
    float s = n.z >= 0.0 ? 1.0 : -1.0;
    float a = -1.0 / (s + n.z);
    float c = n.x * n.y * a;
    t = vec3(1.0 + s * n.x * n.x * a, s * c, -s * n.x);
    b = vec3(c, s + n.y * n.y * a, -n.y);
}

// Texel (index within the map) of unit direction `dir` in front of normal `n`: the
// paraboloid projection uv = (dir.t, dir.b) / (1 + dir.n) maps the hemisphere onto the unit disc.
uint ism_texel(vec3 n, vec3 dir, uint size) {
    vec3 t, b;
    ism_basis(n, t, b);
    vec2 uv = vec2(dot(dir, t), dot(dir, b)) / (1.0 + dot(dir, n));
    uvec2 p = uvec2(clamp((uv * 0.5 + 0.5) * float(size), vec2(0.0), vec2(float(size) - 1.0)));
    return p.y * size + p.x;
}

// 1 when VPL `vpl` sees point x of surface normal n (no stored point nearer than its
// distance, within the bias), 0 when occluded or behind the VPL's surface. The bias is
// relative: `bias` plus the slope term, `slope_bias` x the map's angular texel size
// (about 4 / S radians at its centre) x tan of the receiver's angle to the ray, clamped:
// a texel's splats of the receiver's own surface lie that much nearer at grazing angles.
float ism_visibility(uint vpl, vec3 x, vec3 n, uint size, float bias, float slope_bias) {
    Vpl v = s_ism_vpls.vpls[vpl];
    vec3 d = x - v.position.xyz;
    float dist = length(d);
    if (dist <= 0.0) return 0.0;
    vec3 dir = d / dist;
    if (dot(dir, v.normal.xyz) <= 0.0) return 0.0;
    float cos_r = max(abs(dot(dir, n)), 0.1);
    float tan_r = sqrt(1.0 - cos_r * cos_r) / cos_r;
    float stored = s_ism_depth.d[vpl * size * size + ism_texel(v.normal.xyz, dir, size)];
    return dist <= stored * (1.0 + bias + slope_bias * 4.0 / float(size) * tan_r) ? 1.0 : 0.0;
}

#endif
