"""Stochastic transparency in the bundles (Enderton et al. 2010): fragments kept with
probability = opacity, by a hash the tests recompute in numpy, and the transmission it
gives the bake, against binomial statistics and analytic irradiance."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.bake.solver import DistantSource
from rbvk.bake.loop import bake_of
from rbvk.bundle.geometry import BundleGeometry
from rbvk.bundle.tracer import RayBundleTracer
from tests.gpu.bundle_lists import collect

pytestmark = pytest.mark.gpu


def quad(corner, e0, e1):
    c, a, b = (np.asarray(v, float) for v in (corner, e0, e1))
    return np.array([[c, c + a, c + a + b], [c, c + a + b, c + b]])


def pcg_hash(v):
    """glsl/include/hash.glsl, in uint32 numpy arithmetic."""
    v = np.asarray(v, np.uint32)
    with np.errstate(over="ignore"):
        state = v * np.uint32(747796405) + np.uint32(2891336453)
        word = ((state >> ((state >> np.uint32(28)) + np.uint32(4))) ^ state) * np.uint32(277803737)
        return (word >> np.uint32(22)) ^ word


def hash_uniform(seed, x, y, prim):
    with np.errstate(over="ignore"):
        h = pcg_hash(np.uint32(seed) + pcg_hash(np.asarray(x, np.uint32) + pcg_hash(
            np.asarray(y, np.uint32) + pcg_hash(prim))))
    return (h >> np.uint32(8)).astype(np.float64) / 16777216.0


# Two layers of two triangles each, both covering the whole bundle plane along -y.
LAYERS = np.concatenate([quad([-1, 0.5, -1], [0, 0, 2], [2, 0, 0]), quad([-1, -0.5, -1], [0, 0, 2], [2, 0, 0])])
BOUNDS = (np.zeros(3), 1.0)
DOWN = np.array([0.0, -1.0, 0.0])


def trace_kept(device, commands, opacity, directions):
    """[(x, y, tri)] of the fragments kept along each of `directions`, all opaque, and
    the seed each direction had."""
    out = []
    with BundleGeometry(device, commands, LAYERS, bounds=BOUNDS, opacity=opacity) as geometry, \
            RayBundleTracer(device, geometry, 64) as tracer:
        for d in directions:
            seed = tracer.direction_serial
            g = collect(tracer, d)
            out.append((g.x, g.y, g.tri_id, seed))
    return out


def test_kept_fragments_are_exactly_those_the_hash_keeps(device, commands):
    opacity = np.array([0.3, 0.3, 0.8, 0.8])
    (x_all, y_all, t_all, _), = trace_kept(device, commands, None, [DOWN])
    assert len(x_all) == 2 * 64 * 64  # every pixel meets both layers once
    runs = trace_kept(device, commands, opacity, [DOWN, DOWN, DOWN])
    for x, y, t, seed in runs:
        keep = hash_uniform(seed, x_all, y_all, t_all) < opacity.astype(np.float32)[t_all]
        want = set(zip(x_all[keep], y_all[keep], t_all[keep]))
        assert set(zip(x, y, t)) == want
        for layer, a in ((t < 2, 0.3), (t >= 2, 0.8)):  # binomial counts per layer
            n = 64 * 64
            assert abs(layer.sum() - n * a) < 4.5 * np.sqrt(n * a * (1 - a)), (layer.sum(), n * a)
    # the seed changes the choice: directions are independent
    assert len(set(zip(runs[0][0], runs[0][1], runs[0][2])) ^ set(zip(runs[1][0], runs[1][1], runs[1][2]))) > 1000


def test_keep_rate_over_directions_is_binomial(device, commands):
    """Per pixel, the number of the K directions that keep its fragment is Binomial(K, a):
    a chi-square test of the histogram (rate, and independence between directions)."""
    from math import comb

    a, k = 0.3, 8
    runs = trace_kept(device, commands, np.array([a, a, 0.0, 0.0]), [DOWN] * k)
    counts = np.zeros(64 * 64, np.int64)
    for x, y, t, _ in runs:
        assert np.all(t < 2)  # opacity 0: never kept
        counts += np.bincount(y * 64 + x, minlength=64 * 64)
    observed = np.bincount(counts, minlength=k + 1)
    expected = np.array([comb(k, j) * a ** j * (1 - a) ** (k - j) for j in range(k + 1)]) * len(counts)
    # pool the sparse tail (expected < 5) into one cell
    tail = np.cumsum(expected[::-1])[::-1] < 5
    first_tail = int(np.argmax(tail)) if tail.any() else k + 1
    obs = np.append(observed[:first_tail], observed[first_tail:].sum())
    exp = np.append(expected[:first_tail], expected[first_tail:].sum())
    chi2 = float(((obs - exp) ** 2 / np.maximum(exp, 1e-9)).sum())
    # chi-square 99.9 % quantile for <= 8 degrees of freedom is 26.1
    assert chi2 < 26.1, (chi2, obs, exp)


def test_sun_through_a_semi_transparent_quad(bake_device):
    """Sun 30 degrees off the floor's normal, a 1 x 1 m quad of opacity 0.3 above it:
    its shadow gets (1 - 0.3) E cos; the quad's own lit side gets the full E cos."""
    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])  # normal +y
    sheet = quad([-0.5, 1, -0.5], [0, 0, 1], [1, 0, 0])  # normal +y, 1 m above
    tris = np.concatenate([floor, sheet])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    theta = np.radians(30)
    sun = DistantSource(np.array([np.sin(theta), np.cos(theta), 0.0]), np.full(3, 3.0), angle_deg=0.0)
    presence = np.array([1.0, 1.0, 0.3, 0.3])
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
             resolution=256, distant=(sun,), target_error=0.01, presence=presence)
    full = 3.0 * np.cos(theta)
    # texels whose centre lies well inside the shadow (the quad shifted by tan 30 deg along +x ... -x)
    from rbvk.bake.atlas import texel_points

    p = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    shift = np.tan(theta)  # the shadow of a point 1 m up lands tan(30) m towards -x
    floor_texels = atlas.covered & (atlas.texel_triangle < 2) & (atlas.texel_area > 0.99 * 0.01)
    inside = floor_texels & (np.abs(p[..., 0] + shift) < 0.35) & (np.abs(p[..., 2]) < 0.35)
    outside = floor_texels & ((np.abs(p[..., 0] + shift) > 0.65) | (np.abs(p[..., 2]) > 0.65))
    E_in = r.irradiance[inside][:, 0]
    assert inside.sum() > 30
    # each texel averages >= 64 Bernoulli(0.7) trials: mean over texels within 4 sigma
    sigma = np.sqrt(0.3 * 0.7 / 64 / inside.sum()) * full
    assert abs(E_in.mean() - 0.7 * full) < max(4 * sigma, 0.003 * full), (E_in.mean(), 0.7 * full)
    assert E_in.std() > 0  # stochastic, not a constant factor
    np.testing.assert_allclose(r.irradiance[outside][:, 0], full, rtol=0.01)
    top = atlas.covered & (atlas.texel_triangle >= 2) & (atlas.texel_area > 0.99 * 0.01)
    np.testing.assert_allclose(r.irradiance[top][:, 0], full, rtol=0.01)


