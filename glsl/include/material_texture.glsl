// UsdUVTexture lookups per pixel, as rbvk.bake.texel_materials.sample_texture does on the
// host: image row (1 - t) h, bilinear between texel centres, wrapS / wrapT (black: 0
// outside), then value * scale + bias and the connected output. Texels are linear RGBA
// (the host decodes sRGB). The includer defines the storage it reads:
//   vec4 material_texel(uint i);              texel i of the packed texel buffer
//   MaterialTexture material_record(uint i);  record i
#ifndef RBVK_MATERIAL_TEXTURE_GLSL
#define RBVK_MATERIAL_TEXTURE_GLSL

// Texel index along one axis after the wrap mode; `inside` is false where black applies.
int wrap_texel(int i, int n, uint mode, out bool inside) {
    inside = true;
    if (mode == TEXTURE_WRAP_REPEAT) {
        return i - n * int(floor(float(i) / float(n)));  // GLSL % is undefined for negatives
    }
    if (mode == TEXTURE_WRAP_MIRROR) {
        int j = i - 2 * n * int(floor(float(i) / float(2 * n)));
        return j >= n ? 2 * n - 1 - j : j;
    }
    inside = mode != TEXTURE_WRAP_BLACK || (i >= 0 && i < n);
    return clamp(i, 0, n - 1);
}

vec3 material_texture(uint index, vec2 st) {
    MaterialTexture m = material_record(index);
    int w = int(m.width), h = int(m.height);
    vec2 xy = vec2(st.x * float(w), (1.0 - st.y) * float(h)) - 0.5;
    vec2 base = floor(xy);
    vec2 f = xy - base;
    ivec2 i0 = ivec2(base);
    vec4 value = vec4(0.0);
    for (int dy = 0; dy < 2; dy++) {
        for (int dx = 0; dx < 2; dx++) {
            bool in_x, in_y;
            int x = wrap_texel(i0.x + dx, w, m.wrap_s, in_x);
            int y = wrap_texel(i0.y + dy, h, m.wrap_t, in_y);
            float weight = (dx == 1 ? f.x : 1.0 - f.x) * (dy == 1 ? f.y : 1.0 - f.y);
            if (in_x && in_y) {
                value += weight * material_texel(m.offset + uint(y * w + x));
            }
        }
    }
    value = value * m.scale + m.bias;
    return m.channel < 0 ? value.rgb : vec3(value[m.channel]);
}

// The mean of the texture over a pixel's footprint, the parallelogram spanned by the st
// derivatives `dx`, `dy` (dFdx, dFdy: taken by the caller in uniform control flow): a
// grid of bilinear lookups at two per texture texel across the footprint (1 to 8 a side),
// so a minified texture is box-filtered, as the bake filters it over a light-map texel.
vec3 material_texture_filtered(uint index, vec2 st, vec2 dx, vec2 dy) {
    MaterialTexture m = material_record(index);
    vec2 size = vec2(float(m.width), float(m.height));
    float texels = max(length(dx * size), length(dy * size));
    int n = clamp(int(ceil(2.0 * texels)), 1, 8);
    vec3 sum = vec3(0.0);
    for (int j = 0; j < n; j++) {
        for (int i = 0; i < n; i++) {
            vec2 o = (vec2(float(i), float(j)) + 0.5) / float(n) - 0.5;
            sum += material_texture(index, st + o.x * dx + o.y * dy);
        }
    }
    return sum / float(n * n);
}

#endif
