#version 450
// Shadow maps of tessellated meshes (Phong, displaced): pass the patch corners to
// direct_shadow.tesc and direct_shadow_{ortho,cube}.tese, which refine them as the
// G-buffer does (gbuffer.tese), at its level, so shadows fall from the shaded surface.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;  // smooth corner normal (unit)
layout(location = 2) in vec4 in_surface;  // height-map uv (xy), Phong alpha (z), height scale (w)
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec4 v_surface;

void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_surface = in_surface;
}
