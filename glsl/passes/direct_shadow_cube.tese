#version 450
#extension GL_GOOGLE_include_directive : require
// Tessellated meshes' depth on one face of the cube map around a point sample (direct_shadow_cube.vert): the surface of gbuffer.tese (tessellation.glsl).
#include "generated/layouts.glsl"
#include "cube_shadow.glsl"
#include "tessellation.glsl"

layout(push_constant) uniform DirectPushBlock { DirectPush d; } u_push;
layout(triangles, equal_spacing, ccw) in;
layout(location = 0) in vec3 c_position[];
layout(location = 1) in vec3 c_normal[];
layout(location = 2) in vec4 c_surface[];

layout(set = CASTER_SET, binding = CASTER_BINDING_CASTER_HEIGHTS) uniform sampler2D u_caster_heights;

void main() {
    vec3 p = surface_point(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1], c_normal[2],
                           c_surface[0].xy, c_surface[1].xy, c_surface[2].xy, gl_TessCoord, c_surface[0].z,
                           c_surface[0].w, u_caster_heights);
    gl_Position = cube_face_clip(p - u_push.d.origin_near.xyz, u_push.d.kind_face_size.y, u_push.d.origin_near.w,
                                 u_push.d.normal_far.w);
}
