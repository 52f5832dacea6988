"""The displaced surface on the CPU: numpy mirror of glsl/include/tessellation.glsl.

The tessellation evaluation stages (bundle and render) place every generated vertex at
`surface_points(b)`: the Phong-tessellated point of the patch at barycentrics b, moved
along the interpolated unit normal by `scale * height(uv)`, the height sampled as the
GPU's linear, clamp-to-edge sampler does. The bake evaluates the same function for the
light-map texels' sample points, normals and areas, and the CPU pre-tessellation
(benchmarks, tests) places its micro-triangle corners with it, so GPU and CPU surfaces
agree to within the micro-triangles' own linear interpolation.
"""
from __future__ import annotations

import numpy as np


def phong_tessellate(p: np.ndarray, n: np.ndarray, b: np.ndarray, alpha: float) -> np.ndarray:
    """phong_tessellate() of tessellation.glsl for (k, 3, 3) corners p, unit corner
    normals n and (k, 3) barycentrics b."""
    lin = np.einsum("ki,kij->kj", b, p)
    q = lin[:, None, :] - np.einsum("kij,kij->ki", lin[:, None, :] - p, n)[..., None] * n
    return lin + alpha * (np.einsum("ki,kij->kj", b, q) - lin)


def sample_height(height_map: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """A VK_FILTER_LINEAR, CLAMP_TO_EDGE lookup of the (H, W) map at (k, 2) uv (u along
    columns, v along rows, texel centres at (i + 0.5) / size)."""
    h = np.asarray(height_map, np.float64)
    rows, cols = h.shape
    x = uv[:, 0] * cols - 0.5
    y = uv[:, 1] * rows - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xa, xb = np.clip(x0, 0, cols - 1), np.clip(x0 + 1, 0, cols - 1)
    ya, yb = np.clip(y0, 0, rows - 1), np.clip(y0 + 1, 0, rows - 1)
    top = h[ya, xa] * (1 - fx) + h[ya, xb] * fx
    bottom = h[yb, xa] * (1 - fx) + h[yb, xb] * fx
    return top * (1 - fy) + bottom * fy


def surface_points(p, n, uv, b, disp) -> np.ndarray:
    """Displaced surface points (k, 3) of patches with corners p (k, 3, 3), unit corner
    normals n (k, 3, 3) and height-map uvs (k, 3, 2), at barycentrics b (k, 3); `disp`
    is a rbvk.bundle.geometry.Displacement (height map, scale, phong_alpha)."""
    x = phong_tessellate(p, n, b, disp.phong_alpha)
    if disp.scale == 0.0:
        return x
    normal = np.einsum("ki,kij->kj", b, n)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    height = sample_height(disp.height_map, np.einsum("ki,kij->kj", b, uv))
    return x + normal * (height * disp.scale)[:, None]


def surface_frames(p, n, uv, b, disp, step) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points, unit normals, area stretch) of the displaced surface at barycentrics b.

    Normals and the stretch (displaced area / flat area) come from central differences
    of `surface_points` over +-`step` (k,) in barycentric units along both patch edges:
    with `step` half a light-map texel the normal is the texel's mean slope, which is
    what the texel's irradiance integrates."""
    step = np.broadcast_to(np.asarray(step, np.float64), (len(b),))[:, None]
    e1, e2 = np.array([-1.0, 1.0, 0.0]), np.array([-1.0, 0.0, 1.0])
    # The formula extends past the patch's edges (barycentrics < 0): a texel on a
    # patch border is differenced symmetrically around its own point.
    d1 = surface_points(p, n, uv, b + step * e1, disp) - surface_points(p, n, uv, b - step * e1, disp)
    d2 = surface_points(p, n, uv, b + step * e2, disp) - surface_points(p, n, uv, b - step * e2, disp)
    cross = np.cross(d1, d2) / (4 * step ** 2)
    area = np.linalg.norm(cross, axis=1)
    flat = np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    normal = np.divide(cross, area[:, None], out=np.zeros_like(cross), where=area[:, None] > 0)
    stretch = np.divide(area, flat, out=np.ones_like(area), where=flat > 0)
    return surface_points(p, n, uv, b, disp), normal, stretch


