"""Scene geometry for ray-bundles: triangles uploaded once, relative to the scene centre.

Positions are made relative to the bounding-sphere centre in float64 before the cast to
float32, so a scene 10 km from the origin keeps sub-millimetre precision (a float32 at
1e4 m resolves only about 1 mm). Normals, UVs and a height map are uploaded only for
the displaced triangles (the tessellation stages need them; nothing else does), and
per-triangle opacity only when a surface is not opaque (stochastic transparency), and
the opacity textures' buffers only when a material's opacity is a texture. The
triangles are drawn in runs (`ranges`): displaced runs through the tessellation
pipeline, the others through the plain one, each keeping its input triangle id.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import vulkan as vk

from ..vk import buffer
from ..vk.buffer import Buffer
from ..vk.image import SAMPLED, TRANSFER_DST, Image, Sampler
from .frame import bounding_sphere


@dataclass
class Displacement:
    """Per-corner normals (T,3,3), UVs (T,3,2), a height map (H,W) and its scale in
    world units; `phong_alpha` > 0 also curves the triangles. `displaced` (T,) bool
    selects the triangles that are tessellated (default: all); `tess_level` None lets
    the tracer choose it from its pixel size (rbvk.bundle.tessellation)."""

    normals: np.ndarray
    uvs: np.ndarray
    height_map: np.ndarray
    scale: float = 0.0
    tess_level: float | None = 8.0
    phong_alpha: float = 0.0
    displaced: np.ndarray | None = None

    def mask(self, count: int) -> np.ndarray:
        return np.ones(count, bool) if self.displaced is None else np.asarray(self.displaced, bool)


@dataclass(frozen=True)
class DrawRange:
    """Triangles start .. start + count - 1; displaced ones also have normals and UVs
    from row `first_displaced` of the compact displaced-triangle streams."""

    start: int
    count: int
    displaced: bool
    first_displaced: int = 0


def draw_ranges(mask: np.ndarray) -> list[DrawRange]:
    """Maximal runs of equal `mask` (T,) bool."""
    out, done = [], 0
    edges = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
    for a, b in zip(np.r_[0, edges], np.r_[edges, len(mask)]):
        if b > a:
            out.append(DrawRange(int(a), int(b - a), bool(mask[a]), done))
            done += int(b - a) if mask[a] else 0
    return out


def triangle_planes(local: np.ndarray) -> np.ndarray:
    """(T, 4) float32 unit normal and offset of each centre-relative triangle, computed
    in float64 (a zero-area triangle gets a zero plane; it is never rasterized)."""
    n = np.cross(local[:, 1] - local[:, 0], local[:, 2] - local[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    w = np.einsum("ij,ij->i", n, local[:, 0])
    return np.concatenate([n, w[:, None]], axis=1).astype(np.float32)


class BundleGeometry:
    """Triangles (T,3,3) in world space, float64; triangle i gets id i."""

    def __init__(self, device, commands, triangles: np.ndarray, displacement: Displacement | None = None,
                 name: str = "scene", bounds: tuple[np.ndarray, float] | None = None,
                 margin: float = 0.0, opacity: np.ndarray | None = None, opacity_textures=None):
        """`bounds` = (centre, radius) overrides the triangles' own bounding sphere (a
        bake shares one sphere across scene parts; tests align pixels to geometry).
        `opacity` (T,): probability in [0, 1] that a ray meets each triangle; when given,
        the bundles keep each fragment with that probability (stochastic transparency);
        None: every triangle is opaque. `opacity_textures` (rbvk.bake.opacity.OpacityTextures,
        with `opacity`): triangles whose opacity is a texture looked up per fragment."""
        tris = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
        if not np.all(np.isfinite(tris)):
            raise ValueError("triangle positions must be finite")
        self.triangle_count = len(tris)
        self.world_triangles = tris
        self.displacement = displacement
        mask = displacement.mask(len(tris)) if displacement is not None else np.zeros(len(tris), bool)
        self.ranges = draw_ranges(mask)
        if bounds is not None:
            center, radius = np.asarray(bounds[0], dtype=np.float64), float(bounds[1])
        elif len(tris):
            center, radius = bounding_sphere(tris.reshape(-1, 3))
        else:
            center, radius = np.zeros(3), 1.0
        if displacement is not None and mask.any():
            radius += self._displacement_margin(tris[mask], displacement)
        # `margin` (relative) keeps geometry inside the plane when bundles are jittered.
        self.center, self.radius = center, float(radius) * (1.0 + margin)
        self.buffers: list[Buffer] = []
        self.planes: Buffer | None = None
        self.height_image = self.sampler = None
        self.opacity: Buffer | None = None
        # per-fragment opacity textures: {"triangles", "texels", "textures"} buffers, or None
        self.opacity_textures: dict[str, Buffer] | None = None
        if not len(tris):
            return
        usage = buffer.VERTEX | buffer.TRANSFER_DST
        local64 = tris - center
        # Positions are also a storage buffer: passes that need whole triangles (the area
        # lights' exact shadow test) read the same centre-relative copy the rasterizer draws.
        self.buffers.append(self._upload(device, commands, local64.astype(np.float32), usage | buffer.STORAGE,
                                         name + "/positions"))
        self.planes = self._upload(device, commands, triangle_planes(local64), buffer.STORAGE | buffer.TRANSFER_DST,
                                   name + "/planes")
        if opacity is not None:
            alpha = np.clip(np.asarray(opacity, dtype=np.float32).reshape(-1), 0.0, 1.0)
            if alpha.shape != (len(tris),):
                raise ValueError(f"opacity must have one value per triangle ({len(tris)}), not {alpha.shape}")
            self.opacity = self._upload(device, commands, alpha, buffer.STORAGE | buffer.TRANSFER_DST,
                                        name + "/opacity")
            if opacity_textures is not None:
                self.opacity_textures = {
                    key: self._upload(device, commands, np.ascontiguousarray(getattr(opacity_textures, key)),
                                      buffer.STORAGE | buffer.TRANSFER_DST, f"{name}/opacity_{key}")
                    for key in ("triangles", "texels", "textures")}
        if mask.any():
            self.buffers.append(self._upload(device, commands, np.asarray(displacement.normals)[mask].astype(np.float32),
                                             usage, name + "/normals"))
            self.buffers.append(self._upload(device, commands, np.asarray(displacement.uvs)[mask].astype(np.float32),
                                             usage, name + "/uvs"))
            hmap = np.asarray(displacement.height_map, dtype=np.float32)
            self.height_image = Image(device, hmap.shape[1], hmap.shape[0], vk.VK_FORMAT_R32_SFLOAT,
                                      SAMPLED | TRANSFER_DST, name + "/height_map")
            self.height_image.upload(commands, hmap)
            self.sampler = Sampler(device, name + "/height_sampler")

    @staticmethod
    def _displacement_margin(tris: np.ndarray, disp: Displacement) -> float:
        """How far tessellated, displaced surface can leave the flat triangles' sphere:
        the largest height offset plus the Phong bulge (at most alpha * longest edge / 2)."""
        heights = np.abs(np.asarray(disp.height_map, dtype=np.float64))
        edges = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2)
        return abs(disp.scale) * float(heights.max(initial=0.0)) + disp.phong_alpha * 0.5 * float(edges.max(initial=0.0))

    @staticmethod
    def _upload(device, commands, data, usage, name) -> Buffer:
        buf = Buffer(device, data.nbytes, usage, name)
        buf.upload(commands, data)
        return buf

    @property
    def positions(self) -> Buffer | None:
        """Centre-relative float32 corners, 9 floats a triangle (vertex and storage buffer)."""
        return self.buffers[0] if self.buffers else None

    def opacity_texture_bindings(self, device, stand_ins: list, name: str) -> dict[str, Buffer]:
        """{"triangles", "texels", "textures"}: the opacity textures' buffers, or where the
        scene has none 64-byte stand-ins (every binding must point at a live buffer;
        appended to `stand_ins`, which the caller destroys)."""
        if self.opacity_textures is not None:
            return dict(self.opacity_textures)
        out = {}
        for key in ("triangles", "texels", "textures"):
            out[key] = Buffer(device, 64, buffer.STORAGE, f"{name}/no_opacity_{key}")
            stand_ins.append(out[key])
        return out

    @property
    def has_flat(self) -> bool:
        """Some triangles are drawn without tessellation."""
        return any(not r.displaced for r in self.ranges)

    @property
    def has_tessellated(self) -> bool:
        """Some triangles are displaced: the tessellation pipeline is needed."""
        return any(r.displaced for r in self.ranges)

    @property
    def displaced_patches(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(positions, normals, uvs) of the displaced triangles, world space float64."""
        mask = self.displacement.mask(self.triangle_count)
        d = self.displacement
        return self.world_triangles[mask], np.asarray(d.normals)[mask], np.asarray(d.uvs)[mask]

    def destroy(self) -> None:
        for b in self.buffers + [b for b in (self.planes, self.opacity) if b is not None] + list(
                (self.opacity_textures or {}).values()):
            b.destroy()
        self.buffers, self.planes, self.opacity, self.opacity_textures = [], None, None, None
        for r in (self.sampler, self.height_image):
            if r is not None:
                r.destroy()
        self.sampler = self.height_image = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.destroy()
