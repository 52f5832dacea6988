"""Stratified sample points on UsdLux area lights, for explicit light sampling.

Each sampler returns an `AreaSource`: points on the light's emitting surface in world
space (the light's transform applied to its local shape, as usd_io.light_field does),
their emitting normals, and each sample's share L A / n of the light. Rect and disk
lights emit from their -Z side (`Light.axis`), spheres outward.
"""
from __future__ import annotations

import numpy as np

from .solver import AreaSource

SAMPLES = 64


def _jittered_grid(n: int, rng) -> np.ndarray:
    k = int(np.ceil(np.sqrt(n)))
    g = (np.stack(np.meshgrid(np.arange(k), np.arange(k)), axis=-1).reshape(-1, 2) + rng.uniform(size=(k * k, 2)))
    return g / k


def _source(points, normals, radiance, area) -> AreaSource:
    return AreaSource(points, normals, np.asarray(radiance, float) * area / len(points))


def rect_samples(light, n: int, rng) -> AreaSource:
    from ..usd_io.light_field import rect_corners

    c = rect_corners(light)
    uv = _jittered_grid(n, rng)
    pts = c[0] + uv[:, :1] * (c[1] - c[0]) + uv[:, 1:] * (c[3] - c[0])
    area = float(np.linalg.norm(np.cross(c[1] - c[0], c[3] - c[0])))
    return _source(pts, np.broadcast_to(light.axis, pts.shape).copy(), light.radiance * light.diffuse, area)


def disk_samples(light, n: int, rng) -> AreaSource:
    uv = _jittered_grid(n, rng)
    r, phi = light.radius * np.sqrt(uv[:, 0]), 2 * np.pi * uv[:, 1]  # area-uniform
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)], axis=1)
    pts = local @ light.linear + light.position
    # area of the transformed disk: pi r^2 times the xy-plane's scale
    scale = float(np.linalg.norm(np.cross(light.linear[0], light.linear[1])))
    return _source(pts, np.broadcast_to(light.axis, pts.shape).copy(), light.radiance * light.diffuse,
                   np.pi * light.radius ** 2 * scale)


def sphere_samples(light, n: int, rng) -> AreaSource:
    uv = _jittered_grid(n, rng)
    z, phi = 1 - 2 * uv[:, 0], 2 * np.pi * uv[:, 1]  # area-uniform on the sphere
    s = np.sqrt(np.maximum(0, 1 - z * z))
    unit = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
    pts = light.radius * unit @ light.linear + light.position
    normals = unit @ np.linalg.inv(light.linear).T
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return _source(pts, normals, light.radiance * light.diffuse, light.world_area)


def area_light_source(light, rng, n: int = SAMPLES) -> AreaSource | None:
    """Samples of `light`, or None for kinds not sampled yet (cylinder, point, line)."""
    if light.kind == "rect":
        return rect_samples(light, n, rng)
    if light.kind == "disk":
        return disk_samples(light, n, rng)
    if light.kind == "sphere" and not light.treat_as_point:
        return sphere_samples(light, n, rng)
    return None
