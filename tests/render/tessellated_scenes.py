"""Tessellated stages for the G-buffer tessellation tests and bench_gbuffer_tessellation:
a flat octahedron that may ask for Phong tessellation, its Phong surface written out in
numpy (Boubekeur and Alexa 2008, with the octahedron's analytic smooth normals), the
displaced floor's analytic height field, and ray casting against both."""
from __future__ import annotations

import numpy as np

from tests.render.rays import first_hit

CENTRE = np.array([0.0, 1.0, 0.0])
OCTAHEDRON = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
FACES = [(0, 2, 4), (2, 1, 4), (1, 3, 4), (3, 0, 4), (2, 0, 5), (1, 2, 5), (3, 1, 5), (0, 3, 5)]  # outward ccw


def octahedron(tessellation: str | None) -> str:
    attr = f'\n    uniform token rbvk:tessellation = "{tessellation}"' if tessellation else ""
    points = ", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in OCTAHEDRON)
    return f"""
def Mesh "Ball" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"{attr}
    point3f[] points = [{points}]
    int[] faceVertexCounts = [{", ".join(["3"] * len(FACES))}]
    int[] faceVertexIndices = [{", ".join(str(i) for f in FACES for i in f)}]
    rel material:binding = </Grey>
    double3 xformOp:translate = ({CENTRE[0]:g}, {CENTRE[1]:g}, {CENTRE[2]:g})
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""


def phong_point(p: np.ndarray, n: np.ndarray, b: np.ndarray, alpha: float) -> np.ndarray:
    """Boubekeur and Alexa's Phong tessellation of one triangle p (3, 3), unit corner
    normals n (3, 3), at barycentrics b (k, 3): the linear point moved towards the
    barycentric mix of its projections onto the corners' tangent planes."""
    lin = b @ p
    proj = [lin - ((lin - p[i]) @ n[i])[:, None] * n[i] for i in range(3)]
    return (1 - alpha) * lin + alpha * sum(b[:, i:i + 1] * proj[i] for i in range(3))


def phong_mesh(alpha: float, level: int) -> tuple[np.ndarray, float]:
    """(micro-triangles of the Phong octahedron at `level`, largest deviation of the
    Phong surface from the flat faces)."""
    ij = [(i, j) for j in range(level + 1) for i in range(level + 1 - j)]
    index = {v: k for k, v in enumerate(ij)}
    bary = np.array([[level - i - j, i, j] for i, j in ij], float) / level
    tris = [(index[i, j], index[i + 1, j], index[i, j + 1]) for j in range(level) for i in range(level - j)]
    tris += [(index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]) for j in range(level)
             for i in range(level - j - 1)]
    out, deviation = [], 0.0
    for face in FACES:
        corners = OCTAHEDRON[list(face)]
        normals = corners / np.linalg.norm(corners, axis=1, keepdims=True)  # the octahedron's smooth normals
        verts = phong_point(corners, normals, bary, alpha)
        deviation = max(deviation, float(np.linalg.norm(verts - bary @ corners, axis=1).max()))
        out.append(verts[np.array(tris)])
    return np.concatenate(out) + CENTRE, deviation


def ray_distances(origins, dirs, triangles, chunk=128) -> np.ndarray:
    return np.concatenate([first_hit(origins[k:k + chunk], dirs[k:k + chunk], triangles)
                           for k in range(0, len(origins), chunk)])



def floor_height(x: np.ndarray, scale: float) -> np.ndarray:
    """The displaced floor of tests/bake/displaced_stage with sinusoid_map(256, 2): y =
    scale h(u), h = 0.5 + 0.5 sin(4 pi u), u = (x + 1) / 2 (the linearly sampled 256
    texels differ from it by < 2e-4 of scale)."""
    return scale * (0.5 + 0.5 * np.sin(4 * np.pi * (x + 1) / 2))


def floor_slope(x: np.ndarray, scale: float) -> np.ndarray:
    return scale * 0.5 * np.cos(4 * np.pi * (x + 1) / 2) * 2 * np.pi


def floor_distances(origins: np.ndarray, dirs: np.ndarray, scale: float) -> np.ndarray:
    """Distance along downward rays to the height field (bisection between y = scale and
    y = 0: y(t) - H(x(t)) decreases along rays steeper than the field's slope)."""
    lo, hi = (scale - origins[:, 1]) / dirs[:, 1], -origins[:, 1] / dirs[:, 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        above = origins[:, 1] + mid * dirs[:, 1] > floor_height(origins[:, 0] + mid * dirs[:, 0], scale)
        lo, hi = np.where(above, mid, lo), np.where(above, hi, mid)
    return 0.5 * (lo + hi)


def gbuffer_distances(position: np.ndarray, centre: np.ndarray, origins, dirs):
    """(distance along each pixel ray to its G-buffer point, hit mask) of a G-buffer
    position image (H, W, 4) relative to `centre`."""
    world = position[..., :3].reshape(-1, 3).astype(np.float64) + centre
    return np.einsum("ni,ni->n", world - origins, dirs), position[..., 3].reshape(-1) > 0


def facing(origins, dirs, distances, hit, width: int, height: int) -> np.ndarray:
    """|cos| between each ray and the surface it meets (normal from the neighbouring
    pixels' points): grazing rays meet an inward chord far along the ray."""
    world = (origins + np.where(hit, distances, 0.0)[:, None] * dirs).reshape(height, width, 3)
    normal = np.cross(np.gradient(world, axis=1), np.gradient(world, axis=0)).reshape(-1, 3)
    return np.abs(np.einsum("ni,ni->n", dirs, normal)) / np.maximum(np.linalg.norm(normal, axis=1), 1e-30)
