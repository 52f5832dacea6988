"""The area lights' shadow-map face size from the receivers' footprint
(rbvk.passes.area_light.footprint_face): a shadow-map texel no larger than a light-map
texel at the farthest receiver, within the memory cap and the device's limits; and the
triangles' edge adjacency its lookup also tests (edge_adjacency)."""
from __future__ import annotations

from types import SimpleNamespace

from rbvk.passes.area_light import MAX_FACE, MIN_FACE, footprint_face


def test_a_shadow_map_texel_is_at_most_a_light_map_texel_at_the_farthest_receiver():
    for texel, reach in ((0.027, 2.6), (0.01, 3.0), (0.02, 1.0)):
        face = footprint_face(texel, reach)
        assert 2 * reach / face <= texel < 2 * reach / (face - 8), (texel, reach, face)
        assert face % 8 == 0


def test_small_footprints_pay_for_small_maps_and_large_ones_are_capped():
    assert footprint_face(1.0, 0.5) == MIN_FACE
    assert footprint_face(1e-4, 100.0) == MAX_FACE
    small = SimpleNamespace(limits={"maxImageDimension2D": 1200, "maxFramebufferWidth": 4096})
    assert footprint_face(1e-4, 100.0, small) == 200


def test_scenes_with_non_opaque_surfaces_keep_the_fixed_face_at_least():
    from rbvk.passes.area_light import FACE

    assert footprint_face(1.0, 0.5, least=FACE) == FACE
    assert footprint_face(1e-4, 100.0, least=FACE) == MAX_FACE


def test_edge_adjacency_of_a_closed_box_is_symmetric_and_complete():
    """Every edge of a closed box has one triangle across it, which has this one back."""
    import numpy as np

    from rbvk.passes.area_light import edge_adjacency
    from tests.bake.test_bake_hard_cases import box
    from tests.gpu.test_bake_transport import quad

    adj = edge_adjacency(box([0, 0, 0], [1, 2, 3], inward=False))
    for t in range(12):
        for e in range(3):
            assert adj[t, e] > 0 and t + 1 in adj[adj[t, e] - 1, :3]
    np.testing.assert_array_equal(edge_adjacency(quad([0, 0, 0], [1, 0, 0], [0, 0, 1]))[:, :3], [[0, 0, 2], [1, 0, 0]])
    assert edge_adjacency(np.zeros((0, 3, 3))).shape == (0, 4)
