// The cube shadow map's textured-opacity buffers (SHADOW_BINDINGS 5-7), for the
// shadow_cube_textured stages (as bundle_opacity.glsl is for the bundles).
#ifndef RBVK_SHADOW_OPACITY_GLSL
#define RBVK_SHADOW_OPACITY_GLSL

#include "generated/layouts.glsl"

layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY_TRIANGLES) readonly buffer ShadowOpacityTriangleBuffer {
    OpacityTriangle t[];
} s_shadow_opacity_triangles;
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY_TEXELS) readonly buffer ShadowOpacityTexelBuffer {
    vec4 t[];
} s_shadow_opacity_texels;
layout(std430, set = 0, binding = SHADOW_BINDING_SHADOW_OPACITY_TEXTURES) readonly buffer ShadowOpacityTextureBuffer {
    MaterialTexture m[];
} s_shadow_opacity_textures;

vec4 material_texel(uint i) { return s_shadow_opacity_texels.t[i]; }
MaterialTexture material_record(uint i) { return s_shadow_opacity_textures.m[i]; }
OpacityTriangle opacity_triangle(uint prim) { return s_shadow_opacity_triangles.t[prim]; }

#include "opacity_texture.glsl"

#endif
