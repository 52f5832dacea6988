"""Stratified sample points on UsdLux lights, for explicit light sampling.

`area_light_source(light)` returns an `AreaSource` whose `draw(uv)` maps points of the
unit square (the solver's randomised Halton sequence) to points on the light's emitting
surface in world space (the light's transform applied to its local shape, as
usd_io.light_field does) with their emitting normals and, where the draw is not
area-uniform or the radiance varies over the light, a per-sample factor (see
`AreaSource`); its `power` is L A. Rect and disk lights emit from their -Z side
(`Light.axis`), spheres outward, cylinders outward from their side only (the schema:
"does not emit light from the flat end-caps"). The light's ShapingAPI (cone, focus and
IES profile, with the light's frame) goes with the source and is evaluated per
receiver on the GPU.

Point-like lights are the limits of their shapes: a `treatAsPoint` sphere and a
`treatAsLine` cylinder draw their surface samples (normals and weights) as usual but
place them at the centre / on the axis, so each sample emits L dA max(0, n.w) towards
w, whose expectation is the spec's radiance times the projected area (the point's
intensity, `Light.point_intensity`; the line's 2 r L sin(theta) per unit length). A
round point light needs no samples at all: its intensity pi R^2 L is the same every
way, so it is one sample that emits all ways.

A textured RectLight (`inputs:texture:file`) importance-samples its texels in
proportion to their mean RGB (nearest-texel lookup, the image oriented by
`usd_io.lights.rect_texture_pixel`); each sample's factor is its texel's RGB over that
pdf relative to the uniform one, so the estimate stays unbiased.
"""
from __future__ import annotations

import numpy as np

from .solver import AreaSource


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def rect_area(light) -> tuple[object, float]:
    from ..usd_io.light_field import rect_corners

    c = rect_corners(light)

    def draw(uv):
        pts = c[0] + uv[:, :1] * (c[1] - c[0]) + uv[:, 1:] * (c[3] - c[0])
        return pts, np.broadcast_to(light.axis, pts.shape).copy()

    return draw, float(np.linalg.norm(np.cross(c[1] - c[0], c[3] - c[0])))


