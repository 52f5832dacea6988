"""rbvk.bake.opacity on the host: per-triangle presence of constant and textured
opacity, the GPU records of opacity textures, and per-texel presence against the
analytic coverage of a stripe texture."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pxr")
pytest.importorskip("OpenImageIO")

from tests.materials.opacity_scenes import FLOOR, card_mesh, checker_alpha, rgba_alpha
from tests.materials.scenes import plain_mesh, stage, write_image


def load(path):
    from rbvk.bake.opacity import surface_presence
    from rbvk.usd_io.common import open_stage
    from rbvk.usd_io.materials import load_materials
    from rbvk.usd_io.mesh import load_triangles

    st, _ = open_stage(path)
    meshes = load_triangles(st)
    warnings: list[str] = []
    presence, textured = surface_presence(meshes, load_materials(st, meshes.prim_paths), st, warnings)
    return meshes, presence, textured, warnings


def test_presence_per_triangle_and_records(tmp_path):
    from rbvk.bake.opacity import pack_opacity

    write_image(tmp_path / "leaf.exr", rgba_alpha(checker_alpha()))
    src = stage(tmp_path / "s.usda", plain_mesh("Floor", FLOOR),
                card_mesh("Card", "leaf.exr", "a", "            float inputs:opacityThreshold = 0.5\n"))
    meshes, presence, textured, warnings = load(src)
    assert not warnings
    card = meshes.tri_prim == 1
    np.testing.assert_array_equal(presence[~card], 1.0)
    np.testing.assert_allclose(presence[card], 7 / 16)  # cells kept of the checker
    (t,) = textured
    assert t.texture.color_space == "raw" and t.texture.output == "a" and t.threshold == 0.5
    packed = pack_opacity(textured, len(meshes.triangles))
    assert list(packed.triangles["texture"]) == [-1 if not c else 0 for c in card]
    np.testing.assert_allclose(packed.triangles["threshold"][card], 0.5)
    # corner st rows: s = x + 0.5, t = z + 0.5 on the card
    tris = meshes.triangles[card]
    for k in range(3):
        np.testing.assert_allclose(packed.triangles[f"st{k}"][card], tris[:, k][:, [0, 2]] + 0.5, atol=1e-6)
    assert packed.texels.shape == (64, 4) and packed.textures["channel"][0] == 3


def test_an_opaque_scene_has_no_presence(tmp_path):
    src = stage(tmp_path / "s.usda", plain_mesh("Floor", FLOOR))
    _, presence, textured, _ = load(src)
    assert presence is None and textured == []


def test_texel_presence_is_the_covered_fraction_of_each_footprint(tmp_path):
    """Stripes of opacity 0.2 .. 0.8 along s (no threshold): a texel inside stripe k has
    presence alpha_k; one straddling a stripe edge the mix of the two weighted by the
    part of its footprint on each side (to the sub-sample grid's resolution); with a
    threshold of 0.5 the presence is the part over the threshold."""
    from rbvk.bake.atlas import build_atlas, texel_points
    from rbvk.bake.opacity import texel_presence

    stripes = np.array([0.2, 0.4, 0.6, 0.8])
    write_image(tmp_path / "stripes.exr", np.repeat(stripes, 4)[None, :, None].repeat(4, axis=0))
    for threshold in ("", "            float inputs:opacityThreshold = 0.5\n"):
        src = stage(tmp_path / "s.usda", card_mesh("Card", "stripes.exr", "r", threshold, wrap="clamp"))
        meshes, presence, textured, _ = load(src)
        texel = 0.07  # not a divisor of a stripe: many texels straddle an edge
        atlas = build_atlas(meshes.triangles, meshes.tri_prim, texel_size=texel)
        got = texel_presence(atlas, presence, textured)
        p = texel_points(atlas, meshes.triangles).reshape(atlas.height, atlas.width, 2, 4)[..., 0, :3]
        s = p[..., 0] + 0.5
        value = np.where(stripes >= 0.5, 1.0, 0.0) if threshold else stripes
        # the footprint along s: [s - h, s + h] (for an axis-aligned chart; a rotated one
        # changes only texels whose footprint crosses an edge)
        side = float(np.sqrt(atlas.texel_area.max()))  # the atlas's own texel size
        h = side / 2
        want = np.zeros(s.shape)
        for k in range(4):
            lo, hi = k / 4, (k + 1) / 4
            want += value[k] * np.clip(np.minimum(s + h, hi) - np.maximum(s - h, lo), 0, None) / (2 * h)
        full = atlas.covered & (atlas.texel_area > 0.999 * side * side) & (np.abs(s - 0.5) < 0.5 - h)
        assert full.sum() > 100
        # texels whose footprint (any rotation) ends farther than the bilinear blend (half a
        # texture texel, 1/32) from every stripe edge: exactly that stripe's presence
        to_edge = np.abs(s * 4 - np.round(s * 4)) / 4
        inside = full & (to_edge > h * np.sqrt(2) + 1 / 32)
        assert inside.sum() > 30
        np.testing.assert_allclose(got[inside], want[inside], atol=1e-9)
        # across an edge: the box filter of the step, to the sub-sample grid (4 a side:
        # 1/8 of the jump at worst) and the blend's part inside the footprint
        jump = np.abs(np.diff(value)).max()
        edge = full & ~inside
        err = np.abs(got[edge] - want[edge])
        assert err.max() < 0.25 * jump and err.mean() < 0.06 * jump, (err.max(), err.mean())
