"""Independent numerical references for the irradiance a UsdLux light gives a point.

``irradiance(light, point, normal)`` integrates the light's emitted radiance
(:attr:`Light.radiance` × ShapingAPI factor × light texture) numerically, with
**visibility ignored** (nothing occludes), at a world point (metres) for a unit normal,
and returns RGB irradiance in W·m⁻² (the radiance units of ``lights``, integrated over
solid angle). It is the oracle a bake is checked against; it does not include the
light's ``diffuse`` multiplier (a diffuse bake multiplies by ``light.diffuse``).

* Rect, Disk, Sphere, Cylinder: quadrature over the emitting surface,
  ``E = ∫ L(x, ω) max(0, cos θ_light) max(0, cos θ_receiver) / d² dA``: Gauss–Legendre
  products with a ``tan`` change of variable around the receiver's foot point (so the
  1/d² peak is resolved), the periodic trapezoid rule in angles, and only the part of a
  round sphere / cylinder that faces the point. Textured rect lights: a midpoint rule with
  several samples per texel (nearest-texel lookup, as hdEmbree samples light textures).
  ``treat_as_point`` spheres and ``treat_as_line`` cylinders use their point / line
  limits (``Light.point_intensity``; a line of intensity ``L·2h·sinθ`` per unit length).
* Distant: the cosine-weighted integral of ``L`` over the cone of half-angle ``angle/2``
  (quadrature split at the receiver's horizon); ``angle`` 0: ``L·max(0, n·s)``.
* Dome: constant colour over the whole sphere of directions (→ ``π L`` for any normal);
  lat-long texture: per texel, exact solid angle ``Δφ (cos θ0 − cos θ1)`` × the cosine.

Closed forms to check them against: :func:`polygon_irradiance` (Lambert's formula
``E = L/2 Σ Θ_i n·γ_i`` after clipping the polygon to the receiver's upper half space,
exact for any point and normal), :func:`rect_irradiance_exact`, :func:`disk_irradiance_on_axis`
(``π L r²/(r² + h²)``), :func:`cap_irradiance` (cosine-weighted integral over a cone of
directions clipped at the horizon; ``π sin²σ cos α`` when fully visible),
:func:`sphere_irradiance_exact` (a uniform sphere fills a cone of half-angle asin(R/d):
``π L (R/d)² cos α`` while above the horizon), :func:`distant_irradiance_exact` and
:func:`dome_irradiance_uniform` (``π L``).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

from .lights import Light, dome_direction_to_pixel, rect_texture_pixel

__all__ = ["irradiance", "polygon_irradiance", "rect_irradiance_exact", "rect_corners",
           "disk_irradiance_on_axis", "cap_irradiance", "sphere_irradiance_exact",
           "distant_irradiance_exact", "dome_irradiance_uniform", "load_light_texture"]

#: Default number of Gauss–Legendre nodes per dimension.
N_DEFAULT = 96
#: Textured lights are sampled with at least this many midpoints per side.
MIN_TEXTURE_SAMPLES = 512
_CHUNK = 1 << 18


# --------------------------------------------------------------------------- entry point
def irradiance(light: Light, point, normal, *, n: int = N_DEFAULT) -> np.ndarray:
    """RGB irradiance (W·m⁻²) from ``light`` at the world ``point`` (metres) on a surface
    with unit ``normal``, visibility ignored. ``n``: quadrature nodes per dimension."""
    p = np.asarray(point, dtype=np.float64).reshape(3)
    nrm = np.asarray(normal, dtype=np.float64).reshape(3)
    nrm = nrm / np.linalg.norm(nrm)
    kind = light.kind
    if kind == "rect":
        return _rect(light, p, nrm, n)
    if kind == "disk":
        return _disk(light, p, nrm, n)
    if kind == "sphere":
        return _sphere_point(light, p, nrm) if light.treat_as_point else _sphere(light, p, nrm, n)
    if kind == "cylinder":
        return _line(light, p, nrm, n) if light.treat_as_line else _cylinder(light, p, nrm, n)
    if kind == "distant":
        return _distant(light, nrm, n)
    if kind == "dome":
        return _dome(light, nrm, n)
    raise ValueError(f"unknown light kind {kind!r}")


# --------------------------------------------------------------------------- helpers
def _gl(a, b, n: int):
    """Gauss–Legendre nodes and weights on [a, b] (a, b arrays broadcast: (..., n))."""
    x, w = np.polynomial.legendre.leggauss(n)
    a = np.asarray(a, dtype=np.float64)[..., None]
    b = np.asarray(b, dtype=np.float64)[..., None]
    half = 0.5 * (b - a)
    return a + half * (x + 1.0), half * w


def _trap(n: int):
    """Periodic trapezoid nodes and weights on [0, 2π)."""
    return (np.arange(n) + 0.5) * (2.0 * math.pi / n), np.full(n, 2.0 * math.pi / n)


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _frame(z):
    """Two unit vectors completing the unit vector z to an orthonormal frame."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = _unit(np.cross(helper, z))
    return x, np.cross(z, x)


