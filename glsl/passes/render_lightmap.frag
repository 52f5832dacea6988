#version 450
#extension GL_GOOGLE_include_directive : require
// Outgoing radiance of a diffuse surface lit by its baked irradiance (L0 light maps):
// albedo / pi * E + emission, times the camera's linear exposure. A textured albedo or
// emission is looked up per pixel at its own st, filtered over the pixel's footprint
// (material_texture.glsl).
#include "generated/layouts.glsl"

layout(push_constant) uniform RenderPushBlock { RenderPush r; } u_push;
layout(set = 0, binding = RENDER_BINDING_IRRADIANCE) uniform sampler2D u_irradiance;
layout(std430, set = 0, binding = RENDER_BINDING_MATERIAL_TEXELS) readonly buffer MaterialTexelBuffer {
    vec4 t[];
} s_material_texels;
layout(std430, set = 0, binding = RENDER_BINDING_MATERIAL_TEXTURES) readonly buffer MaterialTextureBuffer {
    MaterialTexture m[];
} s_material_textures;
layout(std430, set = 0, binding = RENDER_BINDING_TRIANGLE_TEXTURES) readonly buffer TriangleTextureBuffer {
    int t[];  // per triangle: albedo record, emission record (-1: the constant)
} s_triangle_textures;

vec4 material_texel(uint i) { return s_material_texels.t[i]; }
MaterialTexture material_record(uint i) { return s_material_textures.m[i]; }
#include "material_texture.glsl"

layout(location = 0) in vec2 v_uv;
layout(location = 1) flat in vec3 v_albedo;
layout(location = 2) flat in vec3 v_emission;
layout(location = 3) in vec2 v_albedo_st;
layout(location = 4) in vec2 v_emission_st;
layout(location = 5) flat in uint v_prim;
layout(location = 0) out vec4 out_color;

void main() {
    vec3 e = textureLod(u_irradiance, v_uv, 0.0).rgb;
    // derivatives in uniform control flow, before the per-triangle branches
    vec2 albedo_dx = dFdx(v_albedo_st), albedo_dy = dFdy(v_albedo_st);
    vec2 emission_dx = dFdx(v_emission_st), emission_dy = dFdy(v_emission_st);
    int albedo_tex = s_triangle_textures.t[2u * v_prim], emission_tex = s_triangle_textures.t[2u * v_prim + 1u];
    vec3 albedo = albedo_tex < 0 ? v_albedo
                                 : material_texture_filtered(uint(albedo_tex), v_albedo_st, albedo_dx, albedo_dy);
    vec3 emission = emission_tex < 0 ? v_emission
                                     : material_texture_filtered(uint(emission_tex), v_emission_st, emission_dx,
                                                                 emission_dy);
    out_color = vec4((albedo / 3.14159265358979 * e + emission) * u_push.r.exposure.x, 1.0);
}
