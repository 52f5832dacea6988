"""The cameras' texel weights (rbvk.bake.view_weights) against numpy ray casting: every
pixel-centre ray of the USD camera, its first hit's atlas uv, splatted bilinearly; light
shapes and emissive triangles hide what lies behind them and count nothing."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rbvk.bake.view_weights import SUBPIXELS, image_size, light_triangles, splat, stage_cameras

pytestmark = pytest.mark.gpu

CORNELL = Path(__file__).resolve().parents[2] / "examples" / "cornell_box.usda"


def test_splat_gives_a_lookup_its_four_bilinear_weights():
    lookups = np.array([[[1.25, 2.5, 1.0, 1.0], [0.0, 0.0, -1.0, 1.0], [3.0, 3.0, 1.0, 0.0]]])
    w = splat(lookups, (5, 4))  # the occluder's mark and the uncovered pixel count nothing
    expected = np.zeros((5, 4))
    expected[2, 1], expected[2, 2], expected[3, 1], expected[3, 2] = 0.375, 0.125, 0.375, 0.125
    np.testing.assert_allclose(w, expected)


def numpy_lookups(view, width: int, height: int, triangles, uvs, atlas_shape, hidden, occluders) -> np.ndarray:
    """(height, width, 4) what the GPU pass returns, by exact ray casting of pixel centres."""
    from rbvk.bake.texel_validity import ray_first_hits

    inverse = np.linalg.inv(view.world_to_clip)
    jj, ii = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    ndc = np.stack([(ii + 0.5) / width * 2 - 1, (jj + 0.5) / height * 2 - 1], axis=-1).reshape(-1, 2)

    def unproject(z):
        p = np.concatenate([ndc, np.full((len(ndc), 1), z), np.ones((len(ndc), 1))], axis=1) @ inverse.T
        return p[:, :3] / p[:, 3:]

    near, far = unproject(0.0), unproject(0.5)
    dirs = (far - near) / np.linalg.norm(far - near, axis=1, keepdims=True)
    everything = np.concatenate([triangles, occluders])
    out = np.zeros((len(ndc), 4))
    for start in range(0, len(ndc), 8192):
        sl = slice(start, start + 8192)
        t, tri = ray_first_hits(near[sl], dirs[sl], everything)
        hit = tri >= 0
        out[sl, 3] = hit
        marked = hit & ((tri >= len(triangles)) | hidden[np.minimum(tri, len(triangles) - 1)])
        out[sl, 2] = np.where(marked, -1.0, 1.0)
        ok = hit & ~marked
        p = near[sl][ok] + t[ok, None] * dirs[sl][ok]
        a, b, c = (triangles[tri[ok], k] for k in range(3))
        n = np.cross(b - a, c - a)
        area = np.einsum("ij,ij->i", n, n)
        wb = np.einsum("ij,ij->i", np.cross(p - a, c - a), n) / area
        wc = np.einsum("ij,ij->i", np.cross(b - a, p - a), n) / area
        uv = (1 - wb - wc)[:, None] * uvs[tri[ok], 0] + wb[:, None] * uvs[tri[ok], 1] + wc[:, None] * uvs[tri[ok], 2]
        h, w = atlas_shape
        block = out[sl]
        block[ok, 0], block[ok, 1] = uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5
        out[sl] = block
    return out.reshape(height, width, 4)


def test_view_weights_match_numpy_ray_casting(device, commands):
    import dataclasses

    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.pipeline import load_scene
    from rbvk.bake.view_weights import view_weights
    from rbvk.usd_io.camera import load_camera

    scene = load_scene(CORNELL, None)
    atlas = build_atlas(scene.triangles, scene.groups, 0.05)
    [camera] = stage_cameras(scene.stage)
    emitting = np.any(scene.emission > 0, axis=-1)
    gpu = view_weights(device, commands, scene.stage, [camera], scene.triangles, atlas.uvs,
                       (atlas.height, atlas.width), emitting, scene.presence, None, scene.area)
    width, height = (SUBPIXELS * n for n in image_size(scene.stage, camera))  # the lookups view_weights draws
    view = dataclasses.replace(load_camera(scene.stage, camera, width, height), exposure=1.0)
    occluders = light_triangles(scene.area)
    assert len(occluders) and scene.area
    ref = splat(numpy_lookups(view, width, height, scene.triangles, atlas.uvs, (atlas.height, atlas.width), emitting,
                              occluders), (atlas.height, atlas.width))
    ref /= ref.sum()
    assert abs(gpu.sum() - 1) < 1e-9
    # pixels whose centre lies on an edge may fall either way: a few texels' worth
    assert np.abs(gpu - ref).sum() < 0.005, np.abs(gpu - ref).sum()
    # per mesh the shares agree closely, and what the camera cannot see weighs nothing
    group = np.where(atlas.covered, scene.groups[np.maximum(atlas.texel_triangle, 0)], -1)
    for g in range(int(group.max()) + 1):
        np.testing.assert_allclose(gpu[group == g].sum(), ref[group == g].sum(), atol=2e-3)
    assert gpu[~atlas.covered].sum() < 0.02  # lookups reach into the gutter only at chart borders


def test_a_light_shape_hides_the_wall_behind_it():
    """The shape drawn for a RectLight spans its sampling map: its triangles cover the
    rectangle its samples fall on."""
    from rbvk.bake.pipeline import load_scene

    scene = load_scene(CORNELL, None)
    tris = light_triangles(scene.area)
    samples = scene.area[0].draw(np.random.default_rng(0).uniform(size=(64, 2)))[0]
    lo, hi = tris.reshape(-1, 3).min(axis=0), tris.reshape(-1, 3).max(axis=0)
    assert np.all(samples >= lo - 1e-9) and np.all(samples <= hi + 1e-9)
    edge = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    assert 0.5 * np.linalg.norm(edge, axis=1).sum() > 0
