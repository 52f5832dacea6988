#version 450
// Bundle vertex stage feeding the tessellation stages: pass attributes through, and the
// input triangle's id: the streams of a displaced run are bound at the run's first row
// and the draw's firstInstance is the run's first triangle (rbvk/passes/bundle_raster.py).
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec2 in_uv;
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_uv;
layout(location = 3) flat out uint v_triangle;

void main() {
    v_position = in_position;
    v_normal = in_normal;
    v_uv = in_uv;
    v_triangle = uint(gl_InstanceIndex) + uint(gl_VertexIndex) / 3u;
}
