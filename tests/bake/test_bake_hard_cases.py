"""Hard cases for the bake: a thin wall between a lit and an unlit room, geometry far
from the origin."""
from __future__ import annotations

import numpy as np
import pytest

from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu


def box(lo, hi, inward: bool):
    """The 12 triangles of an axis-aligned box; normals inward or outward."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    s = hi - lo
    x, y, z = np.diag(s)
    faces = [quad(lo, y, x), quad(lo + z, x, y), quad(lo, z, y), quad(lo + x, y, z), quad(lo, x, z), quad(lo + y, z, x)]
    tris = np.concatenate(faces)  # outward as written
    return tris[:, [0, 2, 1]] if inward else tris




def two_rooms(offset=np.zeros(3)):
    """Rooms A (x in [-2, 0]) and B (x in [0.02, 2]), 2 m high and deep, each a closed
    inward box, separated by a solid 2 cm wall (the gap between them, closed by the
    rooms' own walls); a 0.5 m RectLight under A's ceiling."""
    a = box([-2, 0, -1], [0, 2, 1], inward=True) + offset
    b = box([0.02, 0, -1], [2, 2, 1], inward=True) + offset
    return a, b


def test_no_light_leaks_through_a_2cm_wall(bake_device):
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.loop import bake_of
    from tests.gpu.test_bake_transport import rect_samples

    device, commands = bake_device
    a, b = two_rooms()
    tris = np.concatenate([a, b])
    groups = np.repeat(np.arange(len(tris) // 2), 2)
    atlas = build_atlas(tris, groups, texel_size=0.1)
    corner = np.array([-1.25, 1.95, -0.25])
    light = rect_samples(corner, [0.5, 0, 0], [0, 0, 0.5], [0, -1, 0], [20.0] * 3)
    albedo = np.full((len(tris), 3), 0.7)
    r = bake_of(device, commands, tris, albedo, np.zeros((len(tris), 3)), atlas, directions=256, bounces=3,
             resolution=256, area_lights=(light,), target_error=0.05)
    in_a = atlas.covered & (atlas.texel_triangle < len(a)) & (atlas.texel_triangle >= 0)
    in_b = atlas.covered & (atlas.texel_triangle >= len(a))
    lit, dark = r.irradiance[in_a].mean(), r.irradiance[in_b].mean()
    assert lit > 1.0
    # leak: light in the closed room B relative to room A; no path exists
    assert dark / lit < 1e-4, (dark, lit)


def test_bake_far_from_the_origin_matches_the_bake_at_the_origin(bake_device):
    """10 km away the same furnace-like room bakes to the same irradiance (the bundles
    and the shadow maps work centre-relative)."""
    from rbvk.bake.atlas import build_atlas
    from rbvk.bake.loop import bake_of
    from tests.gpu.test_bake_transport import rect_samples

    device, commands = bake_device
    results = []
    for offset in (np.zeros(3), np.array([1e4, 0, -1e4])):
        room, _ = two_rooms(offset)
        groups = np.repeat(np.arange(len(room) // 2), 2)
        atlas = build_atlas(room, groups, texel_size=0.1)
        light = rect_samples(np.array([-1.25, 1.95, -0.25]) + offset, [0.5, 0, 0], [0, 0, 0.5], [0, -1, 0],
                             [20.0] * 3)
        r = bake_of(device, commands, room, np.full((len(room), 3), 0.5), np.zeros((len(room), 3)), atlas,
                 directions=128, bounces=1, resolution=128, area_lights=(light,), target_error=0.03)
        results.append(r.irradiance[atlas.covered].mean())
    assert results[0] > 0
    assert abs(results[1] / results[0] - 1) < 0.02, results