def smooth_normals(triangles: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """(T, 3, 3) unit corner normals: the area-weighted mean of the face normals of each
    group's triangles sharing a corner position (displacement along them keeps shared
    edges closed; per-face normals would open cracks on curved meshes)."""
    out = np.zeros(triangles.shape)
    face = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])  # |face| = 2 area
    for g in np.unique(groups):
        idx = np.flatnonzero(groups == g)
        corners = triangles[idx].reshape(-1, 3)
        _, inverse = np.unique(corners, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        sums = np.zeros((inverse.max() + 1, 3))
        np.add.at(sums, inverse, np.repeat(face[idx], 3, axis=0))
        sums /= np.maximum(np.linalg.norm(sums, axis=1, keepdims=True), 1e-300)
        out[idx] = sums[inverse].reshape(-1, 3, 3)
    return out


def max_height_slope(height_map: np.ndarray) -> float:
    """Largest |d height / d uv| of the linearly filtered map (per unit of uv)."""
    h = np.asarray(height_map, np.float64)
    rows, cols = h.shape
    gx = np.abs(np.diff(h, axis=1)).max(initial=0.0) * cols
    gy = np.abs(np.diff(h, axis=0)).max(initial=0.0) * rows
    return float(np.hypot(gx, gy))


def tessellation_level(p: np.ndarray, uv: np.ndarray, disp, pixel_size: float, max_level: float) -> tuple[float, float]:
    """(level, micro-edge) for patches p (k, 3, 3): the smallest uniform level at which
    a displaced micro-triangle's edge is no longer than `pixel_size` (edge / level times
    the displacement's stretch sqrt(1 + (scale |grad h|)^2)), capped at `max_level`;
    micro-edge is the resulting longest displaced micro-triangle edge (> pixel_size
    only when capped)."""
    if not len(p):
        return 1.0, 0.0
    longest = displaced_edge(p, uv, disp)
    level = float(np.clip(np.ceil(longest / pixel_size), 1.0, max_level))
    return level, float(longest / level)


def surface_level(p: np.ndarray, n: np.ndarray, uv: np.ndarray, disp, pixel_size: float,
                  max_level: float) -> tuple[float, float]:
    """(level, micro-edge) of a Displacement's patches p (k, 3, 3) (unit corner normals
    n, uvs uv) for a `pixel_size`: the displacement rule (tessellation_level) where the
    height map moves them, and at least the Phong rule (phong_level: flat micro-triangles
    within a pixel of the curved patch) where disp.phong_alpha curves them. The bake's
    bundles, `rbvk render` of a bake and the dynamic G-buffer all choose their level so."""
    if not len(p):
        return 1.0, 0.0
    edge = displaced_edge(p, uv, disp)
    level = float(np.clip(np.ceil(edge / pixel_size), 1.0, max_level)) if disp.scale != 0 else 1.0
    if disp.phong_alpha > 0:
        deviation = phong_deviation(p, n, np.full(len(p), disp.phong_alpha))
        level = max(level, phong_level(deviation, pixel_size, max_level))
    return level, edge / level


def displaced_edge(p: np.ndarray, uv: np.ndarray, disp) -> float:
    """The longest edge of patches p (k, 3, 3) once displaced: its length times the
    stretch sqrt(1 + (scale |grad h|)^2) of the height map at its uv scale."""
    edges = np.linalg.norm(p - np.roll(p, 1, axis=1), axis=2)
    world_area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    e0, e1 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
    uv_area = 0.5 * np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0])
    world_per_uv = np.sqrt(np.divide(world_area, uv_area, out=np.full_like(world_area, np.inf), where=uv_area > 0))
    slope = abs(disp.scale) * max_height_slope(disp.height_map) / world_per_uv  # |grad h| in world units
    return float((edges.max(axis=1) * np.sqrt(1.0 + slope ** 2)).max())


