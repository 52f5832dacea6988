#version 450
#extension GL_GOOGLE_include_directive : require
// Temporal filtering of the frame's noisy lighting, before compose: the direct
// irradiance (s_frame_irradiance, filtered in place) and, with a GI stage, its indirect
// radiance (u_current_indirect, filtered into s_next_indirect, which compose reads).
//
// REPROJECT (Nehab et al. 2007, reverse reprojection caching): the pixel's surface point
// where it was at the previous frame (G-buffer motion.xyz) goes through the previous
// camera into the previous frame's image; the history there is fetched bilinearly from
// the four nearest texels, each kept only where the surface stored with it agrees with
// this one: same object id, normals within acos(params.y), and the stored point within
// previous_eye.w x (distance to the previous eye) of this point's tangent plane. With
// agreeing taps of total bilinear weight >= params.z the output is
// mix(history, current, alpha), alpha = max(params.x, 1 / (frames + 1)) (frames: the
// history's length, so a young history is an equal-weight mean); otherwise the history
// is rejected (disocclusion): alpha = 1 and the output is this frame alone.
// ACCUMULATE (the host guarantees nothing moved since the last frame): the running mean
// of every frame since the last reset or reprojection, read at the same pixel.
// RESET: no history; this frame alone starts one.
// Every mode writes this frame's surfaces (position + object id, normal) and the
// filtered values with their history length (w) for the next frame.
#include "generated/layouts.glsl"

layout(local_size_x = FRAME_GROUP_SIZE, local_size_y = FRAME_GROUP_SIZE) in;
layout(push_constant) uniform TemporalPushBlock { TemporalPush t; } u_push;
layout(set = FRAME_SET, binding = FRAME_BINDING_GB_POSITION) uniform sampler2D u_gb_position;
layout(set = FRAME_SET, binding = FRAME_BINDING_GB_NORMAL) uniform sampler2D u_gb_normal;
layout(set = FRAME_SET, binding = FRAME_BINDING_GB_MOTION) uniform sampler2D u_gb_motion;
layout(set = FRAME_SET, binding = FRAME_BINDING_FRAME_IRRADIANCE, rgba32f) uniform image2D s_frame_irradiance;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_HISTORY_IRRADIANCE, rgba32f) uniform readonly image2D
    s_history_irradiance;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_NEXT_IRRADIANCE, rgba32f) uniform writeonly image2D
    s_next_irradiance;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_HISTORY_GEOMETRY, rgba32f) uniform readonly image2D
    s_history_geometry;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_NEXT_GEOMETRY, rgba32f) uniform writeonly image2D
    s_next_geometry;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_HISTORY_NORMAL, rgba32f) uniform readonly image2D
    s_history_normal;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_NEXT_NORMAL, rgba32f) uniform writeonly image2D s_next_normal;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_HISTORY_INDIRECT, rgba32f) uniform readonly image2D
    s_history_indirect;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_NEXT_INDIRECT, rgba32f) uniform writeonly image2D
    s_next_indirect;
layout(set = TEMPORAL_SET, binding = TEMPORAL_BINDING_CURRENT_INDIRECT) uniform sampler2D u_current_indirect;

void main() {
    ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    ivec2 size = imageSize(s_frame_irradiance);
    if (px.x >= size.x || px.y >= size.y) return;
    vec4 p = texelFetch(u_gb_position, px, 0);
    vec3 n = texelFetch(u_gb_normal, px, 0).xyz;
    vec4 motion = texelFetch(u_gb_motion, px, 0);
    bool surface = p.w != 0.0;
    bool indirect = u_push.t.flags.y != 0u;
    uint mode = u_push.t.flags.x;
    vec3 e = imageLoad(s_frame_irradiance, px).rgb;
    vec3 ind = indirect ? texelFetch(u_current_indirect, px, 0).rgb : vec3(0.0);

    vec3 history_e = vec3(0.0), history_i = vec3(0.0);
    float frames = 0.0, alpha = 1.0;
    if (surface && mode == TEMPORAL_MODE_ACCUMULATE) {
        vec4 h = imageLoad(s_history_irradiance, px);
        history_e = h.rgb;
        frames = h.w;
        if (indirect) history_i = imageLoad(s_history_indirect, px).rgb;
        alpha = 1.0 / (frames + 1.0);
    } else if (surface && mode == TEMPORAL_MODE_REPROJECT) {
        vec4 q = vec4(motion.xyz, 1.0);
        vec4 clip = vec4(dot(u_push.t.row0, q), dot(u_push.t.row1, q), dot(u_push.t.row2, q), dot(u_push.t.row3, q));
        float weight = 0.0;
        if (clip.w > 0.0) {
            vec2 f = (clip.xy / clip.w * 0.5 + 0.5) * vec2(size) - 0.5;  // texel-centre coordinates
            vec2 base = floor(f);
            vec2 frac = f - base;
            // Offsets below 1/64 texel are the rasterizer's attribute-interpolation error
            // (measured ~1e-3 texel on NVIDIA for a still camera), not motion: land on the
            // texel, so a still view keeps its history unblurred frame after frame.
            frac = mix(frac, round(frac), lessThan(abs(frac - round(frac)), vec2(1.0 / 64.0)));
            float tolerance = u_push.t.previous_eye.w * length(motion.xyz - u_push.t.previous_eye.xyz);
            for (int k = 0; k < 4; ++k) {
                ivec2 offset = ivec2(k & 1, k >> 1);
                ivec2 tap = ivec2(base) + offset;
                float w = (offset.x == 1 ? frac.x : 1.0 - frac.x) * (offset.y == 1 ? frac.y : 1.0 - frac.y);
                // taps of negligible weight are skipped (a still camera lands on texel
                // centres: one tap, a quarter of the loads)
                if (w < 1e-4 || any(lessThan(tap, ivec2(0))) || any(greaterThanEqual(tap, size))) continue;
                vec4 g = imageLoad(s_history_geometry, tap);
                if (g.w != motion.w || abs(dot(g.xyz - motion.xyz, n)) > tolerance) continue;
                if (dot(imageLoad(s_history_normal, tap).xyz, n) < u_push.t.params.y) continue;
                vec4 h = imageLoad(s_history_irradiance, tap);
                history_e += w * h.rgb;
                frames += w * h.w;
                if (indirect) history_i += w * imageLoad(s_history_indirect, tap).rgb;
                weight += w;
            }
        }
        if (weight >= u_push.t.params.z) {
            history_e /= weight;
            history_i /= weight;
            frames /= weight;
            // A blend of weight alpha is worth about 1 / alpha frames, whatever it has seen:
            // capping the length there leaves the blend as it was and lets a running mean
            // that starts on this history (ACCUMULATE once the view is still) weigh it so.
            frames = min(frames, 1.0 / max(u_push.t.params.x, 1e-6) - 1.0);
            alpha = max(u_push.t.params.x, 1.0 / (frames + 1.0));
        } else {  // disoccluded (or off screen): the history is rejected
            history_e = history_i = vec3(0.0);
            frames = 0.0;
        }
    }
    vec3 out_e = mix(history_e, e, alpha);
    vec3 out_i = mix(history_i, ind, alpha);
    float count = surface ? min(frames, 1e6) + 1.0 : 0.0;
    imageStore(s_frame_irradiance, px, vec4(out_e, 0.0));
    imageStore(s_next_irradiance, px, vec4(out_e, count));
    imageStore(s_next_geometry, px, vec4(p.xyz, surface ? motion.w : 0.0));
    imageStore(s_next_normal, px, vec4(n, 0.0));
    if (indirect) imageStore(s_next_indirect, px, vec4(out_i, count));
}
