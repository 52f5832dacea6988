"""Textured opacity (a UsdUVTexture feeding UsdPreviewSurface `opacity`) in the bake:
per fragment in the bundles and the area lights' shadow maps, per texel on the card
itself; against numpy ray casting through the alpha texture (the host's sampler,
rbvk.bake.texel_materials.sample_texture) and binomial statistics."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("OpenImageIO")

from tests.materials.opacity_scenes import CARD_HEIGHT, FLOOR, card_mesh, checker_alpha, rgba_alpha
from tests.materials.scenes import plain_mesh, stage, write_image

pytestmark = pytest.mark.gpu

def load_card_scene(path):
    """(meshes, materials, presence, textured) of a stage, as rbvk bake loads them."""
    from rbvk.bake.opacity import surface_presence
    from rbvk.usd_io.common import open_stage
    from rbvk.usd_io.materials import load_materials
    from rbvk.usd_io.mesh import load_triangles

    st, _ = open_stage(path)
    meshes = load_triangles(st)
    materials = load_materials(st, meshes.prim_paths)
    warnings: list[str] = []
    presence, textured = surface_presence(meshes, materials, st, warnings)
    assert not [w for w in warnings if "mean" in w], warnings
    return meshes, materials, presence, textured


def bake_card(device, commands, meshes, presence, textured, texel=0.05, displacement=None, **kw):
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.opacity import pack_opacity, texel_presence
    from rbvk.bake.loop import bake_of

    tris = meshes.triangles
    atlas = build_atlas(tris, meshes.tri_prim, texel_size=texel, displacement=displacement)
    n = len(tris)
    kw.setdefault("directions", 2)
    kw.setdefault("bounces", 0)
    r = bake_of(device, commands, tris, np.zeros((n, 3)), np.zeros((n, 3)), atlas,
             presence=presence, opacity_textures=pack_opacity(textured, n),
             texel_presence=texel_presence(atlas, presence, textured), displacement=displacement, **kw)
    return atlas, r


def card_st(points: np.ndarray, to_light: np.ndarray, height: float = CARD_HEIGHT):
    """(st (n, 2), on the card (n,)) where rays from `points` towards the light meet the
    card's plane (at `height`): numpy ray casting."""
    to_light = np.broadcast_to(to_light, points.shape)
    t = (height - points[:, 1]) / to_light[:, 1]
    q = points + t[:, None] * to_light
    st = np.stack([q[:, 0] + 0.5, q[:, 2] + 0.5], axis=1)
    return st, np.all((st >= 0) & (st <= 1), axis=1) & (t > 0)


def floor_points(atlas, tris):
    from rbvk.bake.atlas import texel_points

    p = texel_points(atlas, tris).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    floor = atlas.covered & (atlas.texel_triangle < 2) & (atlas.texel_area > 0.99 * atlas.texel_area.max())
    return p, floor


def blocked_fraction(tex, st, threshold, radius, rings=3, spokes=12):
    """Per ray, the fraction of hit points on a disc of `radius` (st units) around its
    hit whose opacity blocks it (cutout): 0 or 1 where the decision is certain near the
    ray, in between where an alpha edge passes within `radius` of it."""
    from rbvk.bake.texel_materials import sample_texture

    offsets = [(0.0, 0.0)] + [(radius * (i + 1) / rings * np.cos(a), radius * (i + 1) / rings * np.sin(a))
                              for i in range(rings) for a in np.linspace(0, 2 * np.pi, spokes, endpoint=False)]
    votes = []
    for dx, dy in offsets:
        q = st + np.array([dx, dy])
        on = np.all((q >= 0) & (q <= 1), axis=1)
        alpha = sample_texture(tex, q)[:, 0]
        votes.append(on & (alpha >= threshold))
    votes = np.array(votes, float)
    return votes.mean(axis=0), votes[0] > 0


