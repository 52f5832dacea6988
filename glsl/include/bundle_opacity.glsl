// The bundle passes' textured-opacity buffers (BUNDLE_BINDINGS 9-11), for the stages of
// the textured append variant: the vertex or tessellation-evaluation stage passes each
// fragment its opacity st, the fragment stage looks the texture up (opacity_texture.glsl).
#ifndef RBVK_BUNDLE_OPACITY_GLSL
#define RBVK_BUNDLE_OPACITY_GLSL

#include "generated/layouts.glsl"

layout(std430, set = 0, binding = BUNDLE_BINDING_OPACITY_TRIANGLES) readonly buffer OpacityTriangleBuffer {
    OpacityTriangle t[];
} s_opacity_triangles;
layout(std430, set = 0, binding = BUNDLE_BINDING_OPACITY_TEXELS) readonly buffer OpacityTexelBuffer {
    vec4 t[];
} s_opacity_texels;
layout(std430, set = 0, binding = BUNDLE_BINDING_OPACITY_TEXTURES) readonly buffer OpacityTextureBuffer {
    MaterialTexture m[];
} s_opacity_textures;

vec4 material_texel(uint i) { return s_opacity_texels.t[i]; }
MaterialTexture material_record(uint i) { return s_opacity_textures.m[i]; }
OpacityTriangle opacity_triangle(uint prim) { return s_opacity_triangles.t[prim]; }

#include "opacity_texture.glsl"

#endif
