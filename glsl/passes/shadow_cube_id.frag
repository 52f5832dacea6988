#version 450
// Cube shadow map of opaque scenes: the nearest triangle's id + 1 (0 = nothing), which
// area_light.comp tests exactly against the segment to each receiver.
layout(location = 0) flat in uint v_prim;
layout(location = 0) out uint out_id;

void main() {
    out_id = v_prim + 1u;
}
