"""Projection convention of one ray bundle (shared by the GPU code and the CPU references).

A bundle is a set of parallel rays travelling along the unit direction ``d``,
one through the centre of every pixel of an ``R x R`` image plane that is
perpendicular to ``d`` and covers the scene's bounding sphere (centre ``c``,
radius ``r``).

Convention (the GPU shaders follow exactly this):

* Basis: ``a`` is the world axis ``e_i`` with the smallest ``|d_i|`` (ties go to
  the lowest ``i``); ``u = normalize(cross(a, d))``; ``v = cross(d, u)``.
  ``(u, v, d)`` is right-handed: ``cross(u, v) == d``.
* Frame coordinates of a point ``p``: ``(s, t, depth) = (dot(p-c, u),
  dot(p-c, v), dot(p-c, d))``; all three lie in ``[-r, r]`` inside the sphere.
  Larger depth means further along the rays (further from the ray origins).
* Pixel ``(x, y)`` (``x`` along ``u``, ``y`` along ``v``) has its centre at
  ``s = -r + (x + 0.5) * 2r/R``, ``t = -r + (y + 0.5) * 2r/R``.
* Image-shaped arrays are indexed ``[y, x]`` (row-major, linear index
  ``y * R + x``), matching a Vulkan framebuffer with viewport
  ``(0, 0, R, R)`` and no y flip.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["BundleFrame", "make_frame", "bounding_sphere", "basis_for_direction"]

# Tolerance on |d| for a direction that is supposed to be unit already.
_UNIT_TOL = 1e-6
# Relative and absolute padding of the bounding sphere, so that no vertex lies
# exactly on it (a vertex on the sphere would sit exactly on the near/far
# depth limit or on the image border, where rasterization is ambiguous).
_SPHERE_REL_PAD = 1e-4
_SPHERE_ABS_PAD = 1e-9


def _readonly(a: np.ndarray) -> np.ndarray:
    """Freeze an array so a frozen dataclass really is immutable."""
    a.setflags(write=False)
    return a


def _as_vec3(value: ArrayLike, name: str) -> np.ndarray:
    vec = np.array(value, dtype=np.float64).reshape(-1)
    if vec.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {np.shape(value)}")
    if not np.all(np.isfinite(vec)):
        raise ValueError(f"{name} must be finite, got {vec}")
    return vec


def basis_for_direction(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(u, v)`` completing the unit vector ``direction`` to a right-handed basis.

    Crossing with the axis of smallest ``|d_i|`` keeps ``|cross(a, d)|`` at least
    ``sqrt(2/3)``, so ``u`` is always well conditioned. Also takes ``(N, 3)`` directions
    (a batch's parameter slots are filled in one call).
    """
    direction = np.asarray(direction, dtype=np.float64)
    axis = np.zeros_like(direction)
    # argmin picks the lowest index on ties
    np.put_along_axis(axis, np.argmin(np.abs(direction), axis=-1)[..., None], 1.0, axis=-1)
    u = np.cross(axis, direction)
    u /= np.linalg.norm(u, axis=-1, keepdims=True)
    v = np.cross(direction, u)
    return u, v


