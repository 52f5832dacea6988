#version 450
#extension GL_GOOGLE_include_directive : require
// Reflective shadow map resolve: per texel, the exact ray-plane hit of the triangle the
// raster kept (position), its normal turned towards the light, and the flux it reflects:
// the power the light sends through the texel onto the surface times the albedo (rgb),
// and the surface area the texel covers (w): the beam's cross-section over |cos| at the
// surface (a VPL's area density is the texel's flux over W and over this area).
#include "generated/layouts.glsl"

layout(std430, set = 0, binding = RSM_BINDING_RSM_IES) readonly buffer RsmIesBuffer {
    float values[];  // the light's IES profile (rbvk.passes.ies_tables), read where mode_face_size.w has bit 1
} s_rsm_ies;
#define IES_VALUES s_rsm_ies.values
#include "ies_tables.glsl"
#define RSM_IES
#include "rsm.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(push_constant) uniform RsmPushBlock { RsmPush s; } u_push;
layout(set = 0, binding = RSM_BINDING_RSM_IDS) uniform usampler2D u_rsm_ids;
layout(std430, set = 0, binding = RSM_BINDING_RSM_PLANES) readonly buffer RsmPlaneBuffer {
    TrianglePlane planes[];
} s_rsm_planes;
layout(std430, set = 0, binding = RSM_BINDING_RSM_ALBEDO) readonly buffer RsmAlbedoBuffer {
    vec4 albedo[];  // [triangle] linear diffuse albedo (rgb)
} s_rsm_albedo;
layout(set = 0, binding = RSM_BINDING_RSM_POSITION, rgba32f) uniform writeonly image2D s_rsm_position;
layout(set = 0, binding = RSM_BINDING_RSM_NORMAL, rgba32f) uniform writeonly image2D s_rsm_normal;
layout(set = 0, binding = RSM_BINDING_RSM_FLUX, rgba32f) uniform writeonly image2D s_rsm_flux;

void main() {
    uvec2 t = gl_GlobalInvocationID.xy;
    ivec2 size = imageSize(s_rsm_flux);
    if (t.x >= uint(size.x) || t.y >= uint(size.y)) return;
    uint id = texelFetch(u_rsm_ids, ivec2(t), 0).r;
    vec3 origin, dir, power;
    float extent;
    rsm_texel_ray(u_push.s, t, origin, dir, power, extent);
    if (id == 0u) {
        imageStore(s_rsm_position, ivec2(t), vec4(0.0));
        imageStore(s_rsm_normal, ivec2(t), vec4(0.0));
        imageStore(s_rsm_flux, ivec2(t), vec4(0.0));
        return;
    }
    vec4 plane = s_rsm_planes.planes[id - 1u].plane;
    float nd = dot(plane.xyz, dir);
    // A rasterized triangle is not edge-on to its texel's ray, so nd != 0.
    float along = (plane.w - dot(plane.xyz, origin)) / nd;
    vec3 normal = nd > 0.0 ? -plane.xyz : plane.xyz;  // the side the light reaches
    imageStore(s_rsm_position, ivec2(t), vec4(origin + along * dir, 1.0));
    imageStore(s_rsm_normal, ivec2(t), vec4(normal, 0.0));
    float across = u_push.s.mode_face_size.x == RSM_DISTANT ? extent : extent * along * along;
    imageStore(s_rsm_flux, ivec2(t), vec4(power * s_rsm_albedo.albedo[id - 1u].rgb, across / abs(nd)));
}
