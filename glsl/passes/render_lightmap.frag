#version 450
#extension GL_GOOGLE_include_directive : require
// Outgoing radiance of a diffuse surface lit by its bake: albedo / pi * E + emission,
// times the camera's linear exposure. E is the baked irradiance map (L0), or, where the
// mesh has SH light maps (order v_normal_order.w), the cosine-lobe convolution of the
// incident radiance's SH coefficients at the pixel's normal (Ramamoorthi & Hanrahan 2001),
// clamped at zero (an L2 reconstruction rings slightly negative below the horizon).
// A normal map (UsdPreviewSurface normal, its UsdUVTexture's scale and bias applied as
// authored) turns that normal for the SH maps: tangent space from the mesh's st (the
// triangle's tangent frame, s_triangle_tangents), n = T x + B y + N z. The irradiance map
// (L0) has no direction to turn: the bake gives normal-mapped materials SH maps.
// A textured albedo or emission is looked up per pixel at its own st, filtered over the
// footprint of this sample's share of the pixel (material_texture.glsl; with several
// samples a pixel, rbvk.render.offline, the shares tile the pixel, so their mean is the
// texture's mean over the pixel's footprint).
// Opacity (UsdPreviewSurface opacity / opacityThreshold, constant or a texture looked up
// at the pixel's st): a cutout discards the fragment where opacity < threshold; a partial
// opacity a is hashed alpha (stochastic transparency, as the bake's bundles): the
// fragment is kept with probability a, decided per (sample, pixel, triangle), so the
// surface behind shows through in 1 - a of the samples and a region's mean is the blend.
#include "generated/layouts.glsl"
#include "sh.glsl"
#include "hash.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(set = 0, binding = RENDER_BINDING_IRRADIANCE) uniform sampler2D u_irradiance;
layout(set = 0, binding = RENDER_BINDING_SH) uniform sampler2D u_sh;
layout(std430, set = 0, binding = RENDER_BINDING_MATERIAL_TEXELS) readonly buffer MaterialTexelBuffer {
    vec4 t[];
} s_material_texels;
layout(std430, set = 0, binding = RENDER_BINDING_MATERIAL_TEXTURES) readonly buffer MaterialTextureBuffer {
    MaterialTexture m[];
} s_material_textures;
layout(std430, set = 0, binding = RENDER_BINDING_TRIANGLE_TEXTURES) readonly buffer TriangleTextureBuffer {
    int t[];  // per triangle: albedo, emission, opacity and normal-map records (-1: the constant)
} s_triangle_textures;
layout(std430, set = 0, binding = RENDER_BINDING_TRIANGLE_OPACITY) readonly buffer TriangleOpacityBuffer {
    vec2 t[];  // per triangle: constant opacity (a cutout's 0 or 1), opacityThreshold of its texture
} s_triangle_opacity;
layout(std430, set = 0, binding = RENDER_BINDING_TRIANGLE_TANGENTS) readonly buffer TriangleTangentBuffer {
    vec4 t[];  // per triangle: unit tangent along +s (xyz), handedness (w): B = w cross(N, T)
} s_triangle_tangents;

vec4 material_texel(uint i) { return s_material_texels.t[i]; }
MaterialTexture material_record(uint i) { return s_material_textures.m[i]; }
#include "material_texture.glsl"

layout(location = 0) in vec2 v_uv;
layout(location = 1) flat in vec3 v_albedo;
layout(location = 2) flat in vec3 v_emission;
layout(location = 3) flat in vec4 v_normal_order;
layout(location = 4) in vec2 v_albedo_st;
layout(location = 5) in vec2 v_emission_st;
layout(location = 6) flat in uint v_prim;
layout(location = 7) in vec2 v_opacity_st;
layout(location = 8) in vec2 v_normal_st;
layout(location = 0) out vec4 out_color;

