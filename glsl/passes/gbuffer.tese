#version 450
#extension GL_GOOGLE_include_directive : require
// Phong tessellation and height-map displacement of the bake (tessellation.glsl, the
// same functions as bundle.tese), then the camera's projection; feeds gbuffer.frag with
// what gbuffer.vert gives it. The shading normal is the interpolated smooth normal on a
// Phong-only patch (Phong shading, as Boubekeur and Alexa) and the displaced surface's own
// slope, differenced over a micro-triangle, where the height map moves it. The previous
// position is the same surface point on the previous frame's patch (motion target).
#include "generated/layouts.glsl"
#include "tessellation.glsl"

layout(push_constant) uniform GBufferPushBlock { GBufferPush g; } u_push;
layout(triangles, equal_spacing, ccw) in;
layout(location = 0) in vec3 c_position[];
layout(location = 1) in vec3 c_albedo[];
layout(location = 2) in vec3 c_emission[];
layout(location = 3) in vec4 c_previous[];
layout(location = 4) in vec3 c_normal[];
layout(location = 5) in vec3 c_previous_normal[];
layout(location = 6) in vec4 c_surface[];
layout(location = 0) out vec3 v_position;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec3 v_albedo;
layout(location = 3) out vec3 v_emission;
layout(location = 4) out vec3 v_previous;
layout(location = 5) flat out float v_object;

layout(set = 0, binding = GBUFFER_BINDING_SURFACE_HEIGHTS) uniform sampler2D u_surface_heights;

void main() {
    vec3 b = gl_TessCoord;
    float alpha = c_surface[0].z, scale = c_surface[0].w;
    vec2 uv0 = c_surface[0].xy, uv1 = c_surface[1].xy, uv2 = c_surface[2].xy;
    vec3 p = surface_point(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1], c_normal[2],
                           uv0, uv1, uv2, b, alpha, scale, u_surface_heights);
    vec3 n = scale == 0.0 ? b.x * c_normal[0] + b.y * c_normal[1] + b.z * c_normal[2]
                          : surface_normal(c_position[0], c_position[1], c_position[2], c_normal[0], c_normal[1],
                                           c_normal[2], uv0, uv1, uv2, b, alpha, scale, u_surface_heights,
                                           0.5 / u_push.g.tessellation.x);
    vec4 q = vec4(p, 1.0);
    gl_Position = vec4(dot(u_push.g.row0, q), dot(u_push.g.row1, q), dot(u_push.g.row2, q), dot(u_push.g.row3, q));
    v_position = p;
    v_normal = n;
    v_albedo = c_albedo[0];
    v_emission = c_emission[0];
    v_previous = surface_point(c_previous[0].xyz, c_previous[1].xyz, c_previous[2].xyz, c_previous_normal[0],
                               c_previous_normal[1], c_previous_normal[2], uv0, uv1, uv2, b, alpha, scale,
                               u_surface_heights);
    v_object = c_previous[0].w;
}