@pytest.mark.parametrize("threshold,lit", [(0.5, True), (0.2, False)])
def test_cutout_keeps_or_drops_the_whole_surface(bake_device, threshold, lit):
    """opacityThreshold on a constant opacity 0.3 (pipeline.surface_opacity): below the
    threshold the quad vanishes (no shadow), at or above it it is opaque (full shadow)."""
    from types import SimpleNamespace

    from rbvk.bake.pipeline import surface_opacity
    from rbvk.usd_io.materials import Material, MaterialInput

    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    sheet = quad([-0.5, 1, -0.5], [0, 0, 1], [1, 0, 0])
    tris = np.concatenate([floor, sheet])
    meshes = SimpleNamespace(triangles=tris, prim_paths=["/floor", "/sheet"], tri_prim=np.array([0, 0, 1, 1]),
                             tri_face=np.array([0, 0, 0, 0]))
    materials = {"/sheet": Material(path="/M", opacity=MaterialInput(0.3, authored=True),
                                    opacity_threshold=threshold)}
    presence = surface_opacity(meshes, materials, [])
    if lit:
        assert list(presence) == [1, 1, 0, 0]
    else:
        assert presence is None  # everything opaque: the plain bundles, no transparency modelled
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    sun = DistantSource(np.array([0.0, 1.0, 0.0]), np.full(3, 2.0), angle_deg=0.0)
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
             resolution=256, distant=(sun,), presence=presence)
    from rbvk.bake.atlas import texel_points

    p = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    under = atlas.covered & (atlas.texel_triangle < 2) & (np.abs(p[..., 0]) < 0.4) & (np.abs(p[..., 2]) < 0.4)
    np.testing.assert_allclose(r.irradiance[under][:, 0], 2.0 if lit else 0.0, atol=1e-3)