def gpu_triangle_count(level: int) -> int:
    """Triangles the fixed-function tessellator makes of one triangle patch with all
    levels equal to integer `level` (equal_spacing): concentric rings of 6m - 6
    triangles for m = level, level - 2, ..., and a centre triangle when level is odd."""
    return sum(6 * m - 6 for m in range(level, 1, -2)) + (level % 2)


def grid_barycentrics(level: int) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (V, 3) barycentrics, triangles (level^2, 3) vertex indices) of the
    uniform subdivision of a triangle into level^2 triangles of the input winding."""
    ij = [(i, j) for j in range(level + 1) for i in range(level + 1 - j)]
    index = {v: k for k, v in enumerate(ij)}
    bary = np.array([[(level - i - j) / level, i / level, j / level] for i, j in ij])
    tris = []
    for j in range(level):
        for i in range(level - j):
            tris.append((index[i, j], index[i + 1, j], index[i, j + 1]))
            if i + j + 1 < level:
                tris.append((index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]))
    return bary, np.array(tris)


def pretessellate(p: np.ndarray, n: np.ndarray, uv: np.ndarray, disp, level: int):
    """CPU tessellation of patches p (k, 3, 3) into level^2 flat micro-triangles each,
    their corners on `surface_points`. Returns (micro-triangles (k level^2, 3, 3), parent
    patch (k level^2,), corner barycentrics in the parent (k level^2, 3, 3))."""
    bary, tris = grid_barycentrics(int(level))
    k, v = len(p), len(bary)
    b = np.tile(bary, (k, 1))
    rep = np.repeat(np.arange(k), v)
    verts = surface_points(p[rep], n[rep], uv[rep], b, disp).reshape(k, v, 3)
    micro = verts[:, tris].reshape(-1, 3, 3)
    parent = np.repeat(np.arange(k), len(tris))
    corner_bary = np.broadcast_to(bary[tris], (k,) + tris.shape + (3,)).reshape(-1, 3, 3)
    return micro, parent, corner_bary


def phong_deviation(p: np.ndarray, n: np.ndarray, alpha: np.ndarray) -> float:
    """The largest distance between Phong patches p (k, 3, 3) (unit corner normals n,
    shape factors alpha (k,)) and their flat triangles, sampled at the edge midpoints and
    the centre, where the quadratic patch is largest."""
    if not len(p):
        return 0.0
    probes = np.array([[0.5, 0.5, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [1 / 3, 1 / 3, 1 / 3]])
    b = np.tile(probes, (len(p), 1))
    rep = np.repeat(np.arange(len(p)), len(probes))
    flat = np.einsum("ki,kij->kj", b, p[rep])
    curved = phong_tessellate(p[rep], n[rep], b, np.asarray(alpha, np.float64)[rep][:, None])
    return float(np.linalg.norm(curved - flat, axis=1).max())


def phong_level(deviation: float, pixel_size: float, max_level: float) -> float:
    """The smallest uniform level at which flat micro-triangles stay within `pixel_size`
    of Phong patches that deviate up to `deviation` (phong_deviation) from their flat
    triangles: a Phong patch is quadratic in the barycentrics, so its distance from
    its linear interpolation over micro-triangles 1/level the size is deviation / level^2."""
    return float(np.clip(np.ceil(np.sqrt(deviation / pixel_size)), 1.0, max_level))


def camera_pixel_size(corners: np.ndarray, eye: np.ndarray, world_to_clip: np.ndarray, height: int) -> float:
    """World size of one pixel of a perspective camera at the corner of `corners`
    (k, 3, 3) nearest its `eye`: the clip matrix's y row is P11 times the camera's unit
    up axis, P11 = 2 / (window height at unit distance), so a pixel at distance z spans
    2 z / (P11 height)."""
    distance = max(float(np.linalg.norm(corners - np.asarray(eye), axis=2).min()), 1e-6)
    return 2 * distance / (float(np.linalg.norm(world_to_clip[1, :3])) * height)