@dataclass(frozen=True, eq=False)  # eq=False: arrays have no scalar ==; identity semantics
class BundleFrame:
    """Orthographic image plane of a ray bundle; see the module docstring for the convention.

    Prefer :func:`make_frame`, which also accepts non-normalised directions.
    ``u`` and ``v`` are derived from ``direction`` and cannot be passed in.
    """

    direction: np.ndarray
    center: np.ndarray
    radius: float
    resolution: int
    u: np.ndarray = field(init=False, repr=False)
    v: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        direction = _as_vec3(self.direction, "direction")
        norm = float(np.linalg.norm(direction))
        if abs(norm - 1.0) > _UNIT_TOL:
            raise ValueError(f"direction must be a unit vector (|d| = {norm!r}); use make_frame")
        direction = direction / norm  # remove the residual so the basis is orthonormal to 1 ulp
        center = _as_vec3(self.center, "center")
        radius = float(self.radius)
        if not (np.isfinite(radius) and radius > 0.0):
            raise ValueError(f"radius must be finite and > 0, got {self.radius!r}")
        if isinstance(self.resolution, bool) or int(self.resolution) != self.resolution:
            raise ValueError(f"resolution must be an integer, got {self.resolution!r}")
        resolution = int(self.resolution)
        if resolution < 1:
            raise ValueError(f"resolution must be >= 1, got {resolution}")
        u, v = basis_for_direction(direction)
        # object.__setattr__ is the documented way to initialise a frozen dataclass.
        for name, value in (
            ("direction", _readonly(direction)),
            ("center", _readonly(center)),
            ("radius", radius),
            ("resolution", resolution),
            ("u", _readonly(u)),
            ("v", _readonly(v)),
        ):
            object.__setattr__(self, name, value)

    # -- basis -----------------------------------------------------------------

    @property
    def basis(self) -> np.ndarray:
        """(3, 3) rotation whose rows are ``u, v, d``: ``to_frame(p) == basis @ (p - c)``."""
        return np.stack([self.u, self.v, self.direction])

    @property
    def pixel_size(self) -> float:
        """Side of one (square) pixel in world units: ``2r / R``."""
        return 2.0 * self.radius / self.resolution

    # -- point transforms --------------------------------------------------------

    def to_frame(self, points: ArrayLike) -> np.ndarray:
        """World points ``(..., 3)`` -> frame coordinates ``(s, t, depth)`` ``(..., 3)``.

        The centre is subtracted before rotating, in float64, so scenes far from the
        origin keep their precision.
        """
        p = np.asarray(points, dtype=np.float64)
        return (p - self.center) @ self.basis.T

    def from_frame(self, coords: ArrayLike) -> np.ndarray:
        """Frame coordinates ``(..., 3)`` -> world points; inverse of :meth:`to_frame`."""
        q = np.asarray(coords, dtype=np.float64)
        return q @ self.basis + self.center

    def depth(self, points: ArrayLike) -> np.ndarray:
        """Depth ``dot(p - c, d)`` of world points ``(..., 3)``."""
        return (np.asarray(points, dtype=np.float64) - self.center) @ self.direction

    # -- pixels -------------------------------------------------------------------

    def pixel_centers_1d(self) -> np.ndarray:
        """(R,) plane coordinate of pixel centres along one axis (same for s and t)."""
        return -self.radius + (np.arange(self.resolution) + 0.5) * self.pixel_size

    def pixel_centers(self) -> np.ndarray:
        """(R, R, 2) plane coordinates ``(s, t)`` of every pixel centre, indexed ``[y, x]``."""
        c = self.pixel_centers_1d()
        s, t = np.meshgrid(c, c, indexing="xy")  # s varies along axis 1 (x), t along axis 0 (y)
        return np.stack([s, t], axis=-1)

    def pixel_coords(self, points: ArrayLike) -> np.ndarray:
        """World points ``(..., 3)`` -> continuous pixel coordinates ``(X, Y)`` ``(..., 2)``.

        Pixel ``(x, y)`` covers ``[x, x+1) x [y, y+1)``, so its centre is at ``(x+0.5, y+0.5)``;
        this equals Vulkan framebuffer coordinates for the viewport ``(0, 0, R, R)``.
        """
        st = self.to_frame(points)[..., :2]
        return (st + self.radius) / self.pixel_size

    def pixel_of(self, points: ArrayLike) -> np.ndarray:
        """World points ``(..., 3)`` -> integer pixel ``(x, y)`` containing them (may be off-image)."""
        return np.floor(self.pixel_coords(points)).astype(np.int64)

    def pixel_ray_origins(self, depth: float | None = None) -> np.ndarray:
        """(R, R, 3) world points on each pixel's ray at ``depth`` (default ``-r``), ``[y, x]``."""
        st = self.pixel_centers()
        z = -self.radius if depth is None else float(depth)
        coords = np.concatenate([st, np.full(st.shape[:-1] + (1,), z)], axis=-1)
        return self.from_frame(coords)

    def clip_matrix(self) -> np.ndarray:
        """(4, 4) world -> Vulkan NDC ``(s/r, t/r, (depth/r + 1)/2, 1)``, column-vector convention.

        With viewport ``(0, 0, R, R)``, depth range ``[0, 1]`` and no y flip, pixel ``(x, y)``'s
        centre is framebuffer ``(x + 0.5, y + 0.5)`` and depth 0 / 1 is the near / far end
        (``depth = -r`` / ``+r``). Vulkan's framebuffer area ``a = -1/2 sum(x_i y_i+1 - x_i+1 y_i)``
        is positive exactly when ``dot(cross(b - a, c - a), d) < 0``, so ``frontFace =
        VK_FRONT_FACE_COUNTER_CLOCKWISE`` makes ``gl_FrontFacing`` match this project's
        front-facing convention. For far-from-origin scenes prefer uploading ``p - c`` and
        using ``clip_matrix() @ translate(c)``, since float32 cannot hold ``p`` precisely.
        """
        r = self.radius
        m = np.zeros((4, 4))
        m[0, :3] = self.u / r
        m[1, :3] = self.v / r
        m[2, :3] = self.direction / (2.0 * r)
        m[:3, 3] = -m[:3, :3] @ self.center
        m[2, 3] += 0.5
        m[3, 3] = 1.0
        return m


def make_frame(direction: ArrayLike, center: ArrayLike, radius: float, resolution: int) -> BundleFrame:
    """Build a :class:`BundleFrame`, normalising any nonzero finite ``direction``."""
    d = _as_vec3(direction, "direction")
    norm = float(np.linalg.norm(d))
    if not norm > 0.0:
        raise ValueError("direction must be a nonzero vector")
    return BundleFrame(direction=d / norm, center=center, radius=radius, resolution=resolution)


def bounding_sphere(positions: ArrayLike) -> tuple[np.ndarray, float]:
    """Return ``(center, radius)`` of a sphere strictly containing every point of ``positions``.

    ``positions`` is ``(..., 3)`` (e.g. ``(N, 3)`` vertices or ``(T, 3, 3)`` triangles). The
    centre is the middle of the axis-aligned bounding box (cheap, and within sqrt(3)
    of optimal); the radius is the largest vertex distance from it, padded relatively and
    absolutely. Everything is float64: at 10 km from the origin float32 would have only
    ~1 mm resolution, coarser than small scene details.
    """
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim < 1 or p.shape[-1] != 3:
        raise ValueError(f"positions must have shape (..., 3), got {p.shape}")
    p = p.reshape(-1, 3)
    if p.shape[0] == 0:
        raise ValueError("positions is empty")
    if not np.all(np.isfinite(p)):
        raise ValueError("positions must be finite")
    lo, hi = p.min(axis=0), p.max(axis=0)
    center = 0.5 * (lo + hi)
    farthest = float(np.sqrt(np.max(np.sum((p - center) ** 2, axis=1))))
    # The absolute term covers degenerate inputs (a single point) and the rounding of
    # `p - center` when |p| is huge relative to the scene size.
    scale = float(np.max(np.abs(p)))
    radius = farthest * (1.0 + _SPHERE_REL_PAD) + _SPHERE_ABS_PAD * max(1.0, scale)
    return center, radius
