"""Stratified sample points on UsdLux area lights, for explicit light sampling.

`area_light_source(light)` returns an `AreaSource` whose `draw(uv)` maps points of the
unit square (the solver's randomised Halton sequence) to points on the light's emitting
surface in world space (the light's
transform applied to its local shape, as usd_io.light_field does) with their emitting
normals, and whose `power` is L A. Rect and disk lights emit from their -Z side
(`Light.axis`), spheres outward.
"""
from __future__ import annotations

import numpy as np

from .solver import AreaSource

def rect_area(light) -> tuple[object, float]:
    from ..usd_io.light_field import rect_corners

    c = rect_corners(light)

    def draw(uv):
        pts = c[0] + uv[:, :1] * (c[1] - c[0]) + uv[:, 1:] * (c[3] - c[0])
        return pts, np.broadcast_to(light.axis, pts.shape).copy()

    return draw, float(np.linalg.norm(np.cross(c[1] - c[0], c[3] - c[0])))


def disk_area(light) -> tuple[object, float]:
    def draw(uv):
        r, phi = light.radius * np.sqrt(uv[:, 0]), 2 * np.pi * uv[:, 1]  # area-uniform
        local = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)], axis=1)
        pts = local @ light.linear + light.position
        return pts, np.broadcast_to(light.axis, pts.shape).copy()

    # the transformed disk's area: pi r^2 times the scale of its xy-plane
    scale = float(np.linalg.norm(np.cross(light.linear[0], light.linear[1])))
    return draw, np.pi * light.radius ** 2 * scale


def sphere_area(light) -> tuple[object, float]:
    inv_t = np.linalg.inv(light.linear).T

    def draw(uv):
        z, phi = 1 - 2 * uv[:, 0], 2 * np.pi * uv[:, 1]  # area-uniform on the sphere
        s = np.sqrt(np.maximum(0, 1 - z * z))
        unit = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
        normals = unit @ inv_t
        return light.radius * unit @ light.linear + light.position, normals / np.linalg.norm(normals, axis=1,
                                                                                              keepdims=True)

    return draw, light.world_area


def area_light_source(light) -> AreaSource | None:
    """The sampler of `light`, or None for kinds not sampled yet (cylinder, point, line)."""
    if light.kind == "rect":
        draw, area = rect_area(light)
    elif light.kind == "disk":
        draw, area = disk_area(light)
    elif light.kind == "sphere" and not light.treat_as_point:
        draw, area = sphere_area(light)
    else:
        return None
    return AreaSource(draw, np.asarray(light.radiance * light.diffuse, float) * area, light.path)