@pytest.mark.parametrize("lift", [0.0, 0.1], ids=["flat", "tessellated"])
def test_leaf_card_shadow_matches_ray_casting_through_its_alpha(tmp_path, bake_device, lift):
    """(1) A 1 x 1 m leaf card 1 m above a floor, its RGBA texture's alpha a
    checkerboard (one extra cell cut), opacityThreshold 0.5, a sun 30 degrees off the
    vertical: the floor's baked irradiance is E cos where numpy's ray from the texel's
    point to the sun passes the card where alpha < 0.5, else 0. Exact where the
    decision is the same within 3 bundle pixels of the ray's hit (the shadow-map lookup
    is the pixel holding the point, lifted 1.5 pixels off the floor, and every bundle is
    jittered by up to half a pixel: 2.2 pixels at most); in between near edges.
    `tessellated`: the card is displaced by a uniform height map `lift` m up, so its
    fragments come from the tessellation stages (opacity st from the evaluation stage)."""
    from rbvk.bundle.geometry import Displacement
    from rbvk.bundle.frame import bounding_sphere
    from rbvk.bake.solver import DistantSource

    device, commands = bake_device
    write_image(tmp_path / "leaf.exr", rgba_alpha(checker_alpha()))
    src = stage(tmp_path / "leaf.usda", plain_mesh("Floor", FLOOR),
                card_mesh("Card", "leaf.exr", "a", "            float inputs:opacityThreshold = 0.5\n"))
    meshes, _, presence, textured = load_card_scene(src)
    assert len(textured) == 1 and textured[0].threshold == 0.5
    assert abs(presence[2] - 7 / 16) < 1e-9  # the card's mean presence: 7 of 16 cells kept
    theta = np.radians(30)
    to_light = np.array([np.sin(theta), np.cos(theta), 0.0])
    e0, res = 3.0, 512
    displacement = None
    if lift:
        n = len(meshes.triangles)
        displacement = Displacement(np.broadcast_to([0.0, 1.0, 0.0], (n, 3, 3)).copy(), np.zeros((n, 3, 2)),
                                    np.full((2, 2), 0.5), scale=2 * lift, tess_level=4.0,
                                    displaced=meshes.tri_prim == 1)
    atlas, r = bake_card(device, commands, meshes, presence, textured, displacement=displacement,
                         resolution=res, distant=(DistantSource(to_light, np.full(3, e0), angle_deg=0.0),),
                         target_error=0.05)
    p, floor = floor_points(atlas, meshes.triangles)
    pts = p[floor]
    st, _ = card_st(pts, to_light, CARD_HEIGHT + lift)
    _, radius = bounding_sphere(meshes.triangles.reshape(-1, 3))
    pixel = 2 * radius * (1 + 2.0 / res) / res
    # 3 pixels across the ray, stretched along x by the slant of the card's plane
    fraction, blocked = blocked_fraction(textured[0].texture, st, 0.5, 3 * pixel / np.cos(theta))
    full = e0 * np.cos(theta)
    got = r.irradiance[floor][:, 0]
    certain = (fraction == 0) | (fraction == 1)
    assert certain.sum() > 0.8 * len(got) and (blocked & certain).sum() > 60
    np.testing.assert_allclose(got[certain], np.where(blocked[certain], 0.0, full), atol=1e-3 * full)
    assert np.all((got[~certain] >= -1e-6) & (got[~certain] <= full * (1 + 1e-3)))
    # over the whole shadow (edges included) the light passes where numpy says, and
    # that is the pattern's 9/16, not a mean opacity's all or nothing
    under = np.abs(st - 0.5).max(axis=1) < 0.5
    assert abs(blocked[under].mean() - 7 / 16) < 0.03
    # (edge texels, a third of these, see the pattern shifted by up to a pixel: 2 %)
    assert abs((got[under] / full).mean() - (1 - blocked[under].mean())) < 0.02


