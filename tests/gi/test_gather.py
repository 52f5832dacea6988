"""The VPL gather against a numpy sum over VPLs (ISM visibility, geometry term, no
clamp), its interleaved split, and the geometry-aware filter on a flat wall: the
interleave pattern's energy (FFT) is removed, the mean is kept."""
from __future__ import annotations

import numpy as np
import pytest
import vulkan as vk

from rbvk.layouts import VPL
from rbvk.passes.ism import ImperfectShadowMaps
from rbvk.passes.vpl_gather import VplGather
from rbvk.render.gi.points import sample_surface_points, triangle_normals
from rbvk.vk.image import SAMPLED, TRANSFER_DST, Image
from tests.gi.scenes import quad
from tests.gi.test_ism import _vpls_on, occluder_scene

pytestmark = pytest.mark.gpu


class GBuffer:
    """G-buffer images uploaded from numpy (H, W, 4) arrays: position RGBA32F, normal
    RGBA16F, albedo RGBA8 (the interface the renderer's frame hands over)."""

    def __init__(self, device, commands, position, normal, albedo):
        h, w = position.shape[:2]
        spec = (("position", vk.VK_FORMAT_R32G32B32A32_SFLOAT, position),
                ("normal", vk.VK_FORMAT_R16G16B16A16_SFLOAT, normal),
                ("albedo", vk.VK_FORMAT_R8G8B8A8_UNORM, np.round(np.clip(albedo, 0, 1) * 255)))
        self.images = {}
        for name, fmt, data in spec:
            self.images[name] = Image(device, w, h, fmt, SAMPLED | TRANSFER_DST, f"test/gbuffer_{name}")
            self.images[name].upload(commands, data)
        # what the shaders read back from those formats
        self.position = position.astype(np.float32).astype(np.float64)
        self.normal = normal.astype(np.float16).astype(np.float64)
        self.albedo = np.round(np.clip(albedo, 0, 1) * 255) / 255.0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        for img in self.images.values():
            img.destroy()


def _numpy_irradiance(position, normal, vpls, visible):
    """(n, 3) sum over VPLs of Phi cos_j cos_x / (pi d^2) V; `visible` (n_vpl, n)."""
    e = np.zeros((len(position), 3))
    for j, v in enumerate(vpls):
        d = position - v["position"][:3].astype(np.float64)
        d2 = np.einsum("nk,nk->n", d, d)
        w = d / np.sqrt(d2)[:, None]
        cos_j = np.maximum(w @ v["normal"][:3].astype(np.float64), 0.0)
        cos_x = np.maximum(-np.einsum("nk,nk->n", normal, w), 0.0)
        e += (visible[j] * cos_j * cos_x / (np.pi * d2))[:, None] * v["flux"][:3].astype(np.float64)
    return e


def _scattered_gbuffer(rng, tris, width, height):
    """A G-buffer of surface points scattered over the scene (every tenth pixel empty),
    normals turned to the eye's side as a camera's shading normals are."""
    n = width * height
    points, which = sample_surface_points(tris, n, rng, return_triangles=True)
    normals = triangle_normals(tris)[which]
    eye = np.array([0.5, 1.5, 1.5])
    normals *= np.where(np.einsum("nk,nk->n", eye - points, normals) < 0, -1.0, 1.0)[:, None]
    position = np.concatenate([points, np.ones((n, 1))], 1)
    position[::10] = 0.0
    albedo = np.tile([0.9, 0.5, 0.2, 1.0], (n, 1))
    shape = (height, width, 4)
    return position.reshape(shape), np.concatenate([normals, np.zeros((n, 1))], 1).reshape(shape), albedo.reshape(shape)


