"""The DomeLight seen directly: what a camera ray that meets no surface shows, as
usdview (with dome-light visibility), Karma and Cycles draw it.

A ray's radiance is the light's `radiance` (the spec's L_color: color x intensity x
2^exposure, colour temperature included; usd_io.lights), times its lat-long texture
along the ray: the OpenEXR / hdEmbree layout of usd_io.lights.dome_direction_to_pixel
(+Y pole at the top row, +Z at the centre column, +X at u = 0.25), through the light's
transform, and DomeLight_1's poleAxis Z (usd_io.light_field.dome_texture_to_world). The
`diffuse` multiplier scales only the light surfaces receive, not what the camera sees.
The first DomeLight counts, as in the bake (a second is ignored); a texture format other
than latlong shows the constant radiance, as the bake uses it.

`rbvk render` of a baked stage composes it per pixel sample behind the raster
(rbvk.render.offline.draw_lightmap): a sample that no fragment covers gets the dome along
its own ray, so a pixel's background is box-filtered over the pixel like its surfaces
and a silhouette pixel blends the two by coverage.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

log = logging.getLogger("rbvk.render")

LATLONG_FORMATS = ("latlong", "automatic", "")


@dataclass
class DomeBackground:
    radiance: np.ndarray  # (3,) L_color
    texture: np.ndarray | None = None  # (H, W, 3) linear lat-long image, row 0 = top
    world_to_texture: np.ndarray | None = None  # (3, 3) row vectors: d_texture = d_world @ it

    def along(self, directions: np.ndarray) -> np.ndarray:
        """(..., 3) radiance arriving from world `directions` (..., 3), any length."""
        d = np.asarray(directions, np.float64)
        if self.texture is None:
            return np.broadcast_to(self.radiance, d.shape).copy()
        local = d @ self.world_to_texture
        local = local / np.maximum(np.linalg.norm(local, axis=-1, keepdims=True), 1e-300)
        u = np.mod(0.5 - np.arctan2(local[..., 0], local[..., 2]) / (2.0 * math.pi), 1.0)
        v = np.arccos(np.clip(local[..., 1], -1.0, 1.0)) / math.pi
        return self.radiance * bilinear_latlong(self.texture, u, v)


def bilinear_latlong(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear lookup of a lat-long image at (u, v) in [0, 1] (texel centres at
    (i + 0.5) / size): wrapped around in u (longitude), clamped at the poles in v."""
    h, w = image.shape[:2]
    x, y = u * w - 0.5, np.clip(v * h - 0.5, 0.0, h - 1.0)
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    y0 = y0.astype(np.int64)
    y1 = np.minimum(y0 + 1, h - 1)
    top = image[y0, x0] * (1 - fx) + image[y0, x1] * fx
    bottom = image[y1, x0] * (1 - fx) + image[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def stage_dome(lights) -> DomeBackground | None:
    """The background of a stage's lights (usd_io.lights.load_lights' list): its first
    DomeLight's, or None where it has none."""
    dome = next((light for light in lights if light.kind == "dome"), None)
    return None if dome is None else background_of(dome)


def background_of(dome) -> DomeBackground:
    """What the DomeLight `dome` (a usd_io.lights.Light) shows the camera; a texture that
    cannot be read shows the constant radiance, with a warning (the lighting warns too)."""
    from ..usd_io.light_field import dome_texture_to_world, load_light_texture

    radiance = np.asarray(dome.radiance, np.float64)
    if not dome.texture_file or dome.texture_format not in LATLONG_FORMATS:
        return DomeBackground(radiance)
    try:
        texture = load_light_texture(dome.texture_file)  # cached: read once per file
    except OSError as exc:
        log.warning("%s: inputs:texture:file: %s: the background shows the constant radiance", dome.path, exc)
        return DomeBackground(radiance)
    return DomeBackground(radiance, texture, np.linalg.inv(dome_texture_to_world(dome)))


def ray_basis(dome: DomeBackground | None, world_to_clip: np.ndarray, eye: np.ndarray, width: int,
              height: int) -> np.ndarray:
    """(3, 3) rows origin, per-pixel x, per-pixel y: the camera ray through pixel point
    (x, y) is origin + x row1 + y row2 (unnormalised; a perspective camera's far-plane
    point is affine in the pixel position), in the dome texture's frame, for the GPU's
    lookup (glsl/passes/compose.comp)."""
    d = camera_rays(world_to_clip, eye, width, height, (0.0, 0.0), (np.array([0, 0, 1]), np.array([0, 1, 0])))
    if dome is not None and dome.world_to_texture is not None:
        d = d @ dome.world_to_texture
    return np.stack([d[0], d[1] - d[0], d[2] - d[0]])


def camera_rays(world_to_clip: np.ndarray, position: np.ndarray, width: int, height: int, offset=(0.5, 0.5),
                pixels: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """World directions (unnormalised) of the perspective camera's rays through each
    pixel's point at sub-pixel `offset` (pixel (i, j) is the square [i, i + 1] x
    [j, j + 1], Vulkan's convention: NDC = 2 (i + offset) / size - 1, y down), (H, W, 3),
    or of the pixels `pixels` = (rows, columns) only, (N, 3)."""
    if pixels is None:
        rows, cols = np.mgrid[0:height, 0:width]
    else:
        rows, cols = pixels
    x = 2.0 * (cols + offset[0]) / width - 1.0
    y = 2.0 * (rows + offset[1]) / height - 1.0
    clip = np.stack([x, y, np.ones_like(x), np.ones_like(x)], axis=-1)  # on the far plane
    world = clip @ np.linalg.inv(world_to_clip).T
    return world[..., :3] / world[..., 3:] - np.asarray(position, np.float64)