def test_partial_opacity_texture_transmits_one_minus_alpha(tmp_path, bake_device):
    """(2) A card whose 1-channel opacity texture (output r, no threshold) is four
    stripes of 0.2, 0.4, 0.6, 0.8 under a sun straight above: the floor under stripe k
    gets E (1 - alpha_k) on average over its texels (each texel the mean of n >= 64
    Bernoulli(1 - alpha) bundles: 4 sigma of the binomial), and the whole shadow
    transmits 1 - mean alpha = 0.5."""
    from rbvk.bake.solver import DistantSource

    device, commands = bake_device
    stripes = np.array([0.2, 0.4, 0.6, 0.8])
    write_image(tmp_path / "stripes.exr", np.repeat(stripes, 4)[None, :, None].repeat(4, axis=0))
    src = stage(tmp_path / "stripes.usda", plain_mesh("Floor", FLOOR), card_mesh("Card", "stripes.exr", "r"))
    meshes, _, presence, textured = load_card_scene(src)
    assert textured[0].threshold == 0 and abs(presence[2] - 0.5) < 1e-6
    e0 = 2.0
    atlas, r = bake_card(device, commands, meshes, presence, textured, resolution=256,
                         distant=(DistantSource(np.array([0.0, 1.0, 0.0]), np.full(3, e0), angle_deg=0.0),),
                         target_error=0.05)
    p, floor = floor_points(atlas, meshes.triangles)
    pts = p[floor]
    st, on_card = card_st(pts, np.array([0.0, 1.0, 0.0]))
    got = r.irradiance[floor][:, 0] / e0
    margin = 0.05  # st from a stripe edge (2 bundle pixels and a half texel)
    means = []
    for k, a in enumerate(stripes):
        sel = on_card & (st[:, 0] > k / 4 + margin) & (st[:, 0] < (k + 1) / 4 - margin) & \
            (st[:, 1] > margin) & (st[:, 1] < 1 - margin)
        assert sel.sum() > 40
        sigma = np.sqrt(a * (1 - a) / 64 / sel.sum())
        assert abs(got[sel].mean() - (1 - a)) < 4 * sigma, (a, got[sel].mean(), sigma)
        assert got[sel].std() > 0  # stochastic per texel, not a constant factor
        means.append(got[sel].mean())
    assert abs(np.mean(means) - (1 - stripes.mean())) < 0.02
    off = ~on_card & (np.abs(st - 0.5).max(axis=1) > 0.5 + margin)
    np.testing.assert_allclose(got[off], 1.0, atol=1e-3)


def test_cut_away_texels_of_the_card_are_invalid_not_the_mean(tmp_path, bake_device):
    """(3) The cutout card alone under a uniform dome L (one bounce): the card's present
    texels receive pi L, each normalised by its own present fraction (not the card's
    mean presence 7/16, which would give 16/7 pi L); texels under cut-away cells have
    presence 0, are invalid and take a valid neighbour's value (not 0)."""
    from rbvk.bake.opacity import texel_presence
    from rbvk.bake.atlas import texel_points

    device, commands = bake_device
    write_image(tmp_path / "leaf.exr", rgba_alpha(checker_alpha()))
    src = stage(tmp_path / "card.usda", card_mesh("Card", "leaf.exr", "a",
                                                  "            float inputs:opacityThreshold = 0.5\n"))
    meshes, _, presence, textured = load_card_scene(src)
    L = 1.0
    atlas, r = bake_card(device, commands, meshes, presence, textured, resolution=256, directions=1024, bounces=1,
                         dome_radiance=np.full(3, L), target_error=None)
    present = texel_presence(atlas, presence, textured)
    p = texel_points(atlas, meshes.triangles).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
    s, t = p[..., 0] + 0.5, p[..., 2] + 0.5
    half = 0.5 * 0.05 + 1e-6  # half a texel in st (the card is 1 m)
    # which cell each texel's whole footprint lies in (texels straddling a cell edge excluded)
    cell_s, cell_t = np.floor(s * 4), np.floor(t * 4)
    inside = atlas.covered & (np.floor((s - half) * 4) == cell_s) & (np.floor((s + half) * 4) == cell_s) & \
        (np.floor((t - half) * 4) == cell_t) & (np.floor((t + half) * 4) == cell_t)
    alpha = checker_alpha()
    kept_cell = alpha[(7 - np.clip(np.floor(t * 8), 0, 7)).astype(int), np.clip(np.floor(s * 8), 0, 7).astype(int)] > 0.5
    kept, cut = inside & kept_cell, inside & ~kept_cell
    assert kept.sum() > 50 and cut.sum() > 50
    np.testing.assert_array_equal(present[kept], 1.0)
    np.testing.assert_array_equal(present[cut], 0.0)
    e = r.irradiance[..., 0]
    assert abs(e[kept].mean() / (np.pi * L) - 1) < 0.03, e[kept].mean()
    edge = atlas.covered & (present > 0) & (present < 1)
    assert edge.sum() > 20 and abs(e[edge].mean() / (np.pi * L) - 1) < 0.06, e[edge].mean()
    assert np.all(e[cut] > 0.8 * np.pi * L)  # filled from valid neighbours, not left black


