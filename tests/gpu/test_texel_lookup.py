"""The deposit passes' light-map lookup (glsl/include/lightmap.glsl `texel_cell_of`, over
rbvk.passes.radiance_exchange.texel_planes): every fragment of a bundle deposits into the
texel under its hit point, and only where that texel's sub-cell is not cut off, against
numpy ray casting and float64 barycentrics of the triangles' light-map UVs."""
from __future__ import annotations

import numpy as np
import pytest

from rbvk.bake.atlas import build_atlas
from rbvk.layouts import CONSTANTS
from tests.reference.raycast import reference_bundle

pytestmark = pytest.mark.gpu

SUB = CONSTANTS["LIGHTMAP_SUPERSAMPLE"]
EDGE = 2e-3  # texels: a hit this close to a sub-cell's edge may fall either side in float32


def quad(corner, e0, e1):
    c, a, b = (np.asarray(v, float) for v in (corner, e0, e1))
    return np.array([[c, c + a, c + a + b], [c, c + a + b, c + b]])


def scene(direction) -> tuple[np.ndarray, np.ndarray]:
    """Three tilted quads that overlap along the bundle, each its own mesh (chart group),
    all facing the bundle: every fragment then receives (a front face from the one before
    it or the dome), so each deposits exactly once."""
    quads = [quad([-1, 0, -1], [2, 0.3, 0], [0, 0.2, 2]),
             quad([-0.6, 0.6, -0.7], [0.1, 0.1, 1.3], [1.2, 0.4, -0.2]),
             quad([-0.9, -0.5, 0.2], [1.5, -0.2, 0.1], [0.2, 0.9, 0.6])]
    tris = np.concatenate(quads)
    away = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]) @ direction > 0
    tris[away] = tris[away][:, ::-1]
    return tris, np.repeat(np.arange(len(quads)), 2)


def expected_cells(frame, triangles, atlas):
    """Per reference fragment: its texel, sub-cell and whether it lies clear of a sub-cell edge."""
    ref = reference_bundle(frame, triangles)
    centres = frame.pixel_centers()[ref.y, ref.x]
    hits = frame.from_frame(np.concatenate([centres, ref.depth[:, None]], axis=1))
    tri = triangles[ref.tri_id]
    e0, e1, ep = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], hits - tri[:, 0]
    gram = np.stack([np.stack([(e0 * e0).sum(1), (e0 * e1).sum(1)], 1),
                     np.stack([(e0 * e1).sum(1), (e1 * e1).sum(1)], 1)], 1)
    w = np.linalg.solve(gram, np.stack([(ep * e0).sum(1), (ep * e1).sum(1)], 1)[..., None])[..., 0]
    bary = np.concatenate([1 - w.sum(1, keepdims=True), w], axis=1)
    at = np.einsum("ni,nij->nj", bary, atlas.uvs[ref.tri_id]) * [atlas.width, atlas.height]
    fine = at * SUB
    clear = np.all(np.abs(fine - np.round(fine)) > EDGE * SUB, axis=1) & ~ref.ambiguous[ref.y, ref.x]
    texel = np.floor(at).astype(np.int64)
    sub = np.floor(fine).astype(np.int64) - SUB * texel
    return texel[:, 1] * atlas.width + texel[:, 0], sub[:, 1] * SUB + sub[:, 0], clear


def deposits(bake_device, triangles, atlas, direction, resolution, cut: np.ndarray) -> tuple[np.ndarray, object]:
    """(texels,) deposits of one bundle's exchange under a uniform dome, with `cut`
    (texels,) the bits of each texel's cut-off sub-cells; and the bundle's frame."""
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.passes.radiance_exchange import LightmapTarget, radiance_exchange

    device, commands = bake_device
    points = np.zeros((atlas.width * atlas.height, 2, 4), np.float32)
    points[:, 1, 2], points[:, 1, 3] = 1.0, 1.0 + cut  # every texel valid, its cut-off sub-cells in w's bits
    with BundleGeometry(device, commands, triangles) as geometry, \
            RayBundleTracer(device, geometry, resolution) as tracer:
        target = LightmapTarget(device, commands, tracer, atlas.uvs, atlas.width, atlas.height, (1.0, 1.0, 1.0),
                                points, count_samples=True)
        exchange = radiance_exchange(target)
        try:
            tracer.set_consumers([exchange])
            target.clear()
            tracer.trace_batch(np.asarray([direction]), np.zeros((1, 2)))
            tracer.set_consumers([])
            counts = target.read()[0, ..., 3].ravel()
            frame = tracer.frame
        finally:
            exchange.destroy()
            target.destroy()
    return counts, frame


@pytest.mark.parametrize("cut_share", [0.0, 0.4])
def test_each_fragment_deposits_into_the_texel_and_sub_cell_under_its_hit(bake_device, cut_share):
    direction = np.array([0.3, -1.0, 0.25]) / np.linalg.norm([0.3, -1.0, 0.25])
    triangles, groups = scene(direction)
    atlas = build_atlas(triangles, groups, texel_size=0.09)
    rng = np.random.default_rng(4)
    cells = rng.random((atlas.width * atlas.height, SUB * SUB)) < cut_share
    cut = (cells * (1 << np.arange(SUB * SUB))).sum(axis=1)
    got, frame = deposits(bake_device, triangles, atlas, direction, 96, cut)
    texel, cell, clear = expected_cells(frame, triangles, atlas)
    kept = ~cells[texel, cell]
    want = np.bincount(texel[kept], minlength=len(got))
    # texels holding a fragment near a sub-cell edge or a triangle edge may differ by it
    doubtful = np.zeros(len(got), bool)
    doubtful[texel[~clear]] = True
    assert (~clear).mean() < 0.1 and want[~doubtful].sum() > 2000
    np.testing.assert_array_equal(got[~doubtful], want[~doubtful])
    assert abs(got.sum() - want.sum()) <= (~clear).sum()