// Irradiance from the coefficient maps laid side by side in u_sh (grid of columns x rows
// maps); each lookup is clamped half a texel inside its map so bilinear taps never reach
// the neighbouring coefficient.
vec3 sh_irradiance(vec2 uv, vec3 normal, uint order) {
    float y[SH_MAX_COEFFICIENTS];
    sh_l2(normalize(normal), y);
    uvec2 grid = u_push.r.sh_grid.yz;
    vec2 cell = vec2(textureSize(u_sh, 0)) / vec2(grid);
    vec2 inside = clamp(uv * cell, vec2(0.5), cell - 0.5);
    vec3 e = vec3(0.0);
    for (uint k = 0u; k < sh_coefficients(order); k++) {
        vec2 corner = vec2(float(k % grid.x), float(k / grid.x)) * cell;
        e += sh_cosine_lobe(k) * y[k] * textureLod(u_sh, (corner + inside) / (cell * vec2(grid)), 0.0).rgb;
    }
    return max(e, vec3(0.0));
}

// Whether this fragment is drawn (see the header).
bool present() {
    vec2 constant_threshold = s_triangle_opacity.t[v_prim];
    float a = constant_threshold.x;
    int opacity_tex = s_triangle_textures.t[4u * v_prim + 2u];
    if (opacity_tex >= 0) {
        float alpha = material_texture(uint(opacity_tex), v_opacity_st).x;
        if (constant_threshold.y > 0.0) {
            return alpha >= constant_threshold.y;
        }
        a = clamp(alpha, 0.0, 1.0);
    }
    return a >= 1.0 || hash_uniform(uint(u_push.r.pixel_sample.z), uvec2(gl_FragCoord.xy), v_prim) < a;
}

// The normal the SH maps are read at: the face's, turned by the normal map where there is one.
vec3 shading_normal(vec2 normal_dx, vec2 normal_dy) {
    vec3 n = v_normal_order.xyz;
    int normal_tex = s_triangle_textures.t[4u * v_prim + 3u];
    if (normal_tex < 0) return n;
    vec3 m = material_texture_filtered(uint(normal_tex), v_normal_st, normal_dx, normal_dy);
    vec4 t = s_triangle_tangents.t[v_prim];
    vec3 turned = t.xyz * m.x + t.w * cross(n, t.xyz) * m.y + n * m.z;
    return dot(turned, turned) > 0.0 ? normalize(turned) : n;
}

void main() {
    uint order = min(uint(v_normal_order.w + 0.5), u_push.r.sh_grid.x);
    // derivatives in uniform control flow, before the per-triangle branches
    vec2 share = u_push.r.pixel_sample.xy;  // (1, 1) with one sample a pixel
    vec2 albedo_dx = dFdx(v_albedo_st) * share.x, albedo_dy = dFdy(v_albedo_st) * share.y;
    vec2 emission_dx = dFdx(v_emission_st) * share.x, emission_dy = dFdy(v_emission_st) * share.y;
    vec2 normal_dx = dFdx(v_normal_st) * share.x, normal_dy = dFdy(v_normal_st) * share.y;
    vec3 e = order == 0u ? textureLod(u_irradiance, v_uv, 0.0).rgb
                         : sh_irradiance(v_uv, shading_normal(normal_dx, normal_dy), order);
    if (!present()) {
        discard;
    }
    int albedo_tex = s_triangle_textures.t[4u * v_prim], emission_tex = s_triangle_textures.t[4u * v_prim + 1u];
    vec3 albedo = albedo_tex < 0 ? v_albedo
                                 : material_texture_filtered(uint(albedo_tex), v_albedo_st, albedo_dx, albedo_dy);
    vec3 emission = emission_tex < 0 ? v_emission
                                     : material_texture_filtered(uint(emission_tex), v_emission_st, emission_dx,
                                                                 emission_dy);
    out_color = vec4((albedo / 3.14159265358979 * e + emission) * u_push.r.exposure.x, 1.0);
}
