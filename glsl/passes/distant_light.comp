#version 450
#extension GL_GOOGLE_include_directive : require
// Direct light from a DistantLight: the light itself is a bundle along its direction of
// travel. The first fragment of each ray is the surface the light reaches; if its front
// side faces the light it receives the light's perpendicular irradiance. Hit density
// |cos| / a_pixel supplies the cosine, so the host scales the sum by a_pixel / A_texel.
#include "bundle.glsl"
#include "bundle_lists.glsl"
#include "lightmap.glsl"

layout(local_size_x = WALK_GROUP_SIZE, local_size_y = WALK_GROUP_SIZE) in;

void main() {
    ivec2 pixel = ivec2(gl_GlobalInvocationID.xy);
    if (pixel.x >= int(u_push.tile.width) || pixel.y >= int(u_push.tile.height)) return;
    uint node = imageLoad(s_heads, pixel).x;  // lists run front to back after the walk
    if (node == NODE_NONE) return;
    BundleNode first = s_nodes.nodes[node];
    if ((first.prim_facing & FACING_BIT) != 0u) {
        receive(texel_of(first.prim_facing & PRIM_MASK, ray_point(pixel, first.depth)),
                u_exchange.x.light_irradiance.rgb);
    }
}