def test_rect_light_shadow_through_the_cutout(tmp_path, bake_device):
    """(1, area lights) The leaf card under a 0.3 x 0.3 m rect light 1.5 m above it: the
    floor's irradiance against numpy quadrature of the light (32 x 32 points), each
    point's visibility by a ray through the card's alpha texture. The cube shadow map
    (512 texels a face, about 6 mm on the card) and the bake's own sampling error
    (target 1 %) bound the difference: 1 % of the peak on average, 8 % at worst in
    the penumbrae (measured on lavapipe: 0.45 % and 5.4 %)."""
    from rbvk.bake.solver import AreaSource
    from rbvk.bake.texel_materials import sample_texture

    device, commands = bake_device
    write_image(tmp_path / "leaf.exr", rgba_alpha(checker_alpha()))
    src = stage(tmp_path / "leaf.usda", plain_mesh("Floor", FLOOR),
                card_mesh("Card", "leaf.exr", "a", "            float inputs:opacityThreshold = 0.5\n"))
    meshes, _, presence, textured = load_card_scene(src)
    size, height, radiance = 0.3, 2.5, 10.0
    corner = np.array([-size / 2, height, -size / 2])

    def draw(uv):
        pts = corner + np.stack([uv[:, 0] * size, np.zeros(len(uv)), uv[:, 1] * size], axis=1)
        return pts, np.broadcast_to([0.0, -1.0, 0.0], pts.shape).copy()

    light = AreaSource(draw, np.full(3, radiance * size * size))
    atlas, r = bake_card(device, commands, meshes, presence, textured, resolution=128, area_lights=(light,),
                         target_error=0.01)
    p, floor = floor_points(atlas, meshes.triangles)
    x = p[floor]
    g = (np.arange(32) + 0.5) / 32
    y = draw(np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2))[0]
    want = np.zeros(len(x))
    for yj in y:
        d = yj - x
        dist = np.linalg.norm(d, axis=1)
        w = d / dist[:, None]
        st, on = card_st(x, w)
        blocked = on & (sample_texture(textured[0].texture, st)[:, 0] >= 0.5)
        want += np.where(blocked, 0.0, radiance * w[:, 1] * w[:, 1] / dist ** 2) * size * size / len(y)
    got = r.irradiance[floor][:, 0]
    peak = want.max()
    diff = np.abs(got - want) / peak
    assert diff.mean() < 0.01 and diff.max() < 0.08, (diff.mean(), diff.max())
    dark = want < 0.02 * peak  # umbrae of kept cells: the pattern is there
    assert dark.sum() > 30 and np.all(got[dark] < 0.05 * peak)


TOP_CAMERA = '''def Camera "Cam"
{
    float focalLength = 10
    float horizontalAperture = 20
    float verticalAperture = 20
    float2 clippingRange = (0.1, 100)
    double3 xformOp:translate = (0, 2.5, 0)
    float3 xformOp:rotateXYZ = (-90, 0, 0)
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
}
'''
FLOOR_EMISSION, CARD_EMISSION = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)


def bake_and_render_card(tmp_path, name, file, output, threshold_line, size=128, samples=None):
    """Bake and `rbvk render` (from 2.5 m above, 90 degrees; `--samples` when given) a
    black emissive card over a black emissive floor, so each pixel is the emission of
    the surface it shows: the floor's red or the card's green. Returns (image, the card's
    st at each pixel centre (size, size, 2): numpy ray casting, and the texture)."""
    from click.testing import CliRunner

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    black = "            color3f inputs:diffuseColor = (0, 0, 0)\n"
    floor = plain_mesh("Floor", FLOOR, black + f"            color3f inputs:emissiveColor = {FLOOR_EMISSION}\n")
    card = card_mesh("Card", file, output, black + f"            color3f inputs:emissiveColor = {CARD_EMISSION}\n"
                     + threshold_line)
    src = stage(tmp_path / f"{name}.usda", floor, card, TOP_CAMERA)
    out = tmp_path / f"{name}.baked.usda"
    runner = CliRunner()
    result = runner.invoke(main, ["bake", str(src), "-o", str(out), "--bounces", "0", "--texel-size", "0.1"],
                           catch_exceptions=False)
    assert result.exit_code == 0, result.output
    assert "mean" not in result.output, result.output  # the opacity texture is evaluated per point
    result = runner.invoke(main, ["render", str(out), "--camera", "/Cam", "--width", str(size), "--height", str(size),
                                  "-o", str(tmp_path / f"{name}.exr")]
                           + (["--samples", str(samples)] if samples else []), catch_exceptions=False)
    assert result.exit_code == 0, result.output
    image = read_exr(tmp_path / f"{name}.exr")
    # pixel centre -> the card's plane 1.5 m below the camera: right = +x, image down = +z
    ndc = (np.arange(size) + 0.5) / size * 2 - 1
    X, Z = np.meshgrid(1.5 * ndc, 1.5 * ndc)
    st = np.stack([X + 0.5, Z + 0.5], axis=-1)
    _, _, _, textured = load_card_scene(src)
    return image, st, textured[0].texture