def test_dome_through_a_semi_transparent_quad(bake_device):
    """Uniform dome L over a floor with a 1 x 1 m quad of opacity a, 0.5 m above its
    centre (albedo 0, one bounce). The quad's top receives pi L (its sums divided by its
    presence a); the floor under its centre pi L (1 - a F), F the closed-form view factor
    of the quad from there."""
    device, commands = bake_device
    a, L, h = 0.4, 1.0, 0.5
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    sheet = quad([-0.5, h, -0.5], [0, 0, 1], [1, 0, 0])
    tris = np.concatenate([floor, sheet])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2048, bounces=1,
             resolution=256, dome_radiance=np.full(3, L), target_error=None, presence=np.array([1, 1, a, a]))

    def corner_factor(x, y, c):  # differential area to a parallel x-by-y rectangle at its corner
        A, B = x / c, y / c
        return (A / np.sqrt(1 + A * A) * np.arctan(B / np.sqrt(1 + A * A))
                + B / np.sqrt(1 + B * B) * np.arctan(A / np.sqrt(1 + B * B))) / (2 * np.pi)

    F = 4 * corner_factor(0.5, 0.5, h)
    from rbvk.bake.atlas import texel_points

    p = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    centre = atlas.covered & (atlas.texel_triangle < 2) & (np.abs(p[..., 0]) < 0.11) & (np.abs(p[..., 2]) < 0.11)
    want = np.pi * L * (1 - a * F)
    got = r.irradiance[centre][:, 0].mean()
    assert abs(got / want - 1) < 0.03, (got, want, F)
    assert abs(got / (np.pi * L * (1 - F)) - 1) > 0.1  # distinguishable from an opaque quad
    top = atlas.covered & (atlas.texel_triangle >= 2)
    assert abs(r.irradiance[top][:, 0].mean() / (np.pi * L) - 1) < 0.03


