"""Struct layouts and binding numbers shared by Python and GLSL, written once.

Everything a shader and the host must agree on lives here: the numpy dtype of each
struct is derived from the same field list as the GLSL declaration, and
`build_shaders.py` writes `glsl/include/generated/layouts.glsl` from `glsl_header()`.
`tests/unit/test_layouts.py` checks the std140/std430 rules on the CPU and
`tests/gpu/test_layouts_spirv.py` checks the compiled SPIR-V against these tables.

This module imports nothing but numpy, so the shader build can load it without Vulkan.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

# GLSL type -> (numpy scalar, component count, std430 base alignment in bytes).
# vec3 is deliberately absent: its 16-byte alignment with 12-byte size is the classic
# host/GLSL mismatch, so shared structs use vec4 and say what .w holds.
_GLSL_TYPES: dict[str, tuple[str, int, int]] = {
    "float": ("<f4", 1, 4),
    "uint": ("<u4", 1, 4),
    "int": ("<i4", 1, 4),
    "vec2": ("<f4", 2, 8),
    "uvec2": ("<u4", 2, 8),
    "vec4": ("<f4", 4, 16),
    "uvec4": ("<u4", 4, 16),
    "ivec4": ("<i4", 4, 16),
}


@dataclass(frozen=True)
class Field:
    name: str
    glsl_type: str
    doc: str = ""


@dataclass(frozen=True)
class Struct:
    """A struct shared by host and shader, laid out by `rule` ("std430" or "std140")."""

    name: str
    fields: tuple[Field, ...]
    rule: str = "std430"
    doc: str = ""

    def offsets(self) -> list[int]:
        offsets, offset = [], 0
        for f in self.fields:
            align = _GLSL_TYPES[f.glsl_type][2]
            offset = (offset + align - 1) // align * align
            offsets.append(offset)
            offset += _size_of(f.glsl_type)
        return offsets

    @property
    def alignment(self) -> int:
        align = max(_GLSL_TYPES[f.glsl_type][2] for f in self.fields)
        # std140 rounds struct alignment up to a vec4; std430 does not.
        return max(align, 16) if self.rule == "std140" else align

    @property
    def size(self) -> int:
        end = self.offsets()[-1] + _size_of(self.fields[-1].glsl_type)
        return (end + self.alignment - 1) // self.alignment * self.alignment

    @cached_property  # built once: per-direction parameter writes use it on a hot path
    def dtype(self) -> np.dtype:
        formats = []
        for f in self.fields:
            scalar, count, _ = _GLSL_TYPES[f.glsl_type]
            formats.append(scalar if count == 1 else (scalar, (count,)))
        return np.dtype(
            {
                "names": [f.name for f in self.fields],
                "formats": formats,
                "offsets": self.offsets(),
                "itemsize": self.size,
            }
        )

    def zeros(self, n: int | None = None) -> np.ndarray:
        return np.zeros(() if n is None else n, dtype=self.dtype)

    def glsl(self) -> str:
        lines = [f"// {self.doc}" if self.doc else "", f"struct {self.name} {{"]
        for f, off in zip(self.fields, self.offsets()):
            comment = f"  // offset {off}" + (f": {f.doc}" if f.doc else "")
            lines.append(f"    {f.glsl_type} {f.name};{comment}")
        lines.append("};")
        return "\n".join(line for line in lines if line)


def _size_of(glsl_type: str) -> int:
    scalar, count, _ = _GLSL_TYPES[glsl_type]
    return np.dtype(scalar).itemsize * count


# --------------------------------------------------------------------------- structs

BUNDLE_NODE = Struct(
    "BundleNode",
    (
        Field("depth", "float", "dot(p - centre, d): distance along the bundle direction"),
        Field("prim_facing", "uint", "triangle id in bits 0..30, bit 31 set when the ray hits the front side"),
        Field("next", "uint", "index of the next node of this pixel, NODE_NONE ends the list"),
    ),
    doc="One fragment of a per-pixel linked list (12 bytes, as in the measured probe).",
)

TRIANGLE_PLANE = Struct(
    "TrianglePlane",
    (Field("plane", "vec4", "unit normal (xyz) and offset w = dot(n, p) of the centre-relative triangle"),),
    doc="Plane of one input triangle: the append pass intersects its pixel's ray with it exactly.",
)

TEXEL_PLANE = Struct(
    "TexelPlane",
    (
        Field("origin", "vec4", "the triangle's first corner, centre-relative (xyz); w: its atlas x in texels"),
        Field("grad_x", "vec4", "gradient of the atlas x (texels) along the triangle's plane (xyz); w: its atlas y"),
        Field("grad_y", "vec4", "gradient of the atlas y (texels) along the triangle's plane (xyz); w unused"),
    ),
    doc="The light-map lookup of one triangle: atlas (x, y) = (origin.w + grad_x . (p - origin), "
        "grad_x.w + grad_y . (p - origin)) for a point p on (or projected onto) its plane.",
)

BUNDLE_PARAMS = Struct(
    "BundleParams",
    (
        Field("axis_u", "vec4", "image-plane x axis (xyz); w unused"),
        Field("axis_v", "vec4", "image-plane y axis (xyz); w unused"),
        Field("axis_d", "vec4", "bundle direction (xyz); w unused"),
        Field("radius", "float", "half-width of the image plane: it spans [-radius, radius] around its centre"),
        Field("resolution", "uint", "R: the full image plane is R x R pixels"),
        Field("node_capacity", "uint", "nodes the node buffer holds; appends beyond are counted, not written"),
        Field("block_shift", "uint", "log2 of the counting block edge in pixels"),
        Field("blocks_per_row", "uint", "ceil(R / block edge)"),
        Field("tess_level", "float", "tessellation level when the tessellation stages run"),
        Field("phong_alpha", "float", "Phong tessellation shape factor (0 = flat, 0.75 usual)"),
        Field("displacement_scale", "float", "world units per unit of height map"),
        Field("jitter", "vec2", "shift of the image plane (world units along u, v): its focus centre plus sub-pixel jitter"),
        Field("depth_radius", "float", "the scene's bounding-sphere radius: depths along axis_d lie in [-it, it]"),
        Field("seed", "uint", "serial number of the direction: seeds the stochastic-transparency hash"),
    ),
    rule="std140",
    doc="Per-direction parameters of a ray-bundle; a host-mapped uniform buffer rewritten per direction.",
)

TILE_PUSH = Struct(
    "TilePush",
    (
        Field("x0", "uint", "first pixel column of the tile"),
        Field("y0", "uint", "first pixel row of the tile"),
        Field("width", "uint", "tile width in pixels"),
        Field("height", "uint", "tile height in pixels"),
        Field("slot", "uint", "direction slot: index into the parameter and counter arrays"),
    ),
    doc="Push constants: which sub-rectangle of the image plane, for which direction slot.",
)

BUNDLE_COUNTERS = Struct(
    "BundleCounters",
    (
        Field("appended", "uint", "nodes appended this tile (may exceed node_capacity: overflow)"),
        Field("max_list", "uint", "longest list seen by the walk"),
    ),
    doc="Atomic counters of one bundle tile.",
)

EXCHANGE_PARAMS = Struct(
    "ExchangeParams",
    (
        Field("dome_radiance", "vec4", "constant DomeLight radiance (rgb) seen by rays that leave the scene"),
        Field("light_irradiance", "vec4", "direct-light pass: irradiance (rgb) on a surface facing the light"),
        Field("dome_row0", "vec4", "world-to-texture rows of a textured DomeLight (xyz)"),
        Field("dome_row1", "vec4", "(local = w.x * row0 + w.y * row1 + w.z * row2, +Y pole)"),
        Field("dome_row2", "vec4", ""),
        Field("atlas_width", "uint", "light-map atlas width in texels"),
        Field("atlas_height", "uint", "light-map atlas height in texels"),
        Field("texel_count", "uint", "atlas_width * atlas_height: stride between the two half accumulators"),
        Field("dome_textured", "uint", "1: dome_radiance scales the lat-long texture u_dome; 0: constant"),
        Field("sh_order", "uint", "0: irradiance only; 1 or 2: also SH L1 / L2 of incident radiance into s_sh"),
        Field("count_samples", "uint", "1: each deposit also adds 1 to its accumulator's w; 0: w stays 0 (unread)"),
        Field("chain_slots", "uint", "directions a chain takes in a batch (slot / chain_slots is the chain: its source "
              "radiance and half accumulators); 0: one chain"),
        Field("pad2", "uint", ""),
    ),
    rule="std140",
    doc="Radiance-exchange parameters, constant over a bake but for chain_slots (set around each batch).",
)

SHADOW_SAMPLE = Struct(
    "ShadowSample",
    (
        Field("origin_near", "vec4", "light sample point (centre-relative, xyz) and the near plane (w)"),
        Field("normal_far", "vec4", "emitting normal at the sample (xyz; zero: emits all ways) and the far plane (w)"),
        Field("radiance", "vec4", "radiance times the sample's area weight A / N (rgb); w: the shadow bias's floor (m), added to two "
              "shadow-map texels at the receiver (only the depth tests use it)"),
        Field("face_size_count_half", "uvec4", "x unused (the face being drawn is SHADOW_PUSH's), face edge in texels, texel count, accumulator half"),
        Field("sh_order", "uvec4", "x: 0 irradiance only, 1 or 2 also SH L1 / L2 of incident radiance into s_direct_sh; "
              "y: the sample's serial number (seeds stochastic transparency); z: 1 if the scene has non-opaque "
              "surfaces (the lookup then also tests SHADOW_ID_NOT_OPAQUE triangles by depth)"),
        Field("shaping_axis_focus", "vec4", "ShapingAPI: the light's unit axis (xyz, world) and focus (w; 0: none)"),
        Field("shaping_tint", "vec4", "ShapingAPI: focusTint (rgb)"),
        Field("shaping_cone", "vec4", "ShapingAPI cone: x cutoff, y smooth start (radians), z 1 if the cone is on; "
              "w 1 if the light's IES profile (s_ies_profile) applies"),
    ),
    doc="One light sample of the cube shadow map and the explicit area-light sampling pass "
        "(s_shadow_samples: a batch's records, written by the host before each run).",
)

SHADOW_PUSH = Struct(
    "ShadowPush",
    (Field("sample_face", "uvec4", "x: the light sample's record in s_shadow_samples; y: the cube face being drawn "
           "(the raster's; the lookup's is 0); zw unused"),),
    doc="Push constants of the cube shadow map and the area-light lookup: which sample, which face (recorded once "
        "per batch size, so a run's host work is writing its samples' records).",
)

IES_PROFILE_HEADER = Struct(
    "IesProfileHeader",
    (
        Field("frame_x_scale", "vec4", "the light's local X in world space, orthogonal to its axis (xyz); "
              "w: ShapingAPI ies:angleScale"),
        Field("frame_y_normalize", "vec4", "the light's local Y in world space, orthogonal to X and the axis (xyz); "
              "w: the factor the candela values are multiplied by (1 / mean intensity when ies:normalize, else 1)"),
        Field("counts", "uvec4", "x: vertical angles V, y: horizontal angles H"),
    ),
    doc="Head of an IES profile table (glsl/include/ies.glsl), followed by V vertical angles (radians, "
        "ascending), H horizontal angles (radians, 0 .. 2 pi) and the H x V candela values, row h at h V.",
)

RENDER_PUSH = Struct(
    "RenderPush",
    (
        Field("row0", "vec4", "rows of the world-to-clip matrix (column-vector convention)"),
        Field("row1", "vec4", ""),
        Field("row2", "vec4", ""),
        Field("row3", "vec4", ""),
        Field("exposure", "vec4", "linear exposure scale (x)"),
        Field("sh_grid", "uvec4", "SH order of the light maps (x; 0: irradiance map), grid columns (y) and rows (z)"),
        Field("tessellation", "vec4", "displaced meshes: tessellation level, Phong alpha, displacement scale"),
        Field("pixel_sample", "vec4", "xy: one sample's share of the pixel (1 / the sample grid's columns, rows), "
              "the scale of its texture footprint; z: the sample's index, the seed of hashed alpha"),
    ),
    doc="Push constants of the offline render of a bake.",
)

MATERIAL_TEXTURE = Struct(
    "MaterialTexture",
    (
        Field("offset", "uint", "first texel in the material texel buffer (row-major, row 0 at the top)"),
        Field("width", "uint", "texels"),
        Field("height", "uint", "texels"),
        Field("channel", "int", "-1: the rgb output; 0..3: that channel, broadcast to a colour"),
        Field("wrap_s", "uint", "TEXTURE_WRAP_* along s"),
        Field("wrap_t", "uint", "TEXTURE_WRAP_* along t"),
        Field("pad0", "uint", ""),
        Field("pad1", "uint", ""),
        Field("scale", "vec4", "UsdUVTexture scale"),
        Field("bias", "vec4", "UsdUVTexture bias"),
    ),
    doc="A UsdUVTexture for per-pixel lookups: linear RGBA texels (colour space decoded on the host).",
)

OPACITY_TRIANGLE = Struct(
    "OpacityTriangle",
    (
        Field("texture", "int", "MaterialTexture record of the opacity texture; -1: the triangle's constant opacity"),
        Field("threshold", "float", "opacityThreshold: > 0 keeps the fragment where opacity >= it (a cutout), "
              "0 keeps it with probability = opacity"),
        Field("st0", "vec2", "the texture's st at corner 0 (its UsdTransform2d applied)"),
        Field("st1", "vec2", "at corner 1"),
        Field("st2", "vec2", "at corner 2"),
    ),
    doc="Textured opacity of one triangle, for the bundles' and shadow maps' per-fragment presence "
        "(uploaded only when a material has an opacity texture).",
)

def _matrix_rows(doc: str) -> tuple[Field, ...]:
    """Fields row0..row3 of a 4x4 matrix (column-vector convention), `doc` on the first."""
    return tuple(Field(f"row{i}", "vec4", doc if i == 0 else "") for i in range(4))


GBUFFER_PUSH = Struct(
    "GBufferPush",
    (
        *_matrix_rows("rows of the centre-relative world-to-clip matrix (column-vector convention)"),
        Field("eye", "vec4", "camera position (centre-relative, xyz): normals are turned towards it"),
        Field("tessellation", "vec4", "tessellated meshes (Phong, displaced): tessellation level (x)"),
    ),
    doc="Push constants of the G-buffer raster of the dynamic renderer.",
)

TESSELLATION_LEVEL = Struct(
    "TessellationLevel",
    (Field("level", "vec4", "x: this frame's uniform tessellation level of Phong-tessellated and displaced meshes"),),
    doc="The G-buffer's tessellation level, shared with the shadow maps (whose push block is full) so "
        "shadows are cast by the surface that is shaded.",
)

DIRECT_PUSH = Struct(
    "DirectPush",
    (
        *_matrix_rows("distant: rows of the light's orthographic centre-relative world-to-clip matrix; point "
                      "sample: row0 ShapingAPI axis (xyz) and focus (w), row1 focusTint (rgb), row2 cone "
                      "(glsl/include/shaping.glsl; zeros: unshaped), row3 unused"),
        Field("origin_near", "vec4", "point sample: position (centre-relative, xyz), near plane (w); distant: "
              "direction towards the light (xyz)"),
        Field("normal_far", "vec4", "point sample: emitting normal (xyz; zero: emits all ways), far plane (w)"),
        Field("power_bias", "vec4", "point: intensity weight L A / N or L pi r^2 (rgb); distant: irradiance "
              "facing the light (rgb); w: shadow bias floor (m)"),
        Field("kind_face_size", "uvec4", "x: DIRECT_KIND_*, y: cube face drawn, z: shadow map edge (texels), "
              "w: 1 = shadows on"),
    ),
    doc="Push constants of one light sample of the dynamic renderer's direct-light pass (128 bytes).",
)

COMPOSE_PUSH = Struct(
    "ComposePush",
    (
        Field("ambient", "vec4", "unoccluded DomeLight radiance (rgb) added as albedo x ambient; w unused"),
        Field("background", "vec4", "radiance (rgb) of pixels where no surface was hit (the DomeLight's); w: 1 = "
              "times u_sky along the pixel's ray"),
        Field("exposure", "vec4", "x: linear exposure scale (camera exposure times the user's)"),
        Field("flags", "uvec4", "x: 1 = add the GI stage's indirect radiance (u_indirect)"),
        Field("sky_origin", "vec4", "the camera ray through pixel point (0, 0) in the dome texture's frame (xyz)"),
        Field("sky_x", "vec4", "that ray's change per pixel along x (xyz): ray(p) = origin + p.x sky_x + p.y sky_y"),
        Field("sky_y", "vec4", "that ray's change per pixel along y (xyz)"),
    ),
    doc="Push constants of the compose pass: outgoing radiance from irradiance, albedo and emission.",
)

TEMPORAL_PUSH = Struct(
    "TemporalPush",
    (
        *_matrix_rows("rows of the previous frame's centre-relative world-to-clip matrix"),
        Field("previous_eye", "vec4", "previous frame's camera position (centre-relative, xyz); w: depth tolerance "
              "as a fraction of the distance to it"),
        Field("params", "vec4", "x: blend weight alpha of the current frame, y: cosine below which normals "
              "disagree, z: least bilinear weight of agreeing history taps"),
        Field("flags", "uvec4", "x: TEMPORAL_MODE_*, y: 1 = the indirect signal is filtered too"),
    ),
    doc="Push constants of the temporal reprojection / accumulation pass.",
)

LAYOUT_PROBE = Struct(
    "LayoutProbe",
    (
        Field("f", "float"),
        Field("u2", "uvec2"),
        Field("v4", "vec4"),
        Field("i", "int"),
        Field("u", "uint"),
    ),
    doc="Awkwardly aligned probe struct for the std430 round-trip test.",
)

# ---- GI passes (rbvk/passes/rsm.py, ism.py, vpl_gather.py): structs of the interactive renderer's indirect light

VPL = Struct(
    "Vpl",
    (
        Field("position", "vec4", "centre-relative position (xyz, metres); w unused"),
        Field("normal", "vec4", "unit normal of the side the light reached (xyz); w: the rgb sum of the reflected "
                                "exitance there (W/m^2), so w / (rgb sum of flux) = N x its area density (MIS)"),
        Field("flux", "vec4", "reflected flux (rgb, W) the VPL re-emits diffusely; w unused"),
    ),
    doc="A virtual point light: a diffuse emitter of flux Phi, radiance Phi cos / pi towards a receiver.",
)

RSM_PUSH = Struct(
    "RsmPush",
    (
        Field("axis_x", "vec4", "light frame x axis (world xyz); distant: the image-plane u axis; "
                                "w: ShapingAPI focus (<= 0: none)"),
        Field("axis_y", "vec4", "light frame y axis; distant: the image-plane v axis; w: focusTint red"),
        Field("axis_z", "vec4", "light frame z axis; distant: the direction light travels; rect/disk: emits to -z; "
                                "w: focusTint green"),
        Field("origin_radius", "vec4", "light origin (centre-relative xyz; distant: 0) and the scene radius (w)"),
        Field("power", "vec4", "distant: irradiance facing the light; local: radiant intensity on the axis, unshaped "
                               "(rgb, W/sr); w: focusTint blue"),
        Field("near_far", "vec4", "cube faces: near (x) and far (y) planes in metres; z, w: ShapingAPI cone cutoff "
                                  "and smooth start (radians)"),
        Field("mode_face_size", "uvec4", "x: RSM_DISTANT / RSM_COSINE / RSM_ISOTROPIC, y: face drawn, z: face edge S; "
                                         "w: bit 0 where the ShapingAPI cone cuts, bit 1 where s_rsm_ies holds "
                                         "the light's IES profile"),
    ),
    doc="Push constants of the reflective shadow map raster and resolve.",
)

ISM_PUSH = Struct(
    "IsmPush",
    (
        Field("vpl_count", "uint", "VPLs (one paraboloid map each)"),
        Field("point_count", "uint", "scene points"),
        Field("map_size", "uint", "edge S of one paraboloid map in texels (a power of two, at most 64)"),
        Field("point_stride", "uint", "map v splats the points i with i % point_stride == v % point_stride"),
        Field("query_count", "uint", "visibility queries (ism_query.comp)"),
        Field("bias", "float", "relative depth bias of the visibility lookup"),
        Field("slope_bias", "float", "slope-scaled part of the bias, in map texels (ism.glsl)"),
        Field("point_radius", "float", "radius (m) of the surface disc one point stands for: its splat footprint"),
    ),
    doc="Push constants of the imperfect shadow map splat, pull-push and queries.",
)

VPL_SAMPLE_PUSH = Struct(
    "VplSamplePush",
    (
        Field("texel_count", "uint", "texels of the reflective shadow map (width x height)"),
        Field("width", "uint", "RSM width: texel i is (i % width, i / width)"),
        Field("vpl_count", "uint", "VPLs to draw"),
        Field("vpl_offset", "uint", "first VPL slot written"),
        Field("seed", "uint", "random stream of this frame's draws"),
        Field("pad0", "uint", ""),
        Field("pad1", "uint", ""),
        Field("pad2", "uint", ""),
    ),
    doc="Push constants of the GPU VPL sampler (prefix sum over RSM flux, binary search per VPL).",
)

GATHER_PUSH = Struct(
    "GatherPush",
    (
        Field("width", "uint", "frame width in pixels"),
        Field("height", "uint", "frame height in pixels"),
        Field("interleave", "uint", "interleave block edge n: n x n VPL subsets (1: every pixel sees every VPL)"),
        Field("vpl_count", "uint", "VPLs in the buffer; subset k holds those with index % (n*n) == k"),
        Field("normal_power", "float", "filter: weight = max(dot(n_p, n_q), 0)^normal_power ..."),
        Field("plane_scale", "float", "... * exp(-(distance of q from p's tangent plane / plane_scale)^2)"),
        Field("ism_bias", "float", "relative depth bias of the ISM visibility lookup"),
        Field("ism_size", "uint", "edge of one paraboloid map in texels"),
        Field("ism_slope_bias", "float", "slope-scaled part of the ISM bias, in map texels (ism.glsl)"),
        Field("mis_eye_density", "float", "MIS: eye directions a frame x their solid-angle density; 0: no MIS"),
        Field("mis_beta", "float", "MIS heuristic exponent (1 balance, 2 power)"),
        Field("pad0", "float", ""),
    ),
    doc="Push constants of the G-buffer split, interleaved VPL gather and geometry-aware filter.",
)

EYE_SHADE_PUSH = Struct(
    "EyeShadePush",
    (
        Field("width", "uint", "frame width in pixels"),
        Field("height", "uint", "frame height in pixels"),
        Field("directions", "uint", "K: eye directions (bundles) this frame, one atlas tile each"),
        Field("columns", "uint", "tiles per row of the eye atlas: direction k sits at (k % columns, k / columns)"),
        Field("interleave", "uint", "the VPL gather's interleave n (its class sizes enter q_vpl)"),
        Field("vpl_count", "uint", "VPLs of the frame (0: the eye strategy takes all the weight)"),
        Field("mis", "uint", "1: weight each eye sample by its MIS weight against the VPLs; 0: weight 1"),
        Field("add_to_gathered", "uint", "1: also add the eye irradiance into the gather's irradiance image"),
        Field("direction_pdf", "float", "solid-angle density of one eye direction at x (1 / (2 pi): +-d hemisphere)"),
        Field("mis_beta", "float", "MIS heuristic exponent (1 balance, 2 power)"),
        Field("bounce_light", "uint", "1: also add the atlas' light of eye bounces 2..K (MIS weight 1)"),
        Field("pad1", "float", ""),
    ),
    doc="Push constants of the eye-subpath shade: MIS-weighted one-bounce light from the eye atlas.",
)

EYE_BOUNCE_PUSH = Struct(
    "EyeBouncePush",
    (
        Field("width", "uint", "frame width in pixels (one atlas tile)"),
        Field("height", "uint", "frame height in pixels"),
        Field("directions", "uint", "K: the frame's bundles, all kept (one archive slot each)"),
        Field("columns", "uint", "tiles per row of the eye atlas"),
        Field("bounce", "uint", "the eye vertex this step finds (2: from the first bounce point)"),
        Field("accumulate_only", "uint", "1: only add the last vertex's light to the bounce radiance"),
        Field("seed", "uint", "frame seed of the bundle choice"),
        Field("node_stride", "uint", "nodes per archive slot (the tracer's counted capacity)"),
    ),
    doc="Push constants of the multi-bounce eye step: continue every eye path in a random kept bundle.",
)

SPLAT_POINT = Struct(
    "SplatPoint",
    (
        Field("position", "vec4", "centre-relative point on its triangle (xyz, metres); w: radius of its disc (m)"),
        Field("prim", "uvec4", "x: the triangle it lies on (its plane and albedo); yzw unused"),
    ),
    doc="A scene point of imperfect ray-bundle tracing: a disc in its triangle's plane (rbvk/passes/bundle_splat.py).",
)

STRUCTS: tuple[Struct, ...] = (
    BUNDLE_NODE,
    TRIANGLE_PLANE,
    TEXEL_PLANE,
    BUNDLE_PARAMS,
    TILE_PUSH,
    BUNDLE_COUNTERS,
    EXCHANGE_PARAMS,
    SHADOW_SAMPLE,
    SHADOW_PUSH,
    IES_PROFILE_HEADER,
    RENDER_PUSH,
    MATERIAL_TEXTURE,
    OPACITY_TRIANGLE,
    GBUFFER_PUSH,
    TESSELLATION_LEVEL,
    DIRECT_PUSH,
    COMPOSE_PUSH,
    TEMPORAL_PUSH,
    LAYOUT_PROBE,
    VPL,
    RSM_PUSH,
    ISM_PUSH,
    GATHER_PUSH,
    VPL_SAMPLE_PUSH,
    EYE_SHADE_PUSH,
    EYE_BOUNCE_PUSH,
    SPLAT_POINT,
)

# --------------------------------------------------------------------------- constants

CONSTANTS: dict[str, int] = {
    "NODE_NONE": 0xFFFFFFFF,
    "FACING_BIT": 0x80000000,
    "PRIM_MASK": 0x7FFFFFFF,
    "WALK_GROUP_SIZE": 8,
    # Directions one batch submission traces (parameter and counter slots).
    "BATCH_SLOTS": 64,
    # The area lights' cube shadow maps: each texel's id is 1 + its nearest triangle
    # (0: nothing), with this bit where that triangle is not opaque (stochastic
    # transparency or an opacity texture: not tested exactly, by depth instead).
    "SHADOW_ID_NOT_OPAQUE": 0x80000000,
    # Sub-cells per texel edge: the atlas's supersampling and the light-leak fix's cells.
    "LIGHTMAP_SUPERSAMPLE": 4,
    # Light-leak test: a back face within this many bundle pixels counts as "near".
    "BACKFACE_NEAR_PIXELS": 4,
    # UsdUVTexture wrap modes (MaterialTexture.wrap_s / wrap_t).
    "TEXTURE_WRAP_BLACK": 0,
    "TEXTURE_WRAP_CLAMP": 1,
    "TEXTURE_WRAP_REPEAT": 2,
    "TEXTURE_WRAP_MIRROR": 3,
    # Light-sample kinds of the dynamic renderer's direct-light pass.
    "DIRECT_KIND_POINT": 0,
    "DIRECT_KIND_DISTANT": 1,
    # Workgroup edge of the dynamic renderer's per-pixel compute passes.
    "FRAME_GROUP_SIZE": 8,
    # floats of an IesProfileHeader: where a profile's angles start in a table of several
    # (glsl/include/ies_tables.glsl, rbvk.passes.ies_tables)
    "IES_HEAD_FLOATS": 12,
    # Reflective shadow map projections (RsmPush.mode_face_size.x).
    "RSM_DISTANT": 0,
    "RSM_COSINE": 1,
    "RSM_ISOTROPIC": 2,
    # Coefficients of the highest SH order baked (L2: 9 per colour channel).
    "SH_MAX_COEFFICIENTS": 9,
    # What the temporal pass does with history: none (reset), reproject and blend, or
    # accumulate the running mean in place (the reference estimator).
    "TEMPORAL_MODE_RESET": 0,
    "TEMPORAL_MODE_REPROJECT": 1,
    "TEMPORAL_MODE_ACCUMULATE": 2,
    # Imperfect ray-bundle tracing: a point's splat reaches at most this many bundle
    # pixels from its centre (the host raises the point count until its discs fit).
    "SPLAT_MAX_REACH": 8,
    # ... and the append merges a splat into its pixel's last one (same facing) when their
    # planes meet the pixel's ray within this many pixels: one node per surface.
    "SPLAT_MERGE_PIXELS": 1,
}

# --------------------------------------------------------------------------- bindings


@dataclass(frozen=True)
class Binding:
    """One descriptor: the GLSL variable `name` sits at (set, binding) with this kind."""

    name: str
    binding: int
    kind: str  # uniform_buffer | storage_buffer | storage_image | combined_image_sampler
    block: str = ""  # GLSL block type name, for buffers
    element: Struct | None = None  # struct of the block's trailing array (or the block itself)


@dataclass(frozen=True)
class BindingTable:
    """Descriptor set layout of one family of passes, bound at descriptor set `set`."""

    name: str
    bindings: tuple[Binding, ...] = field(default_factory=tuple)
    set: int = 0

    def __getitem__(self, name: str) -> Binding:
        for b in self.bindings:
            if b.name == name:
                return b
        raise KeyError(name)


BUNDLE_BINDINGS = BindingTable(
    "BUNDLE",
    (
        Binding("u_params", 0, "uniform_buffer", "BundleParamsBlock", BUNDLE_PARAMS),
        Binding("s_heads", 1, "storage_image"),
        Binding("s_nodes", 2, "storage_buffer", "BundleNodeBuffer", BUNDLE_NODE),
        Binding("s_counters", 3, "storage_buffer", "BundleCounterBuffer", BUNDLE_COUNTERS),
        Binding("s_block_counts", 4, "storage_buffer", "BlockCountBuffer"),
        Binding("u_height_map", 5, "combined_image_sampler"),
        Binding("s_planes", 6, "storage_buffer", "TrianglePlaneBuffer", TRIANGLE_PLANE),
        Binding("s_opacity", 7, "storage_buffer", "OpacityBuffer"),
        Binding("s_opacity_triangles", 8, "storage_buffer", "OpacityTriangleBuffer", OPACITY_TRIANGLE),
        Binding("s_opacity_texels", 9, "storage_buffer", "OpacityTexelBuffer"),
        Binding("s_opacity_textures", 10, "storage_buffer", "OpacityTextureBuffer", MATERIAL_TEXTURE),
    ),
)

PROBE_BINDINGS = BindingTable(
    "PROBE",
    (Binding("s_probe", 0, "storage_buffer", "LayoutProbeBuffer", LAYOUT_PROBE),),
)

#: What the radiance-exchange pass adds to the bundle's set 0: the triangles' light-map
#: lookups, the outgoing radiance it reads and the irradiance it accumulates.
EXCHANGE_BINDINGS = BindingTable(
    "EXCHANGE",
    (
        Binding("u_exchange", 0, "uniform_buffer", "ExchangeParamsBlock", EXCHANGE_PARAMS),
        Binding("s_texel_planes", 1, "storage_buffer", "TexelPlaneBuffer", TEXEL_PLANE),
        Binding("s_radiance", 2, "storage_buffer", "RadianceBuffer"),
        Binding("s_irradiance", 3, "storage_buffer", "IrradianceBuffer"),
        Binding("s_lightmap_points", 4, "storage_buffer", "LightmapPointBuffer"),
        Binding("u_dome", 5, "combined_image_sampler"),
        Binding("s_sh", 6, "storage_buffer", "ShBuffer"),
    ),
    set=1,
)

#: Explicit light sampling: a cube shadow map seen from one light sample (depth, and the
#: nearest triangle of each texel: SHADOW_ID_*), the scene's triangles (centre-relative
#: corners, 9 floats a triangle: the exact visibility test against the map's triangles;
#: and per triangle 1 + the triangles across its three edges, 0 for none, as a uvec4),
#: and the atlas texels' sample points it lights (and the light's IES profile, when it
#: has one).
SHADOW_BINDINGS = BindingTable(
    "SHADOW",
    (
        Binding("u_shadow_map", 0, "combined_image_sampler"),
        Binding("s_texel_points", 1, "storage_buffer", "TexelPointBuffer"),
        Binding("s_direct", 2, "storage_buffer", "DirectBuffer"),
        Binding("s_direct_sh", 3, "storage_buffer", "DirectShBuffer"),
        Binding("s_shadow_opacity", 4, "storage_buffer", "ShadowOpacityBuffer"),
        Binding("s_shadow_opacity_triangles", 5, "storage_buffer", "ShadowOpacityTriangleBuffer", OPACITY_TRIANGLE),
        Binding("s_shadow_opacity_texels", 6, "storage_buffer", "ShadowOpacityTexelBuffer"),
        Binding("s_shadow_opacity_textures", 7, "storage_buffer", "ShadowOpacityTextureBuffer", MATERIAL_TEXTURE),
        Binding("s_ies_profile", 8, "storage_buffer", "IesProfileBuffer"),
        Binding("u_shadow_ids", 9, "combined_image_sampler"),
        Binding("s_shadow_triangles", 10, "storage_buffer", "ShadowTriangleBuffer"),
        Binding("s_shadow_adjacency", 11, "storage_buffer", "ShadowAdjacencyBuffer"),
        Binding("s_shadow_samples", 12, "storage_buffer", "ShadowSampleBuffer", SHADOW_SAMPLE),
    ),
)

#: The light-leak test (rbvk/passes/backface_test.py): points on surfaces, and per point
#: how many bundle rays of its front hemisphere were tested, how many first hit a back
#: face, and how many of those within BACKFACE_NEAR_PIXELS.
BACKFACE_BINDINGS = BindingTable(
    "BACKFACE",
    (
        Binding("s_probe_points", 0, "storage_buffer", "ProbePointBuffer"),
        Binding("s_backface_counts", 1, "storage_buffer", "BackfaceCountBuffer"),
    ),
    set=1,
)

#: Light probes (rbvk/passes/light_probes.py, beside BUNDLE_BINDINGS and the light-map
#: target's EXCHANGE_BINDINGS): the probes' centre-relative positions, per half (even and
#: odd direction slots) and probe the SH L2 of incident radiance (9 RGB coefficients),
#: and per probe the bundle rays that reached it and those that found a back side there.
LIGHT_PROBE_BINDINGS = BindingTable(
    "LIGHT_PROBE",
    (
        Binding("s_light_probe_points", 0, "storage_buffer", "LightProbePointBuffer"),
        Binding("s_light_probe_sh", 1, "storage_buffer", "LightProbeShBuffer"),
        Binding("s_light_probe_counts", 2, "storage_buffer", "LightProbeCountBuffer"),
    ),
    set=2,
)

#: The offline render of a bake: the baked irradiance atlas, its SH coefficient maps
#: side by side in one image (coefficient k at grid cell (k % columns, k / columns)), the
#: height map of displaced meshes, and the material textures looked up per pixel
#: (texels, their MaterialTexture records, four record indices a triangle: albedo,
#: emission, opacity and the normal map, -1 for a constant), per triangle its constant
#: opacity and opacityThreshold (vec2), and per triangle its normal map's tangent frame
#: (vec4: the unit tangent along +s, and w the handedness: bitangent = w cross(N, T)).
RENDER_BINDINGS = BindingTable(
    "RENDER",
    (
        Binding("u_irradiance", 0, "combined_image_sampler"),
        Binding("u_sh", 1, "combined_image_sampler"),
        Binding("u_displacement_heights", 2, "combined_image_sampler"),
        Binding("s_material_texels", 8, "storage_buffer", "MaterialTexelBuffer"),
        Binding("s_material_textures", 9, "storage_buffer", "MaterialTextureBuffer", MATERIAL_TEXTURE),
        Binding("s_triangle_textures", 10, "storage_buffer", "TriangleTextureBuffer"),
        Binding("s_triangle_opacity", 11, "storage_buffer", "TriangleOpacityBuffer"),
        Binding("s_triangle_tangents", 12, "storage_buffer", "TriangleTangentBuffer"),
    ),
)

#: One descriptor set for the dynamic renderer's per-pixel compute passes (direct light,
#: compose, tone mapping; the GI passes may add theirs): the G-buffer, read as sampled
#: images (rbvk/render/gbuffer.py), the current light sample's shadow maps, and the
#: frame's irradiance, radiance and display images, and the GI stage's indirect radiance
#: (RGBA32F, GENERAL layout). Each shader declares what it uses.
FRAME_BINDINGS = BindingTable(
    "FRAME",
    (
        Binding("u_gb_position", 0, "combined_image_sampler"),
        Binding("u_gb_normal", 1, "combined_image_sampler"),
        Binding("u_gb_albedo", 2, "combined_image_sampler"),
        Binding("u_gb_emission", 3, "combined_image_sampler"),
        Binding("u_cube_map", 4, "combined_image_sampler"),
        Binding("u_ortho_map", 5, "combined_image_sampler"),
        Binding("s_frame_irradiance", 6, "storage_image"),
        Binding("s_frame_radiance", 7, "storage_image"),
        Binding("s_display", 8, "storage_image"),
        Binding("u_indirect", 9, "combined_image_sampler"),
        Binding("u_gb_motion", 10, "combined_image_sampler"),
        Binding("u_sky", 11, "combined_image_sampler"),
        Binding("s_ies_profiles", 12, "storage_buffer", "IesProfilesBuffer"),
    ),
)

#: The G-buffer's tessellation pipeline (rbvk/passes/gbuffer.py; only a scene with
#: Phong-tessellated or displaced meshes builds it): the height map of displaced meshes.
GBUFFER_BINDINGS = BindingTable(
    "GBUFFER",
    (Binding("u_surface_heights", 0, "combined_image_sampler"),),
)

#: The direct-light shadow maps' tessellation pipelines (set 1 beside FRAME_BINDINGS;
#: rbvk/passes/direct_light.py, only with tessellated meshes): the height map and the
#: frame's level.
CASTER_BINDINGS = BindingTable(
    "CASTER",
    (
        Binding("u_caster_heights", 0, "combined_image_sampler"),
        Binding("u_caster_level", 1, "uniform_buffer", "CasterLevelBlock", TESSELLATION_LEVEL),
    ),
    set=1,
)

#: The temporal pass's history (set 1 beside FRAME_BINDINGS): ping-pong pairs (last
#: frame's, read; this frame's, written) of the filtered irradiance (rgb, w = frames of
#: history), the surfaces they were computed on (centre-relative position, w = object
#: id; normal), and the filtered indirect radiance; the GI stage's current indirect
#: radiance is read from u_current_indirect. All in GENERAL layout.
TEMPORAL_BINDINGS = BindingTable(
    "TEMPORAL",
    (
        Binding("s_history_irradiance", 0, "storage_image"),
        Binding("s_next_irradiance", 1, "storage_image"),
        Binding("s_history_geometry", 2, "storage_image"),
        Binding("s_next_geometry", 3, "storage_image"),
        Binding("s_history_normal", 4, "storage_image"),
        Binding("s_next_normal", 5, "storage_image"),
        Binding("s_history_indirect", 6, "storage_image"),
        Binding("s_next_indirect", 7, "storage_image"),
        Binding("u_current_indirect", 8, "combined_image_sampler"),
    ),
    set=1,
)

#: Generic in/out buffers of the GLSL module test kernels (glsl/tests/*.comp).
KERNEL_TEST_BINDINGS = BindingTable(
    "KERNEL_TEST",
    (
        Binding("s_input", 0, "storage_buffer", "KernelInput"),
        Binding("s_output", 1, "storage_buffer", "KernelOutput"),
    ),
)

#: Reflective shadow map resolve: the raster's triangle ids, the scene's planes and
#: per-triangle albedo in, the RSM's position / normal / flux images out.
RSM_BINDINGS = BindingTable(
    "RSM",
    (
        Binding("u_rsm_ids", 0, "combined_image_sampler"),
        Binding("s_rsm_planes", 1, "storage_buffer", "RsmPlaneBuffer", TRIANGLE_PLANE),
        Binding("s_rsm_albedo", 2, "storage_buffer", "RsmAlbedoBuffer"),
        Binding("s_rsm_position", 3, "storage_image"),
        Binding("s_rsm_normal", 4, "storage_image"),
        Binding("s_rsm_flux", 5, "storage_image"),
        Binding("s_rsm_ies", 6, "storage_buffer", "RsmIesBuffer"),
    ),
)

#: Imperfect shadow maps: scene points and VPLs in, an atlas of paraboloid depth maps
#: (one per VPL) out; the gather binds this set too for its visibility lookups.
ISM_BINDINGS = BindingTable(
    "ISM",
    (
        Binding("s_ism_points", 0, "storage_buffer", "IsmPointBuffer"),
        Binding("s_ism_vpls", 1, "storage_buffer", "IsmVplBuffer", VPL),
        Binding("s_ism_splat", 2, "storage_buffer", "IsmSplatBuffer"),
        Binding("s_ism_depth", 3, "storage_buffer", "IsmDepthBuffer"),
        Binding("s_ism_queries", 4, "storage_buffer", "IsmQueryBuffer"),
        Binding("s_ism_visible", 5, "storage_buffer", "IsmVisibleBuffer"),
    ),
)

#: VPL sampling on the GPU: the RSM's images in, the flux prefix sum and the VPLs out.
VPL_SAMPLE_BINDINGS = BindingTable(
    "VPL_SAMPLE",
    (
        Binding("s_sample_position", 0, "storage_image"),
        Binding("s_sample_normal", 1, "storage_image"),
        Binding("s_sample_flux", 2, "storage_image"),
        Binding("s_sample_cdf", 3, "storage_buffer", "SampleCdfBuffer"),
        Binding("s_sample_vpls", 4, "storage_buffer", "SampleVplBuffer", VPL),
    ),
)

#: G-buffer split, interleaved gather and geometry-aware filter (set 1, beside ISM_BINDINGS).
GATHER_BINDINGS = BindingTable(
    "GATHER",
    (
        Binding("u_gbuffer_position", 0, "combined_image_sampler"),
        Binding("u_gbuffer_normal", 1, "combined_image_sampler"),
        Binding("u_gbuffer_albedo", 2, "combined_image_sampler"),
        Binding("s_split_position", 3, "storage_image"),
        Binding("s_split_normal", 4, "storage_image"),
        Binding("s_gathered", 5, "storage_image"),
        Binding("s_indirect", 6, "storage_image"),
    ),
    set=1,
)

#: Eye subpaths of the bidirectional estimator (set 1; beside BUNDLE_BINDINGS for the
#: bundle connection, beside ISM_BINDINGS for the shade): the frame's G-buffer, the eye
#: atlas (one frame-sized tile per direction: bounce point y, its normal and albedo, and
#: its direct irradiance), per-triangle albedo, and the eye irradiance out.
EYE_BINDINGS = BindingTable(
    "EYE",
    (
        Binding("u_eye_gb_position", 0, "combined_image_sampler"),
        Binding("u_eye_gb_normal", 1, "combined_image_sampler"),
        Binding("s_eye_position", 2, "storage_image"),
        Binding("s_eye_normal", 3, "storage_image"),
        Binding("s_eye_albedo", 4, "storage_image"),
        Binding("s_eye_direct", 5, "storage_image"),
        Binding("s_eye_triangle_albedo", 6, "storage_buffer", "EyeTriangleAlbedoBuffer"),
        Binding("s_eye_irradiance", 7, "storage_image"),
        Binding("s_eye_gathered", 8, "storage_image"),
        Binding("s_eye_bounce_radiance", 9, "storage_image"),
    ),
    set=1,
)

#: Multi-bounce eye paths (set 1, beside BUNDLE_BINDINGS for the bundles' parameters and
#: planes): every bundle of the frame kept (heads and nodes, one slot each, in the
#: linked-list format of BUNDLE_BINDINGS), the first bounce's atlas, the path atlas of
#: the current vertex (lit by the direct pass as a G-buffer), throughput and the
#: accumulated light of bounces 2..K.
EYE_BOUNCE_BINDINGS = BindingTable(
    "EYE_BOUNCE",
    (
        Binding("s_bounce_heads", 0, "storage_buffer", "BounceHeadBuffer"),
        Binding("s_bounce_nodes", 1, "storage_buffer", "BounceNodeBuffer", BUNDLE_NODE),
        Binding("s_bounce_first_position", 2, "storage_image"),
        Binding("s_bounce_first_normal", 3, "storage_image"),
        Binding("s_bounce_first_albedo", 4, "storage_image"),
        Binding("s_bounce_position", 5, "storage_image"),
        Binding("s_bounce_normal", 6, "storage_image"),
        Binding("s_bounce_albedo", 7, "storage_image"),
        Binding("s_bounce_direct", 8, "storage_image"),
        Binding("s_bounce_throughput", 9, "storage_image"),
        Binding("s_bounce_radiance", 10, "storage_image"),
        Binding("s_bounce_triangle_albedo", 11, "storage_buffer", "BounceTriangleAlbedoBuffer"),
        Binding("s_bounce_triangles", 12, "storage_buffer", "BounceTriangleBuffer"),
    ),
    set=1,
)

#: Imperfect ray-bundle tracing (set 1, beside BUNDLE_BINDINGS): the scene points splatted
#: into the bundle's lists instead of its triangles, and per pixel the triangle of the
#: last fragment appended there (r32ui, tile-sized: repeats of it are skipped).
SPLAT_BINDINGS = BindingTable(
    "SPLAT",
    (Binding("s_splat_points", 0, "storage_buffer", "SplatPointBuffer", SPLAT_POINT),
     Binding("s_splat_last", 1, "storage_image")),
    set=1,
)

BINDING_TABLES: tuple[BindingTable, ...] = (BUNDLE_BINDINGS, EXCHANGE_BINDINGS, SHADOW_BINDINGS, RENDER_BINDINGS,
                                             PROBE_BINDINGS, KERNEL_TEST_BINDINGS, FRAME_BINDINGS,
                                             RSM_BINDINGS, ISM_BINDINGS, GATHER_BINDINGS, VPL_SAMPLE_BINDINGS,
                                             EYE_BINDINGS, TEMPORAL_BINDINGS, BACKFACE_BINDINGS, LIGHT_PROBE_BINDINGS,
                                             GBUFFER_BINDINGS, CASTER_BINDINGS, EYE_BOUNCE_BINDINGS, SPLAT_BINDINGS)


def glsl_header() -> str:
    """The generated GLSL include: structs, constants and binding numbers."""
    out = [
        "// Generated by build_shaders.py from rbvk/layouts.py. Do not edit.",
        "#ifndef RBVK_GENERATED_LAYOUTS_GLSL",
        "#define RBVK_GENERATED_LAYOUTS_GLSL",
        "",
    ]
    for name, value in CONSTANTS.items():
        # Large values need the u suffix to stay unsigned; small ones stay plain ints so
        # they also serve as layout qualifiers and array sizes.
        out.append(f"#define {name} {value}{'u' if value > 0xFFFF else ''}")
    out.append("")
    for table in BINDING_TABLES:
        for b in table.bindings:
            out.append(f"#define {table.name}_BINDING_{b.name.split('_', 1)[1].upper()} {b.binding}")
        out.append(f"#define {table.name}_SET {table.set}")
    out.append("")
    for s in STRUCTS:
        out.append(s.glsl())
        out.append("")
    out.append("#endif")
    return "\n".join(out) + "\n"
