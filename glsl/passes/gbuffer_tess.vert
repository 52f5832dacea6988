#version 450
// G-buffer raster of tessellated meshes (Phong, displaced): pass the patch corners to
// gbuffer.tesc / gbuffer.tese, which refine them with the bake's functions
// (tessellation.glsl). Streams: the scene's (rbvk/render/scene_buffers.py) and the
// tessellated triangles' own (rbvk/render/tessellation_buffers.py).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_albedo;
layout(location = 2) in vec3 in_emission;
layout(location = 3) in vec4 in_previous;  // position at the previous frame (xyz), object id (w)
layout(location = 4) in vec3 in_normal;  // smooth corner normal (unit)
layout(location = 5) in vec3 in_previous_normal;  // the same at the previous frame
layout(location = 6) in vec4 in_surface;  // height-map uv (xy), Phong alpha (z), height scale (w)
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec3 v_albedo;
layout(location = 2) out vec3 v_emission;
layout(location = 3) out vec4 v_previous;
layout(location = 4) out vec3 v_normal;
layout(location = 5) out vec3 v_previous_normal;
layout(location = 6) out vec4 v_surface;

void main() {
    v_position = in_position;
    v_albedo = in_albedo;
    v_emission = in_emission;
    v_previous = in_previous;
    v_normal = in_normal;
    v_previous_normal = in_previous_normal;
    v_surface = in_surface;
}
