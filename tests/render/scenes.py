"""Small hand-written USD stages for the dynamic renderer's tests (metres, Y up).

`stage_text` assembles a stage from pieces: a ground quad of 4 m x 4 m at y = 0 facing
+Y, an axis-aligned box, lights and a camera looking straight down or obliquely.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

HEADER = """#usda 1.0
(
    metersPerUnit = 1
    upAxis = "Y"
{time}
)
"""


def _vec(v) -> str:
    return "(" + ", ".join(f"{float(x):.9g}" for x in v) + ")"


def material(name: str, albedo=(0.5, 0.5, 0.5), emission=(0.0, 0.0, 0.0)) -> str:
    return f"""
def Material "{name}"
{{
    token outputs:surface.connect = </{name}/Surface.outputs:surface>
    def Shader "Surface"
    {{
        uniform token info:id = "UsdPreviewSurface"
        color3f inputs:diffuseColor = {_vec(albedo)}
        color3f inputs:emissiveColor = {_vec(emission)}
        token outputs:surface
    }}
}}
"""


def ground(half: float = 2.0, mat: str = "Grey") -> str:
    h = half
    return f"""
def Mesh "Ground" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"
    point3f[] points = [({-h}, 0, {h}), ({h}, 0, {h}), ({h}, 0, {-h}), ({-h}, 0, {-h})]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    rel material:binding = </{mat}>
}}
"""


def box_points(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


# Outward counter-clockwise quads of box_points' corner order (index = 4x + 2y + z).
BOX_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def box_triangles(lo, hi, offset=(0.0, 0.0, 0.0)) -> np.ndarray:
    p = box_points(lo, hi) + np.asarray(offset, float)
    return np.array([[p[a], p[b], p[c]] for f in BOX_FACES for a, b, c in ((f[0], f[1], f[2]), (f[0], f[2], f[3]))])


def box(lo, hi, mat: str = "Grey", translate_samples: dict | None = None) -> str:
    pts = ", ".join(f"({x:g}, {y:g}, {z:g})" for x, y, z in box_points(lo, hi))
    idx = ", ".join(str(i) for f in BOX_FACES for i in f)
    xform = ""
    if translate_samples:
        samples = ", ".join(f"{t:g}: ({v[0]:g}, {v[1]:g}, {v[2]:g})" for t, v in translate_samples.items())
        xform = f"""
    double3 xformOp:translate.timeSamples = {{ {samples} }}
    uniform token[] xformOpOrder = ["xformOp:translate"]"""
    return f"""
def Mesh "Box" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"
    point3f[] points = [{pts}]
    int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
    int[] faceVertexIndices = [{idx}]
    rel material:binding = </{mat}>{xform}
}}
"""


def distant_light(intensity: float, rotate_xyz=(0.0, 0.0, 0.0)) -> str:
    return f"""
def DistantLight "Sun"
{{
    float inputs:intensity = {intensity}
    float inputs:angle = 0
    float3 xformOp:rotateXYZ = {_vec(rotate_xyz)}
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}}
"""


def sphere_light(intensity: float, radius: float, position) -> str:
    return f"""
def SphereLight "Bulb"
{{
    float inputs:intensity = {intensity}
    float inputs:radius = {radius}
    double3 xformOp:translate = {_vec(position)}
    uniform token[] xformOpOrder = ["xformOp:translate"]
}}
"""


def rect_light(intensity: float, width: float, height: float, position, rotate_xyz) -> str:
    return f"""
def RectLight "Panel"
{{
    float inputs:intensity = {intensity}
    float inputs:width = {width}
    float inputs:height = {height}
    double3 xformOp:translate = {_vec(position)}
    float3 xformOp:rotateXYZ = {_vec(rotate_xyz)}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
"""


def jumping_sphere_light(path: Path, positions: dict, intensity: float = 8.0, radius: float = 0.1) -> Path:
    """A stage: the grey ground, a SphereLight translated by time samples {time: position}
    (time codes 1..2), the camera looking down."""
    samples = ", ".join(f"{t}: {_vec(p)}" for t, p in positions.items())
    bulb = sphere_light(intensity, radius, (0, 0, 0)).replace(
        "double3 xformOp:translate = (0, 0, 0)", f"double3 xformOp:translate.timeSamples = {{ {samples} }}")
    return write_stage(path, material("Grey", (0.5, 0.5, 0.5)), ground(), bulb, camera_down(), time_range=(1, 2))


def sphere_radiance(world: np.ndarray, position, intensity: float, radius: float, albedo: float = 0.5) -> np.ndarray:
    """(N,) exact radiance of ground points (normal +Y) under a sphere light above their
    horizon: albedo / pi x L pi r^2 cos / d^2."""
    v = np.asarray(position, float) - world
    d2 = np.einsum("ni,ni->n", v, v)
    return albedo / np.pi * intensity * np.pi * radius * radius * (v[:, 1] / np.sqrt(d2)) / d2


def near_edge(mask: np.ndarray, width: int = 2) -> np.ndarray:
    """Pixels within `width` of a change of `mask` (shadow-map texels and pixels disagree there)."""
    edge = np.zeros_like(mask)
    for dy in range(-width, width + 1):
        for dx in range(-width, width + 1):
            edge |= np.roll(mask, (dy, dx), axis=(0, 1)) != mask
    return edge


def camera_down(height: float = 3.0) -> str:
    """Looking straight down -Y from (0, height, 0), image up = -Z; about 67 degrees of view."""
    return camera((0, height, 0), (-90, 0, 0))


def camera(translate, rotate_xyz, focal: float = 20, aperture=(26.4, 26.4)) -> str:
    """A perspective Camera "Camera" at `translate`, turned by `rotate_xyz` degrees."""
    return f"""
def Camera "Camera"
{{
    float focalLength = {focal:g}
    float horizontalAperture = {aperture[0]:g}
    float verticalAperture = {aperture[1]:g}
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = {_vec(translate)}
    float3 xformOp:rotateXYZ = {_vec(rotate_xyz)}
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}}
"""


def write_stage(path: Path, *pieces: str, time_range: tuple[float, float] | None = None) -> Path:
    time = f"    startTimeCode = {time_range[0]}\n    endTimeCode = {time_range[1]}" if time_range else ""
    Path(path).write_text(HEADER.format(time=time) + "".join(pieces))
    return Path(path)