def _inverse_cdf(cdf_lo: np.ndarray, cdf_hi: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bin of each u in the cumulative table (bins of zero mass never chosen) and the
    position of u within its bin, in [0, 1): monotone, so stratified u stay stratified."""
    k = np.minimum(np.searchsorted(cdf_hi, u, side="right"), len(cdf_hi) - 1)
    width = cdf_hi[k] - cdf_lo[k]
    frac = np.divide(u - cdf_lo[k], width, out=np.full(len(u), 0.5), where=width > 0)
    return k, np.clip(frac, 0.0, np.nextafter(1.0, 0.0))


def textured_rect_area(light) -> tuple[object, float] | None:
    """Texel importance sampling of a textured RectLight; None when the texture is black."""
    from ..usd_io.light_field import load_light_texture
    from ..usd_io.lights import rect_texture_pixel

    img = load_light_texture(light.texture_file)  # (H, W, 3), row 0 = top
    rows, cols = img.shape[:2]
    mass = np.abs(img).mean(axis=2)
    total = float(mass.sum())
    if total <= 0:
        return None
    row_mass = mass.sum(axis=1)
    row_hi = np.cumsum(row_mass) / total
    row_lo = row_hi - row_mass / total
    safe = np.where(row_mass > 0, row_mass, 1.0)[:, None]
    col_hi = np.cumsum(mass, axis=1) / safe
    col_lo = col_hi - mass / safe
    # rect_texture_pixel is affine in the local (x, y): invert it for image positions
    w, h = light.width, light.height
    origin = np.array(rect_texture_pixel(0.0, 0.0, w, h), float)
    jac = np.stack([np.array(rect_texture_pixel(1.0, 0.0, w, h)) - origin,
                    np.array(rect_texture_pixel(0.0, 1.0, w, h)) - origin], axis=1)  # d(col, row) / d(x, y)
    to_local = np.linalg.inv(jac)
    m, t = light.linear, light.position

    def draw(uv):
        r, fr = _inverse_cdf(row_lo, row_hi, uv[:, 1])
        c = np.empty(len(uv), dtype=np.int64)
        fc = np.empty(len(uv))
        for row in np.unique(r):
            sel = r == row
            c[sel], fc[sel] = _inverse_cdf(col_lo[row], col_hi[row], uv[sel, 0])
        image = np.stack([(c + fc) / cols, (r + fr) / rows], axis=1)  # (column, row) fractions
        xy = (image - origin) @ to_local.T
        pts = xy[:, :1] * m[0] + xy[:, 1:] * m[1] + t
        pdf_ratio = mass[r, c] / total * (rows * cols)  # texel pdf over the uniform one
        return pts, np.broadcast_to(light.axis, pts.shape).copy(), img[r, c] / pdf_ratio[:, None]

    return draw, float(np.linalg.norm(np.cross(w * m[0], h * m[1])))


def disk_area(light) -> tuple[object, float]:
    def draw(uv):
        r, phi = light.radius * np.sqrt(uv[:, 0]), 2 * np.pi * uv[:, 1]  # area-uniform
        local = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)], axis=1)
        pts = local @ light.linear + light.position
        return pts, np.broadcast_to(light.axis, pts.shape).copy()

    # the transformed disk's area: pi r^2 times the scale of its xy-plane
    scale = float(np.linalg.norm(np.cross(light.linear[0], light.linear[1])))
    return draw, np.pi * light.radius ** 2 * scale


def sphere_area(light, at_centre: bool = False) -> tuple[object, float]:
    """Uniform on the unit sphere, mapped by the light's radius and transform; the factor
    is the exact area Jacobian (Nanson: |det A| |u A^-T|), 1 for a round sphere, so a
    scaled (ellipsoidal) sphere is exact too. `at_centre`: the point limit."""
    a = light.radius * light.linear
    inv_t = np.linalg.inv(a).T
    scale = 4 * np.pi * abs(np.linalg.det(a)) / light.world_area

    def draw(uv):
        z, phi = 1 - 2 * uv[:, 0], 2 * np.pi * uv[:, 1]  # area-uniform on the unit sphere
        s = np.sqrt(np.maximum(0, 1 - z * z))
        unit = np.stack([s * np.cos(phi), s * np.sin(phi), z], axis=1)
        covector = unit @ inv_t
        pts = np.broadcast_to(light.position, unit.shape).copy() if at_centre else unit @ a + light.position
        return pts, _unit(covector), scale * np.linalg.norm(covector, axis=1)

    return draw, light.world_area


def cylinder_area(light, on_axis: bool = False) -> tuple[object, float]:
    """The side of the cylinder (radius r, length l along local X), uniform in (x, phi)
    with the exact area Jacobian as the factor (1 for a round cylinder). `on_axis`: the
    line limit."""
    m, r, length = light.linear, light.radius, light.length
    inv_t = np.linalg.inv(m).T
    scale = 2 * np.pi * length / light.world_area

    def draw(uv):
        x, phi = length * (uv[:, 0] - 0.5), 2 * np.pi * uv[:, 1]
        cs, sn, zero = np.cos(phi), np.sin(phi), np.zeros(len(uv))
        d_phi = np.stack([zero, -r * sn, r * cs], axis=1) @ m  # world tangent per radian
        jacobian = np.linalg.norm(np.cross(np.broadcast_to(m[0], d_phi.shape), d_phi), axis=1)
        normals = _unit(np.stack([zero, cs, sn], axis=1) @ inv_t)
        local = np.stack([x, zero if on_axis else r * cs, zero if on_axis else r * sn], axis=1)
        return local @ m + light.position, normals, scale * jacobian

    return draw, light.world_area


def _round_point(light) -> tuple[object, float]:
    """A point light of a round sphere: one sample at the centre emitting all ways, its
    'area' the projected area pi R^2 (the spec's I = pi R^2 L)."""
    from ..usd_io.light_field import is_similarity

    assert is_similarity(light.linear)
    radius = light.radius * float(np.linalg.norm(light.linear[0]))

    def draw(uv):
        return np.broadcast_to(light.position, (len(uv), 3)).copy(), np.zeros((len(uv), 3))

    return draw, np.pi * radius ** 2


def area_light_source(light) -> AreaSource | None:
    """The sampler of a Rect, Disk, Sphere or Cylinder light (None for other kinds, and
    for a textured rect whose texture is black: it emits nothing)."""
    from ..usd_io.light_field import is_similarity

    batch = None
    if light.kind == "rect":
        drawn = textured_rect_area(light) if light.texture_file else rect_area(light)
        if drawn is None:
            return None
        draw, area = drawn
    elif light.kind == "disk":
        draw, area = disk_area(light)
    elif light.kind == "sphere" and light.treat_as_point and is_similarity(light.linear):
        (draw, area), batch = _round_point(light), 1
    elif light.kind == "sphere":
        draw, area = sphere_area(light, at_centre=light.treat_as_point)
    elif light.kind == "cylinder":
        draw, area = cylinder_area(light, on_axis=light.treat_as_line)
    else:
        return None
    return AreaSource(draw, np.asarray(light.radiance * light.diffuse, float) * area, light.path,
                      light.shaping, light.axis, batch, light.frame)