def _surface_sum(light: Light, pts, nrms, weights, point, normal, tex=None) -> np.ndarray:
    """Σ L·shaping·tex·max(0,cosθ_l)·max(0,cosθ_r)/d²·w over surface samples."""
    total = np.zeros(3)
    pts, nrms, weights = pts.reshape(-1, 3), nrms.reshape(-1, 3), weights.reshape(-1)
    if tex is not None:
        tex = tex.reshape(-1, 3)
    for s in range(0, len(weights), _CHUNK):
        sl = slice(s, s + _CHUNK)
        d = point - pts[sl]
        r2 = np.einsum("ij,ij->i", d, d)
        r = np.sqrt(r2)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = d / r[:, None]
            g = (np.maximum(np.einsum("ij,ij->i", nrms[sl], w), 0.0)
                 * np.maximum(-(w @ normal), 0.0) / r2 * weights[sl])
        g = np.where(r2 > 0, g, 0.0)
        rgb = g[:, None] * light.radiance
        if light.shaping is not None:
            rgb = rgb * light.shaping_factor(np.where(r2[:, None] > 0, w, 0.0))
        if tex is not None:
            rgb = rgb * tex[sl]
        total += rgb.sum(axis=0)
    return total


def _plane_foot(light: Light, point):
    """Local (x, y) of the point of the light's z=0 plane nearest to ``point``, the world
    distance to it, and the local lengths that correspond to it along x and y."""
    m = light.linear
    t = light.position
    a = m[:2]  # rows: world images of local x, y
    fx, fy = np.linalg.lstsq(a.T, point - t, rcond=None)[0]
    h = float(np.linalg.norm(point - (t + fx * a[0] + fy * a[1])))
    size = max(light.width, light.height, light.radius, 1e-12)
    h = max(h, 1e-6 * size * float(np.linalg.norm(a[0])))
    return fx, fy, h / float(np.linalg.norm(a[0])), h / float(np.linalg.norm(a[1]))


def _tan_nodes(lo, hi, foot, scale, n):
    """Nodes and weights for ∫_lo^hi f(x) dx through x = foot + scale·tan ψ."""
    psi, w = _gl(math.atan((lo - foot) / scale), math.atan((hi - foot) / scale), n)
    return foot + scale * np.tan(psi), w * scale / np.cos(psi) ** 2


def _emit_normal_plane(light: Light):
    m = light.linear
    c = np.cross(m[0], m[1])
    return -np.sign(np.linalg.det(m)) * c / np.linalg.norm(c)