@pytest.mark.parametrize("interleave", [1, 4])
def test_gather_matches_a_numpy_sum_over_vpls(device, commands, interleave):
    rng = np.random.default_rng(5)
    tris = occluder_scene()
    vpls = _vpls_on(rng, 64)
    vpls["flux"][:, :3] = rng.uniform(0.5, 2.0, (64, 3))
    width, height = 36, 20  # not multiples of the interleave: partial blocks
    position, normal, albedo = _scattered_gbuffer(rng, tris, width, height)
    with GBuffer(device, commands, position, normal, albedo) as gb, \
            ImperfectShadowMaps(device, commands, sample_surface_points(tris, 16384, rng), len(vpls)) as ism, \
            VplGather(device, commands, width, height, interleave) as gather:
        ism.run(vpls)
        gather.set_gbuffer(gb.images["position"], gb.images["normal"], gb.images["albedo"])
        gather.run(ism)
        got = gather.read()
        pos, nrm = gb.position.reshape(-1, 4), gb.normal.reshape(-1, 4)[:, :3]
        hit = pos[:, 3] == 1.0
        visible = np.stack([ism.visibility(pos[hit, :3], nrm[hit], np.full(hit.sum(), j)) for j in range(len(vpls))])
    assert 0.05 < 1.0 - visible.mean() < 0.6  # the plate shadows part of the pairs
    e_all = _numpy_irradiance(pos[hit, :3], nrm[hit], vpls, visible)
    if interleave == 1:
        expected = e_all
    else:  # pixel (x, y) sums VPLs j = k mod n^2, k = x % n + n (y % n), times n^2
        y, x = np.divmod(np.arange(width * height), width)
        k = (x % interleave + interleave * (y % interleave))[hit]
        expected = np.zeros_like(e_all)
        for c in range(interleave ** 2):
            members = np.arange(c, len(vpls), interleave ** 2)
            mask = np.zeros_like(visible)
            mask[members] = visible[members]
            expected[k == c] = (_numpy_irradiance(pos[hit, :3], nrm[hit], vpls, mask)[k == c]
                                * len(vpls) / len(members))
    gathered = got["gathered"].reshape(-1, 4)
    assert not gathered[~hit].any()
    np.testing.assert_allclose(gathered[hit, :3], expected, rtol=2e-4, atol=1e-6 * expected.max())
    if interleave == 1:  # the filter of a 1 x 1 window is the identity: radiance = albedo / pi E
        alb = gb.albedo.reshape(-1, 4)[hit, :3]
        np.testing.assert_allclose(got["indirect"].reshape(-1, 4)[hit, :3], alb / np.pi * expected, rtol=3e-4,
                                   atol=1e-6 * expected.max())


def _wall_frame(device, commands, interleave, size=128):
    """The back wall z = -1 seen head-on (pixel = 2 / size m), lit by 256 VPLs 0.5 to
    1.5 m in front of it facing it; ISM points on the wall only (nothing occludes)."""
    rng = np.random.default_rng(9)
    ys, xs = np.meshgrid((np.arange(size) + 0.5) / size * 2.0, (np.arange(size) + 0.5) / size * 2.0 - 1.0,
                         indexing="ij")
    position = np.stack([xs, ys, np.full_like(xs, -1.0), np.ones_like(xs)], -1)
    normal = np.broadcast_to([0.0, 0.0, 1.0, 0.0], position.shape).copy()
    albedo = np.broadcast_to([0.6, 0.6, 0.6, 1.0], position.shape).copy()
    vpls = VPL.zeros(256)
    vpls["position"][:, :3] = np.stack([rng.uniform(-1, 1, 256), rng.uniform(0, 2, 256), rng.uniform(-0.5, 0.5, 256)], 1)
    vpls["normal"][:, :3] = [0.0, 0.0, -1.0]
    vpls["flux"][:, :3] = 0.05
    wall = quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    with GBuffer(device, commands, position, normal, albedo) as gb, \
            ImperfectShadowMaps(device, commands, sample_surface_points(wall, 16384, rng), 256) as ism, \
            VplGather(device, commands, size, size, interleave) as gather:
        ism.run(vpls)
        gather.set_gbuffer(gb.images["position"], gb.images["normal"], gb.images["albedo"])
        gather.run(ism)
        out = gather.read()
    albedo = round(0.6 * 255) / 255  # as the RGBA8 G-buffer holds it
    return out["gathered"][..., :3].mean(-1), out["indirect"][..., :3].mean(-1) * np.pi / albedo


