"""Area-lit scenes with an independent answer, for checking the bake's error estimate
against its true error (tests/bake/test_error_estimate.py, benchmarks/bench_area_error.py).

- `PlaneUnderRect`: a 2 x 2 m floor under a 0.5 x 0.5 m RectLight 0.5 m up, no bounce:
  the exact irradiance at every texel's sample point is Lambert's polygon formula.
- `BoxWithDisk`: a closed 1 m box (albedo 0.5) lit by a DiskLight under its ceiling, a
  block on its floor casting a soft shadow, `bounces` 0 or 1: the answer is a converged
  bake of the same scene (4096 light samples, 8192 directions), whose own error is a
  small fraction of the runs checked against it.
"""
from __future__ import annotations

import numpy as np

from rbvk.bake.atlas import build_atlas, texel_points
from rbvk.bake.solver import AreaSource, bake


def quad(corner, e0, e1):
    """Two triangles of the parallelogram corner + [0,1] e0 + [0,1] e1, normal e0 x e1."""
    c, a, b = (np.asarray(v, float) for v in (corner, e0, e1))
    return np.array([[c, c + a, c + a + b], [c, c + a + b, c + b]])


def rect_source(corners: np.ndarray, radiance: float) -> AreaSource:
    """A parallelogram light (corners 0, 1, 3 span it) emitting down (-y)."""
    e0, e1 = corners[1] - corners[0], corners[3] - corners[0]

    def draw(uv):
        pts = corners[0] + uv[:, :1] * e0 + uv[:, 1:] * e1
        return pts, np.broadcast_to([0.0, -1.0, 0.0], pts.shape).copy()

    return AreaSource(draw, np.full(3, radiance) * np.linalg.norm(np.cross(e0, e1)), "rect")


def disk_source(centre, radius: float, radiance: float) -> AreaSource:
    """A horizontal disk light emitting down (-y), area-uniform samples."""
    centre = np.asarray(centre, float)

    def draw(uv):
        r, phi = radius * np.sqrt(uv[:, 0]), 2 * np.pi * uv[:, 1]
        pts = centre + np.stack([r * np.cos(phi), np.zeros_like(r), r * np.sin(phi)], axis=1)
        return pts, np.broadcast_to([0.0, -1.0, 0.0], pts.shape).copy()

    return AreaSource(draw, np.full(3, radiance) * np.pi * radius ** 2, "disk")


class PlaneUnderRect:
    """Floor y = 0 over [-1, 1]^2 (normal +y), a 0.5 m square light at y = 0.5."""

    def __init__(self, texel: float = 0.05, radiance: float = 10.0):
        from rbvk.usd_io.light_field import polygon_irradiance

        self.triangles = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
        self.atlas = build_atlas(self.triangles, np.zeros(2, int), texel_size=texel)
        self.corners = np.array([[-0.25, 0.5, -0.25], [0.25, 0.5, -0.25], [0.25, 0.5, 0.25], [-0.25, 0.5, 0.25]])
        self.light = rect_source(self.corners, radiance)
        pts = texel_points(self.atlas, self.triangles)[:, 0, :3]
        covered = self.atlas.covered.ravel()
        exact = np.zeros(len(pts))
        exact[covered] = [polygon_irradiance(self.corners, p, [0, 1, 0], radiance) for p in pts[covered]]
        self.exact = np.repeat(exact.reshape(self.atlas.covered.shape)[..., None], 3, axis=2)

    def bake(self, bake_device, target_error: float, seed: int):
        device, commands = bake_device
        n = len(self.triangles)
        return bake(device, commands, self.triangles, np.zeros((n, 3)), np.zeros((n, 3)), self.atlas, directions=2,
                    bounces=0, resolution=64, area_lights=(self.light,), target_error=target_error, seed=seed)

    def true_error(self, result) -> float:
        return relative_rms_difference(result.irradiance, self.exact, self.atlas.covered)


class BoxWithDisk:
    """A closed 1 m box of albedo 0.5, a 0.15 m disk light 2 cm under the ceiling, and a
    0.3 m block on the floor that casts a soft shadow."""

    def __init__(self, bounces: int = 0, texel: float = 0.1, radiance: float = 20.0):
        from tests.bake.test_bake_hard_cases import box

        self.triangles = np.concatenate([box([0, 0, 0], [1, 1, 1], inward=True), box([0.45, 0, 0.45], [0.75, 0.3, 0.75], inward=False)])
        self.atlas = build_atlas(self.triangles, np.arange(len(self.triangles)) // 2, texel_size=texel)
        self.light = disk_source([0.5, 0.98, 0.5], 0.15, radiance)
        self.bounces, self.reference = bounces, None
        # Texels on the room's edges (within a texel of two of its faces) are left out of
        # the true error: the leak fix (rbvk.bake.texel_validity) places their sample
        # points by the seed's bundles (up to 1/8 texel apart), an error of its own that
        # the light sampling's estimate does not claim to measure (two converged bakes
        # differ by 0.0025 there, by 0.0008 elsewhere as their estimates predict).
        p = texel_points(self.atlas, self.triangles)[:, 0, :3].reshape(self.atlas.covered.shape + (3,))
        near = (np.minimum(p, 1 - p) < texel).sum(axis=-1)
        self.interior = self.atlas.covered & (near < 2)

    def bake(self, bake_device, target_error: float, seed: int, directions: int = 256):
        device, commands = bake_device
        n = len(self.triangles)
        return bake(device, commands, self.triangles, np.full((n, 3), 0.5), np.zeros((n, 3)), self.atlas,
                    directions=directions, bounces=self.bounces, resolution=96, area_lights=(self.light,),
                    target_error=target_error, seed=seed)

    def converge(self, bake_device, directions: int = 8192, seed: int = 1000):
        self.reference = self.bake(bake_device, 0.0, seed, directions)
        return self.reference

    def true_error(self, result) -> float:
        return relative_rms_difference(result.irradiance, self.reference.irradiance, self.interior)


def relative_rms_difference(got: np.ndarray, want: np.ndarray, covered: np.ndarray) -> float:
    d, w = (got - want)[covered], want[covered]
    return float(np.sqrt(np.mean(d ** 2) / np.mean(w ** 2)))