# --------------------------------------------------------------------------- shapes
def _rect(light: Light, p, nrm, n):
    m, t = light.linear, light.position
    w, h = light.width, light.height
    da = float(np.linalg.norm(np.cross(m[0], m[1])))
    en = _emit_normal_plane(light)
    if light.texture_file:
        img = load_light_texture(light.texture_file)
        th, tw = img.shape[:2]
        kx = max(1, math.ceil(MIN_TEXTURE_SAMPLES / tw))
        ky = max(1, math.ceil(MIN_TEXTURE_SAMPLES / th))
        nx, ny = tw * kx, th * ky
        total = np.zeros(3)
        xs = ((np.arange(nx) + 0.5) / nx - 0.5) * w
        cell = (w / nx) * (h / ny) * da
        rows_per_chunk = max(1, _CHUNK // nx)
        for r0 in range(0, ny, rows_per_chunk):
            ys = ((np.arange(r0, min(ny, r0 + rows_per_chunk)) + 0.5) / ny - 0.5) * h
            X, Y = np.meshgrid(xs, ys, indexing="xy")
            col, row = rect_texture_pixel(X, Y, w, h)
            tex = img[np.clip((row * th).astype(int), 0, th - 1), np.clip((col * tw).astype(int), 0, tw - 1)]
            pts = X[..., None] * m[0] + Y[..., None] * m[1] + t
            total += _surface_sum(light, pts, np.broadcast_to(en, pts.shape), np.full(X.shape, cell), p, nrm, tex)
        return total
    fx, fy, sx, sy = _plane_foot(light, p)
    x, wx = _tan_nodes(-w / 2, w / 2, fx, sx, n)
    y, wy = _tan_nodes(-h / 2, h / 2, fy, sy, n)
    X, Y = np.meshgrid(x, y, indexing="ij")
    W = np.outer(wx, wy) * da
    pts = X[..., None] * m[0] + Y[..., None] * m[1] + t
    return _surface_sum(light, pts, np.broadcast_to(en, pts.shape), W, p, nrm)


def _disk(light: Light, p, nrm, n):
    m, t, r = light.linear, light.position, light.radius
    da = float(np.linalg.norm(np.cross(m[0], m[1])))
    rho, wr = _gl(0.0, r, 2 * n)
    phi, wp = _trap(4 * n)
    R, P = np.meshgrid(rho, phi, indexing="ij")
    W = np.outer(wr * rho, wp) * da
    pts = (R * np.cos(P))[..., None] * m[0] + (R * np.sin(P))[..., None] * m[1] + t
    en = _emit_normal_plane(light)
    return _surface_sum(light, pts, np.broadcast_to(en, pts.shape), W, p, nrm)


def _is_similarity(m, rtol=1e-9) -> bool:
    g = m @ m.T
    s2 = np.trace(g) / 3.0
    return bool(np.allclose(g, s2 * np.eye(3), rtol=0, atol=rtol * s2))


def _sphere(light: Light, p, nrm, n):
    m, c = light.linear, light.position
    if _is_similarity(m):
        R = light.radius * float(np.linalg.norm(m[0]))
        v = p - c
        d = float(np.linalg.norm(v))
        if d <= R:
            return np.zeros(3)  # inside: the surface emits outward only
        u0 = v / d
        e1, e2 = _frame(u0)
        th, wt = _gl(0.0, math.acos(R / d), n)  # the cap that faces the point
        ph, wp = _trap(4 * n)
        T, F = np.meshgrid(th, ph, indexing="ij")
        u = (np.sin(T) * np.cos(F))[..., None] * e1 + (np.sin(T) * np.sin(F))[..., None] * e2 + np.cos(T)[..., None] * u0
        W = np.outer(wt * np.sin(th), wp) * R * R
        return _surface_sum(light, c + R * u, u, W, p, nrm)
    # A scaled (ellipsoidal) sphere: the whole surface, in its own (θ, φ).
    r = light.radius
    th, wt = _gl(0.0, math.pi, 2 * n)
    ph, wp = _trap(4 * n)
    T, F = np.meshgrid(th, ph, indexing="ij")
    st, ct, sf, cf = np.sin(T), np.cos(T), np.sin(F), np.cos(F)
    u = np.stack([st * cf, st * sf, ct], axis=-1)
    ut = np.stack([ct * cf, ct * sf, -st], axis=-1)
    uf = np.stack([-st * sf, st * cf, np.zeros_like(st)], axis=-1)
    dA = r * r * np.linalg.norm(np.cross(ut @ m, uf @ m), axis=-1)
    normals = _unit(u @ np.linalg.inv(m).T)
    W = np.outer(wt, wp) * dA
    return _surface_sum(light, c + r * (u @ m), normals, W, p, nrm)


def _is_round_cylinder(m) -> bool:
    x, y, z = m
    ny, nz = np.linalg.norm(y), np.linalg.norm(z)
    tol = 1e-9 * max(ny, nz) ** 2
    return bool(abs(ny - nz) <= 1e-9 * ny and abs(y @ z) <= tol and abs(x @ y) <= 1e-9 * np.linalg.norm(x) * ny
                and abs(x @ z) <= 1e-9 * np.linalg.norm(x) * nz)


def _cylinder(light: Light, p, nrm, n):
    m, c = light.linear, light.position
    if _is_round_cylinder(m):
        a = m[0] / np.linalg.norm(m[0])
        H = 0.5 * light.length * float(np.linalg.norm(m[0]))
        R = light.radius * float(np.linalg.norm(m[1]))
        v = p - c
        zp = float(v @ a)
        rv = v - zp * a
        rho = float(np.linalg.norm(rv))
        if rho <= R:
            return np.zeros(3)
        rh = rv / rho
        bh = np.cross(a, rh)
        half = math.acos(R / rho)  # the part of the side that faces the point
        ph, wp = _gl(-half, half, n)
        z, wz = _tan_nodes(-H, H, zp, max(rho - R, 1e-9 * R), 2 * n)
        Z, F = np.meshgrid(z, ph, indexing="ij")
        normals = np.cos(F)[..., None] * rh + np.sin(F)[..., None] * bh
        pts = c + Z[..., None] * a + R * normals
        W = np.outer(wz, wp) * R
        return _surface_sum(light, pts, normals, W, p, nrm)
    r, L = light.radius, light.length
    x, wx = _gl(-L / 2, L / 2, 2 * n)
    ph, wp = _trap(4 * n)
    X, F = np.meshgrid(x, ph, indexing="ij")
    local = np.stack([X, r * np.cos(F), r * np.sin(F)], axis=-1)
    d_phi = np.stack([np.zeros_like(F), -r * np.sin(F), r * np.cos(F)], axis=-1) @ m
    dA = np.linalg.norm(np.cross(np.broadcast_to(m[0], d_phi.shape), d_phi), axis=-1)
    normals = _unit(np.stack([np.zeros_like(F), np.cos(F), np.sin(F)], axis=-1) @ np.linalg.inv(m).T)
    return _surface_sum(light, local @ m + c, normals, np.outer(wx, wp) * dA, p, nrm)


def _sphere_point(light: Light, p, nrm):
    v = p - light.position
    d2 = float(v @ v)
    w = v / math.sqrt(d2)
    return light.point_intensity(w) * max(0.0, -float(w @ nrm)) / d2


def _line(light: Light, p, nrm, n):
    m, c = light.linear, light.position
    a = m[0] / np.linalg.norm(m[0])
    H = 0.5 * light.length * float(np.linalg.norm(m[0]))
    ay, az = light.radius * m[1], light.radius * m[2]
    v = p - c
    zp = float(v @ a)
    rho = float(np.linalg.norm(v - zp * a))
    z, wz = _tan_nodes(-H, H, zp, max(rho, 1e-9), 4 * n)
    d = v - z[:, None] * a
    r2 = np.einsum("ij,ij->i", d, d)
    w = d / np.sqrt(r2)[:, None]
    cross = np.cross(a, w)
    sin_t = np.linalg.norm(cross, axis=1)
    e = cross / np.maximum(sin_t, 1e-300)[:, None]
    half_width = np.sqrt((e @ ay) ** 2 + (e @ az) ** 2)
    g = 2.0 * half_width * sin_t * np.maximum(-(w @ nrm), 0.0) / r2 * wz
    rgb = g[:, None] * light.radiance
    if light.shaping is not None:
        rgb = rgb * light.shaping_factor(w)
    return rgb.sum(axis=0)


# --------------------------------------------------------------------------- directions
def _cap_quadrature(f, s, half_angle, normal, n):
    """∫ f(ω) max(0, n·ω) dω over the cone of directions within ``half_angle`` of the unit
    ``s``, split at the receiver's horizon so every piece is smooth. ``f`` maps (K,3)
    directions to (K,3) RGB."""
    cos_a = float(np.clip(normal @ s, -1.0, 1.0))
    alpha = math.acos(cos_a)
    perp = normal - cos_a * s
    if np.linalg.norm(perp) > 1e-12:
        e1 = perp / np.linalg.norm(perp)
        e2 = np.cross(s, e1)
    else:
        e1, e2 = _frame(s)
    breaks = sorted({0.0, half_angle, *[b for b in (abs(math.pi / 2 - alpha), math.pi - abs(math.pi / 2 - alpha))
                                         if 0.0 < b < half_angle]})
    total = np.zeros(3)
    sin_a = math.sin(alpha)
    for lo, hi in zip(breaks[:-1], breaks[1:]):
        th, wt = _gl(lo, hi, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            # n·ω = cosθ cosα + sinθ sinα cosφ > 0  <=>  |φ| < φ0(θ)
            arg = np.where(sin_a * np.sin(th) > 1e-15, -np.cos(th) * cos_a / (sin_a * np.sin(th)),
                           np.where(np.cos(th) * cos_a > 0, -2.0, 2.0))
        phi0 = np.arccos(np.clip(arg, -1.0, 1.0))
        ph, wp = _gl(-phi0, phi0, 2 * n)  # (n, 2n)
        T = np.broadcast_to(th[:, None], ph.shape)
        omega = (np.cos(T)[..., None] * s + (np.sin(T) * np.cos(ph))[..., None] * e1
                 + (np.sin(T) * np.sin(ph))[..., None] * e2)
        cos_r = np.maximum(omega @ normal, 0.0)
        W = (wt * np.sin(th))[:, None] * wp * cos_r
        total += (f(omega.reshape(-1, 3)) * W.reshape(-1, 1)).sum(axis=0)
    return total


def _distant(light: Light, nrm, n):
    s = -light.axis  # towards the light
    half = min(max(math.radians(light.angle) / 2.0, 0.0), math.pi)
    if half == 0.0:
        return light.radiance * max(0.0, float(nrm @ s))
    return _cap_quadrature(lambda w: np.broadcast_to(light.radiance, w.shape), s, half, nrm, n)


def _dome(light: Light, nrm, n):
    m = light.linear
    if not light.texture_file:
        pole = _unit(m[2] if light.dome_pole == "Z" else m[1])
        return _cap_quadrature(lambda w: np.broadcast_to(light.radiance, w.shape), pole, math.pi, nrm, n)
    img = load_light_texture(light.texture_file)
    th_, tw = img.shape[:2]
    k = max(1, math.ceil(MIN_TEXTURE_SAMPLES / th_))
    rows, cols = th_ * k, tw * k
    total = np.zeros(3)
    to_world = _dome_texture_to_world(light)
    phi_c = (np.arange(cols) + 0.5) / cols  # u
    for r0 in range(0, rows, max(1, _CHUNK // cols)):
        r = np.arange(r0, min(rows, r0 + max(1, _CHUNK // cols)))
        t0, t1 = r / rows * math.pi, (r + 1) / rows * math.pi
        tc = 0.5 * (t0 + t1)
        solid = (np.cos(t0) - np.cos(t1))[:, None] * (2.0 * math.pi / cols)
        U, TC = np.meshgrid(phi_c, tc, indexing="xy")
        ang = 2.0 * math.pi * (0.5 - U)  # atan2(x, z)
        d_tex = np.stack([np.sin(TC) * np.sin(ang), np.cos(TC), np.sin(TC) * np.cos(ang)], axis=-1)
        d_world = _unit(d_tex @ to_world)
        cos_r = np.maximum(d_world @ nrm, 0.0)
        u, v = dome_direction_to_pixel(d_tex)
        tex = img[np.clip((v * th_).astype(int), 0, th_ - 1), np.clip((u * tw).astype(int), 0, tw - 1)]
        total += (tex * (cos_r * solid)[..., None]).reshape(-1, 3).sum(axis=0)
    return total * light.radiance


def _dome_texture_to_world(light: Light) -> np.ndarray:
    """(3, 3) row-vector map from the lat-long texture frame (+Y pole) to world."""
    m = light.linear
    if light.dome_pole == "Z":  # DomeLight_1 poleAxis Z: texture +Y -> local +Z, +Z -> local -Y
        rot = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
        return rot @ m
    return m


#: Public name of the texture-frame map, for the bake's dome lookup.
dome_texture_to_world = _dome_texture_to_world
#: Public name of the uniform-scale test, for the bake's point lights.
is_similarity = _is_similarity


@lru_cache(maxsize=8)
def load_light_texture(path: str) -> np.ndarray:
    """(H, W, 3) float64 linear RGB of a light texture, row 0 = top. 8-bit images tagged
    sRGB by OpenImageIO are linearised; one channel is replicated to three."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(path)
    if not buf.read(0, 0, True, oiio.TypeDesc("float")):
        raise OSError(f"{path}: {buf.geterror()}")
    cs = buf.spec().get_string_attribute("oiio:ColorSpace")
    if cs and cs.lower() in ("srgb", "srgb_rec709_scene", "srgb_texture"):
        buf = oiio.ImageBufAlgo.colorconvert(buf, cs, "lin_rec709_scene")
    px = np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float64)
    if px.ndim == 2:
        px = px[..., None]
    if px.shape[2] == 1 or px.shape[2] == 2:
        px = np.repeat(px[..., :1], 3, axis=2)
    return np.ascontiguousarray(px[..., :3])


# --------------------------------------------------------------------------- closed forms
def polygon_irradiance(vertices, point, normal, radiance=1.0):
    """Lambert's formula for a uniformly emitting polygon: ``E = L/2 Σ Θ_i (n·γ̂_i)`` with
    Θ_i the angle the edge (v_i, v_i+1) subtends at ``point`` and γ̂_i the unit normal of
    the plane through the point and the edge. The polygon is first clipped to the
    receiver's upper half space (Sutherland–Hodgman), so the result is exact for any
    point and normal. Emission is two-sided here: pass only front-facing polygons."""
    p = np.asarray(point, dtype=np.float64)
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    poly = [np.asarray(v, dtype=np.float64) - p for v in vertices]
    clipped = []
    for i, a in enumerate(poly):
        b = poly[(i + 1) % len(poly)]
        da, db = float(a @ nrm), float(b @ nrm)
        if da >= 0:
            clipped.append(a)
        if (da >= 0) != (db >= 0):
            clipped.append(a + (b - a) * (da / (da - db)))
    if len(clipped) < 3:
        return np.asarray(radiance, dtype=np.float64) * 0.0
    total = 0.0
    for i, a in enumerate(clipped):
        b = clipped[(i + 1) % len(clipped)]
        cr = np.cross(a, b)
        ncr = float(np.linalg.norm(cr))
        if ncr < 1e-300:
            continue
        theta = math.atan2(ncr, float(a @ b))
        total += theta * float(cr @ nrm) / ncr
    return np.asarray(radiance, dtype=np.float64) * (0.5 * abs(total))


def rect_corners(light: Light) -> np.ndarray:
    """World corners (4, 3) of a RectLight, counter-clockwise in its local XY plane."""
    w, h = light.width / 2, light.height / 2
    local = np.array([[-w, -h, 0], [w, -h, 0], [w, h, 0], [-w, h, 0]])
    return local @ light.linear + light.position


def rect_irradiance_exact(light: Light, point, normal) -> np.ndarray:
    """Exact irradiance from an untextured, unshaped RectLight (one-sided, -Z)."""
    if light.kind != "rect" or light.texture_file or light.shaping is not None:
        raise ValueError("rect_irradiance_exact needs an untextured RectLight without shaping")
    p = np.asarray(point, dtype=np.float64)
    if float((p - light.position) @ _emit_normal_plane(light)) <= 0:
        return np.zeros(3)
    return polygon_irradiance(rect_corners(light), p, normal, light.radiance)


def disk_irradiance_on_axis(radiance, radius: float, height: float):
    """``π L r² / (r² + h²)``: a point on a disk's axis, at ``height`` in front of it,
    facing it."""
    return np.asarray(radiance, dtype=np.float64) * (math.pi * radius ** 2 / (radius ** 2 + height ** 2))


def cap_irradiance(cos_alpha: float, half_angle: float) -> float:
    """``∫ max(0, n·ω) dω`` over the cone of half-angle σ around a direction at angle α
    from the normal n (radiance 1): ``π sin²σ cos α`` when the cone is entirely above the
    horizon, else the horizon-clipped form (Snyder 1996; Lagarde & de Rousiers 2014,
    "illuminanceSphereOrDisk"); for σ > π/2 the complement is subtracted from π."""
    sigma = float(half_angle)
    if sigma <= 0:
        return 0.0
    if sigma > math.pi / 2:
        return math.pi - cap_irradiance(-cos_alpha, math.pi - sigma) if sigma < math.pi else math.pi
    c = float(np.clip(cos_alpha, -1.0, 1.0))
    s2 = math.sin(sigma) ** 2
    if c * c >= s2:
        return math.pi * s2 * max(c, 0.0)
    sin_t = math.sqrt(max(0.0, 1.0 - c * c))
    x = math.sqrt(max(0.0, 1.0 / s2 - 1.0))
    y = -x * c / sin_t
    sy = sin_t * math.sqrt(max(0.0, 1.0 - y * y))
    if x == 0.0:  # σ = π/2: the hemisphere around the direction
        return math.pi * (1.0 + c) / 2.0
    value = (c * math.acos(y) - x * sy) * s2 + math.atan(sy / x)
    return max(value, 0.0)


def sphere_irradiance_exact(light: Light, point, normal) -> np.ndarray:
    """Exact irradiance from a round, unshaped SphereLight (any normal): the sphere fills
    the cone of half-angle asin(R/d) around the direction to its centre with radiance L,
    so ``E = L · cap_irradiance(cos α, asin(R/d))`` = ``π L (R/d)² cos α`` while the
    sphere is above the horizon."""
    if light.kind != "sphere" or light.shaping is not None or not _is_similarity(light.linear):
        raise ValueError("sphere_irradiance_exact needs an unshaped, uniformly scaled SphereLight")
    v = light.position - np.asarray(point, dtype=np.float64)
    d = float(np.linalg.norm(v))
    R = light.radius * float(np.linalg.norm(light.linear[0]))
    if d <= R:
        return np.zeros(3)
    nrm = np.asarray(normal, dtype=np.float64)
    return light.radiance * cap_irradiance(float(v @ nrm) / (d * np.linalg.norm(nrm)), math.asin(R / d))


def distant_irradiance_exact(light: Light, normal) -> np.ndarray:
    """``L · cap_irradiance(n·s, angle/2)`` (``L max(0, n·s)`` for angle 0)."""
    nrm = np.asarray(normal, dtype=np.float64)
    nrm = nrm / np.linalg.norm(nrm)
    s = -light.axis
    half = min(max(math.radians(light.angle) / 2.0, 0.0), math.pi)
    if half == 0.0:
        return light.radiance * max(0.0, float(nrm @ s))
    return light.radiance * cap_irradiance(float(nrm @ s), half)


def dome_irradiance_uniform(light: Light) -> np.ndarray:
    """``π L``: an untextured dome, nothing occluding, any normal."""
    return math.pi * light.radiance