def _pattern_energy(image: np.ndarray, period: int) -> float:
    """Spectral energy at the interleave's frequencies: the grid of multiples of
    size / period on both axes (a pattern of that period lives there), DC left out."""
    spectrum = np.abs(np.fft.fft2(image)) ** 2
    step = image.shape[0] // period
    on_grid = np.zeros(spectrum.shape, bool)
    on_grid[::step, ::step] = True
    on_grid[0, 0] = False
    return float(spectrum[on_grid].sum())


def test_filter_removes_the_interleave_pattern_and_keeps_the_mean(device, commands):
    raw, filtered = _wall_frame(device, commands, 8)
    full, _ = _wall_frame(device, commands, 1)
    before, after, smooth = (_pattern_energy(a, 8) for a in (raw, filtered, full))
    print(f"interleave-pattern energy: raw {before:.4g}, filtered {after:.4g}, full gather {smooth:.4g}; "
          f"means raw {raw.mean():.5f} filtered {filtered.mean():.5f} full {full.mean():.5f}; "
          f"filtered vs full gather: mean |rel err| {np.mean(np.abs(filtered / full - 1)):.4f}")
    assert before > 1e3 * smooth  # the interleaved gather has the pattern, the full one none
    assert after < 1e-3 * before  # measured 6.3e-4 (and 2x the full gather's own energy there)
    np.testing.assert_allclose(filtered.mean(), raw.mean(), rtol=0.01)
    np.testing.assert_allclose(filtered.mean(), full.mean(), rtol=0.02)