def test_render_shows_the_floor_through_the_cutout(tmp_path):
    """(4) `rbvk render` of the leaf card: every pixel whose ray meets the card more
    than 1.5 pixels from an alpha edge shows the card's emission where numpy finds
    alpha >= 0.5 there, and the floor's behind it where the cell is cut away (not a
    semi-transparent or opaque card)."""
    from rbvk.bake.texel_materials import sample_texture

    write_image(tmp_path / "leaf.exr", rgba_alpha(checker_alpha()))
    size = 128
    image, st, tex = bake_and_render_card(tmp_path, "leaf", "leaf.exr", "a",
                                          "            float inputs:opacityThreshold = 0.5\n", size)
    pixel_st = 1.5 * 2 / size
    fraction, kept = blocked_fraction(tex, st.reshape(-1, 2), 0.5, 1.5 * pixel_st)
    on_card = (np.abs(st - 0.5) < 0.5 - 1.5 * pixel_st).all(axis=-1).ravel()
    certain = on_card & ((fraction == 0) | (fraction == 1))
    rgb = image[..., :3].reshape(-1, 3)
    assert certain.sum() > 0.5 * on_card.sum()
    want = np.where(kept[certain][:, None], CARD_EMISSION, FLOOR_EMISSION)
    np.testing.assert_allclose(rgb[certain], want, atol=1e-5)
    assert 0.3 < kept[certain].mean() < 0.6  # both kinds of cells are in the test


def test_render_of_partial_opacity_is_hashed_alpha(tmp_path):
    """Partial opacity in `rbvk render --samples 1` (no threshold): each pixel shows the
    card with probability alpha (stochastic transparency), else the floor; per stripe the
    card's share of the pixels is alpha within 4 binomial sigma, every pixel one or the
    other. With 16 samples a pixel each sample is hashed on its own (seeded by its index),
    so pixels are blends whose card share varies as 16 independent draws of alpha, and
    the stripe's mean is alpha within 4 sigma of all its samples."""
    stripes = np.array([0.2, 0.4, 0.6, 0.8])
    write_image(tmp_path / "stripes.exr", np.repeat(stripes, 4)[None, :, None].repeat(4, axis=0))
    size = 128
    image, st, _ = bake_and_render_card(tmp_path, "stripes", "stripes.exr", "r", "", size, samples=1)
    pixel_st = 1.5 * 2 / size
    rgb = image[..., :3]
    inside = [(st[..., 0] > k / 4 + 1.5 * pixel_st) & (st[..., 0] < (k + 1) / 4 - 1.5 * pixel_st)
              & (np.abs(st[..., 1] - 0.5) < 0.5 - 1.5 * pixel_st) for k in range(len(stripes))]
    for sel, a in zip(inside, stripes):
        shown = rgb[sel]
        card = np.all(np.abs(shown - CARD_EMISSION) < 1e-5, axis=1)
        floor = np.all(np.abs(shown - FLOOR_EMISSION) < 1e-5, axis=1)
        assert np.all(card | floor)
        n = sel.sum()
        assert n > 200 and abs(card.mean() - a) < 4 * np.sqrt(a * (1 - a) / n), (a, card.mean(), n)
    from click.testing import CliRunner

    from rbvk.bake.textures import read_exr
    from rbvk.cli.main import main

    result = CliRunner().invoke(main, ["render", str(tmp_path / "stripes.baked.usda"), "--camera", "/Cam", "--width",
                                       str(size), "--height", str(size), "--samples", "16", "-o",
                                       str(tmp_path / "stripes16.exr")], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    share = read_exr(tmp_path / "stripes16.exr")[..., 1]  # the card's green: its share of the samples
    for sel, a in zip(inside, stripes):
        shown, n = share[sel], sel.sum()
        assert 0.6 < shown.var() / (a * (1 - a) / 16) < 1.4, (a, shown.var())  # 16 independent draws a pixel
        assert abs(shown.mean() - a) < 4 * np.sqrt(a * (1 - a) / (16 * n)), (a, shown.mean(), n)
        assert (np.abs(shown - np.round(shown)) > 1e-3).mean() > 0.5  # blends, not one surface or the other
