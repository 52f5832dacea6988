#version 450
// Reflective shadow map raster: the nearest triangle's id + 1 (0 = nothing hit).
layout(location = 0) flat in uint v_prim;
layout(location = 0) out uint out_id;

void main() {
    out_id = v_prim + 1u;
}