def test_gather_next_to_a_vpl_is_finite_and_exact(device, commands):
    """The singularity: receivers on a VPL's own point, 1 mm and 1 cm from it, and on the
    adjacent wall 1 mm from a VPL in the corner: finite, clamp-free, as numpy sums."""
    vpls = VPL.zeros(2)
    vpls["position"][:, :3] = [[0.0, 0.0, 0.0], [0.0, 0.001, -0.999]]  # on the floor; in the corner
    vpls["normal"][:, :3] = [[0.0, 1.0, 0.0], [0.0, 1.0, 0.0]]
    vpls["flux"][:, :3] = 1.0
    points = np.array([[0.0, 0.0, 0.0], [0.001, 0.0, 0.0], [0.0, 0.01, 0.01], [0.0, 0.002, -1.0],
                       [0.0, 0.5, -1.0], [0.3, 0.0, 0.4]])
    normals = np.array([[0.0, 1.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0],
                        [0.0, 1.0, 0.0]])
    position = np.concatenate([points, np.ones((6, 1))], 1).reshape(1, 6, 4)
    normal = np.concatenate([normals, np.zeros((6, 1))], 1).reshape(1, 6, 4)
    albedo = np.ones((1, 6, 4))
    tris = np.concatenate([quad([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                           quad([0.0, 1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])])
    rng = np.random.default_rng(2)
    with GBuffer(device, commands, position, normal, albedo) as gb, \
            ImperfectShadowMaps(device, commands, sample_surface_points(tris, 4096, rng), 2) as ism, \
            VplGather(device, commands, 6, 1, 1) as gather:
        ism.run(vpls)
        gather.set_gbuffer(gb.images["position"], gb.images["normal"], gb.images["albedo"])
        gather.run(ism)
        got = gather.read()["gathered"][0, :, :3]
        visible = np.stack([ism.visibility(gb.position[0, :, :3], gb.normal[0, :, :3], np.full(6, j)) for j in range(2)])
    assert np.all(np.isfinite(got))
    d = np.linalg.norm(gb.position[0, :, None, :3] - vpls["position"][None, :, :3], axis=2)
    keep = np.all(d > 0, axis=1)  # numpy's sum is undefined on the VPL's own point; the GPU's is 0 there
    expected = _numpy_irradiance(gb.position[0, keep, :3], gb.normal[0, keep, :3], vpls, visible[:, keep])
    np.testing.assert_allclose(got[keep], expected, rtol=2e-4)
    assert not got[~keep].any()
    assert got[keep].max() > 1e3  # the spike is there: nothing clamps it


@pytest.mark.parametrize("interleave", [1, 4])
def test_mis_weighted_gather_matches_numpy_and_removes_the_spike(device, commands, interleave):
    """With MIS on, each VPL connection is weighted against 16 uniform eye directions a
    frame (power heuristic); numpy computes the same weights with rbvk/render/gi/mis.py."""
    from rbvk.render.gi.mis import UNIFORM_SPHERE_PDF, eye_area_pdf, mis_weights

    rng = np.random.default_rng(8)
    tris = occluder_scene()
    vpls = _vpls_on(rng, 64)
    vpls["flux"][:, :3] = rng.uniform(0.5, 2.0, (64, 3))
    vpls["normal"][:, 3] = rng.uniform(0.5, 5.0, 64)  # reflected exitance at the VPL (W/m^2, rgb sum)
    width, height = 16, 8
    position, normal, albedo = _scattered_gbuffer(rng, tris, width, height)
    # two receivers 1 cm in front of VPLs 1 (back wall) and 34 (left wall), facing them: the
    # spikes; pixels 1 and 2 are in the interleave classes 1 and 2, which hold those VPLs
    for pixel, j in ((1, 1), (2, 34)):
        position.reshape(-1, 4)[pixel, :3] = vpls["position"][j, :3] + 0.01 * vpls["normal"][j, :3]
        normal.reshape(-1, 4)[pixel, :3] = -vpls["normal"][j, :3]
    density = 16 * UNIFORM_SPHERE_PDF
    with GBuffer(device, commands, position, normal, albedo) as gb, \
            ImperfectShadowMaps(device, commands, sample_surface_points(tris, 16384, rng), len(vpls)) as ism, \
            VplGather(device, commands, width, height, interleave, mis_eye_density=density) as weighted, \
            VplGather(device, commands, width, height, interleave) as plain:
        ism.run(vpls)
        for gather in (weighted, plain):
            gather.set_gbuffer(gb.images["position"], gb.images["normal"], gb.images["albedo"])
            gather.run(ism)
        got, unweighted = (g.read()["gathered"].reshape(-1, 4)[:, :3] for g in (weighted, plain))
        pos, nrm = gb.position.reshape(-1, 4), gb.normal.reshape(-1, 4)[:, :3]
        hit = pos[:, 3] == 1.0
        visible = np.stack([ism.visibility(pos[hit, :3], nrm[hit], np.full(hit.sum(), j)) for j in range(len(vpls))])
    # numpy: pixel classes, their VPL subsets and MIS weights
    y, x = np.divmod(np.arange(width * height), width)
    k = (x % interleave + interleave * (y % interleave))[hit]
    vp = vpls["position"][:, :3].astype(np.float64)
    d = pos[hit, None, :3] - vp[None]  # (pixel, vpl)
    dist = np.linalg.norm(d, axis=2)
    cos_j = np.einsum("pjk,jk->pj", d, vpls["normal"][:, :3].astype(np.float64)) / dist
    p_vpl = vpls["normal"][:, 3].astype(np.float64) / (64 * vpls["flux"][:, :3].astype(np.float64).sum(1))
    expected = np.zeros((hit.sum(), 3))
    for c in range(interleave ** 2):
        members = np.arange(c, 64, interleave ** 2)
        rows = k == c
        pdfs = np.stack([np.broadcast_to(p_vpl[members], (rows.sum(), len(members))),
                         eye_area_pdf(UNIFORM_SPHERE_PDF, cos_j[rows][:, members], dist[rows][:, members])], -1)
        w = mis_weights([len(members), 16], pdfs)[..., 0]  # (pixels, members)
        mask = np.zeros_like(visible)
        mask[np.ix_(members, np.flatnonzero(rows))] = visible[np.ix_(members, np.flatnonzero(rows))] * w.T
        expected[rows] = _numpy_irradiance(pos[hit, :3], nrm[hit], vpls, mask)[rows] * 64 / len(members)
    np.testing.assert_allclose(got[hit], expected, rtol=5e-4, atol=1e-6 * expected.max())
    # the spikes (receivers 1 cm from a VPL) are gone; weights never exceed one
    assert np.all(unweighted[1:3].sum(1) > 1e3) and np.all(got[1:3].sum(1) < 1e-2 * unweighted[1:3].sum(1))
    assert np.all(got[hit] <= unweighted[hit] * (1 + 1e-5) + 1e-6)
