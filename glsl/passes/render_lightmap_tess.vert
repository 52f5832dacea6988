#version 450
// Offline view of a bake, displaced meshes: pass the patch corners to the tessellation
// stages (render_lightmap.tesc/.tese), which refine and displace them exactly as the
// bake's bundles do (tessellation.glsl).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec2 in_lightmap_uv;
layout(location = 2) in vec3 in_albedo;
layout(location = 3) in vec3 in_emission;
layout(location = 4) in vec4 in_normal_order;  // face normal (xyz), SH order of the mesh's light maps (w)
layout(location = 5) in vec2 in_albedo_st;  // the material textures' st, as the plain path
layout(location = 6) in vec2 in_emission_st;
layout(location = 7) in vec2 in_opacity_st;
layout(location = 8) in vec2 in_normal_st;
layout(location = 9) in vec3 in_normal;
layout(location = 10) in vec2 in_height_uv;
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec2 v_lightmap_uv;
layout(location = 2) out vec3 v_albedo;
layout(location = 3) out vec3 v_emission;
layout(location = 4) out vec3 v_normal;
layout(location = 5) out vec2 v_height_uv;
layout(location = 6) out vec4 v_normal_order;
layout(location = 7) out vec2 v_albedo_st;
layout(location = 8) out vec2 v_emission_st;
layout(location = 9) flat out uint v_prim;  // gl_VertexIndex counts from the run's first vertex
layout(location = 10) out vec2 v_opacity_st;
layout(location = 11) out vec2 v_normal_st;

void main() {
    v_position = in_position;
    v_lightmap_uv = in_lightmap_uv;
    v_albedo = in_albedo;
    v_emission = in_emission;
    v_normal = in_normal;
    v_height_uv = in_height_uv;
    v_normal_order = in_normal_order;
    v_albedo_st = in_albedo_st;
    v_emission_st = in_emission_st;
    v_opacity_st = in_opacity_st;
    v_normal_st = in_normal_st;
    v_prim = uint(gl_VertexIndex) / 3u;
}