def test_rect_light_through_a_semi_transparent_quad(bake_device):
    """A 1 x 1 m rect light 1.5 m above a floor and a 2 x 2 m quad of opacity 0.3 halfway
    up: floor points within 0.5 m of the centre see the whole light through the quad,
    so their irradiance is (1 - 0.3) times Lambert's polygon formula; the quad's top
    side, facing the light, receives the full formula."""
    from rbvk.bake.atlas import texel_points
    from rbvk.bake.solver import AreaSource
    from rbvk.usd_io.light_field import polygon_irradiance

    device, commands = bake_device
    floor = quad([-2, 0, -2], [0, 0, 4], [4, 0, 0])
    sheet = quad([-1, 0.75, -1], [0, 0, 2], [2, 0, 0])  # normal +y, towards the light
    tris = np.concatenate([floor, sheet])
    atlas = build_atlas(tris, np.array([0, 0, 1, 1]), texel_size=0.1)
    corners = np.array([[-0.5, 1.5, -0.5], [0.5, 1.5, -0.5], [0.5, 1.5, 0.5], [-0.5, 1.5, 0.5]])

    def draw(uv):
        pts = corners[0] + uv[:, :1] * (corners[1] - corners[0]) + uv[:, 1:] * (corners[3] - corners[0])
        return pts, np.broadcast_to([0.0, -1.0, 0.0], pts.shape).copy()

    light = AreaSource(draw, np.full(3, 2.0))
    r = bake_of(device, commands, tris, np.zeros((4, 3)), np.zeros((4, 3)), atlas, directions=2, bounces=0,
             resolution=128, area_lights=(light,), target_error=0.01, presence=np.array([1, 1, 0.3, 0.3]))
    pts = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    full = atlas.covered & (atlas.texel_area > 0.99 * 0.01)
    under = full & (atlas.texel_triangle < 2) & (np.abs(pts[..., 0]) < 0.45) & (np.abs(pts[..., 2]) < 0.45)
    top = full & (atlas.texel_triangle >= 2) & (np.abs(pts[..., 0]) < 0.9) & (np.abs(pts[..., 2]) < 0.9)
    for sel, factor in ((under, 0.7), (top, 1.0)):
        exact = np.array([polygon_irradiance(corners, p, [0, 1, 0], 2.0) for p in pts[sel]]).reshape(sel.sum(), -1)
        ratio = r.irradiance[sel][:, 0] / exact[:, 0]
        assert sel.sum() > 40
        assert abs(ratio.mean() / factor - 1) < 0.02, (factor, ratio.mean())


def test_bake_of_a_stage_with_an_opacity_material(tmp_path):
    """End to end through `rbvk bake`: UsdPreviewSurface opacity 0.3 on a quad over a floor
    under a sun straight above; the irradiance map's texels under the quad are 0.7 times
    the lit ones (within the stochastic noise); opacityThreshold 0.5 cuts the quad out."""
    from click.testing import CliRunner

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main
    from tests.materials.scenes import plain_mesh, stage

    sun = '''def DistantLight "Sun"
{
    float inputs:intensity = 2
    float inputs:angle = 0.5
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
}
'''
    floor = [(-2, 0, -2), (-2, 0, 2), (2, 0, 2), (2, 0, -2)]
    sheet = [(-1, 1, -1), (-1, 1, 1), (1, 1, 1), (1, 1, -1)]
    ratios = {}
    for name, surface in (("semi", "            float inputs:opacity = 0.3"),
                          ("cut", "            float inputs:opacity = 0.3\n            float inputs:opacityThreshold = 0.5")):
        src = stage(tmp_path / f"{name}.usda", plain_mesh("Floor", floor), plain_mesh("Sheet", sheet, surface), sun)
        out = tmp_path / f"{name}.baked.usda"
        result = CliRunner().invoke(main, ["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.125",
                                           "--target-error", "0.01"], catch_exceptions=False)
        assert result.exit_code == 0, result.output
        irr = read_exr(tmp_path / "textures" / f"{name}.irradiance.exr")
        covered = irr[..., 3] > 0.5
        e = irr[..., 0][covered]
        lit = np.median(e[e > 0.9 * e.max()])
        shadowed = e[(e > 0.3 * lit) & (e < 0.85 * lit)]  # the sheet's shadow, not its border texels
        ratios[name] = (lit, shadowed)
    lit, shadowed = ratios["semi"]
    assert len(shadowed) > 100
    assert abs(np.median(shadowed) / lit - 0.7) < 0.03, np.median(shadowed) / lit
    lit, shadowed = ratios["cut"]
    assert len(shadowed) < 20  # cut out: no shadow
