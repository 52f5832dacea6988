"""The area lights' shadows against numpy ray casting of the same light samples
(tests/reference/visibility.py): the bake's explicit sampling (solver._area_light, which
picks the shadow maps' size and tests visibility) at chosen receiver points of hard
cases, a box standing on a floor (its front face's bottom texels, the floor's contact
line, the penumbra band) and a room's wall, floor and ceiling joins. Same samples, same
points: the difference is the shadows' error alone."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from tests.bake.test_bake_hard_cases import box
from tests.gpu.test_bake_transport import quad

pytestmark = pytest.mark.gpu

TEXEL = 0.02  # the light-map texel of these receivers (m)


def direct_light(bake_device, triangles, receivers, normals, corner, e0, e1, radiance=5.0, batch=32):
    """(baked, numpy) irradiance (n,) at receivers (n, 3) with unit normals (n, 3) from a
    parallelogram light facing -y, one round of 2 x `batch` samples (REPLICATES sets), and
    the points' visible fractions (n,)."""
    from rbvk.bake.solver import REPLICATES, AreaSource, _area_light
    from rbvk.bundle.geometry import BundleGeometry
    from tests.reference.visibility import area_light_irradiance

    device, commands = bake_device
    drawn = []
    normal = np.array([0.0, -1.0, 0.0])

    def draw(uv):
        pts = np.asarray(corner) + uv[:, :1] * np.asarray(e0) + uv[:, 1:] * np.asarray(e1)
        drawn.append(pts)
        return pts, np.broadcast_to(normal, pts.shape).copy()

    area = float(np.linalg.norm(np.cross(e0, e1)))
    light = AreaSource(draw, np.full(3, radiance * area), batch=batch)
    n = len(receivers)
    atlas = SimpleNamespace(covered=np.ones((1, n), bool), texel_area=np.full((1, n), TEXEL ** 2), height=1, width=n)
    with BundleGeometry(device, commands, triangles) as geometry:
        points = np.zeros((n, 2, 4), np.float32)
        points[:, 0, :3] = receivers - geometry.center
        points[:, 1, :3], points[:, 1, 3] = normals, 1.0
        e = _area_light(device, commands, geometry, atlas, points, (light,), 10.0, np.random.default_rng(0))[0]
    samples = np.concatenate(drawn[-REPLICATES:])  # the round's replicates (earlier draws: the pass's own set-up)
    want, seen = area_light_irradiance(receivers, normals, samples, np.broadcast_to(normal, samples.shape),
                                       np.full((len(samples), 3), radiance * area), len(samples), triangles)
    return e.reshape(n, 3)[:, 0], want[:, 0], seen


def box_on_floor():
    """A 2 x 2 m floor (y = 0) and a closed 0.4 m box on it, its front face at z = 0.2,
    under a 0.6 x 0.4 m light 1.2 m up and 0.3 m in front of it (a penumbra on the floor
    behind and beside the box, light on the box's front face)."""
    floor = quad([-1, 0, -1], [0, 0, 2], [2, 0, 0])
    cube = box([-0.2, 0, -0.2], [0.2, 0.4, 0.2], inward=False)
    light = ([-0.3, 1.2, 0.3], [0.6, 0, 0], [0, 0, 0.4])
    return np.concatenate([floor, cube]), light


def test_no_light_leaks_into_the_bottom_texels_of_a_box_standing_on_a_floor(bake_device):
    """Points of the box's lit front face in its bottom two texels (a quarter texel to two
    texels up), where it meets the floor: each gets the ray-cast irradiance within 1 %
    (nothing stands between them and the light: a bias that lifts the point off its face
    must not find the floor)."""
    tris, light = box_on_floor()
    x = np.linspace(-0.18, 0.18, 13)
    h = np.array([0.25, 0.5, 1.0, 1.5, 2.0]) * TEXEL
    xs, hs = np.meshgrid(x, h)
    pts = np.stack([xs.ravel(), hs.ravel(), np.full(xs.size, 0.2)], 1)
    normals = np.broadcast_to([0.0, 0.0, 1.0], pts.shape)
    got, want, _ = direct_light(bake_device, tris, pts, normals, *light)
    assert want.min() > 0
    np.testing.assert_allclose(got, want, rtol=0.01)


def test_the_floor_contact_line_of_a_box_is_neither_dark_nor_bright(bake_device):
    """Floor points a quarter texel to two texels outside the box's four sides, along
    them: each within 2 % of the ray-cast irradiance (plus 0.5 % of the unshadowed floor's
    mean, for points in deep shadow), and the mean of each side within 0.2 % of it
    (before: up to 4.5 % of it off at single points)."""
    tris, light = box_on_floor()
    along = np.linspace(-0.18, 0.18, 10)
    pts, side = [], []
    for k, (axis, sign) in enumerate(((0, 1), (0, -1), (2, 1), (2, -1))):
        for off in np.array([0.25, 0.5, 1.0, 2.0]) * TEXEL:
            p = np.zeros((len(along), 3))
            p[:, axis] = sign * (0.2 + off)
            p[:, 2 - axis] = along
            pts.append(p)
            side += [k] * len(along)
    pts, side = np.concatenate(pts), np.array(side)
    normals = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    got, want, _ = direct_light(bake_device, tris, pts, normals, *light)
    scale = want.max()
    assert np.all(np.abs(got - want) <= 0.02 * want + 0.005 * scale), np.max(np.abs(got - want) / scale)
    for k in range(4):
        m = side == k
        assert abs(got[m].mean() - want[m].mean()) < 0.002 * scale, (k, got[m].mean(), want[m].mean())


def test_a_penumbra_on_a_floor_matches_ray_casting_per_texel(bake_device):
    """A texel grid over the floor around the box: in the penumbra band (0 < visible
    fraction < 1) the texels within 0.5 % of the brightest texel of the ray-cast answer
    but for at most 1 in 200 within one sample's share (a ray through the box's edge
    whose cube-map texel holds the edge's other face: 1 of 64 samples, 1.6 %), and the
    band's mean within 0.1 %; in the open the answer itself (before: up to 3.0 % and the
    band 2.3 % bright, from the shadow maps' bias)."""
    tris, light = box_on_floor()
    g = np.arange(-0.6, 0.6, TEXEL) + TEXEL / 2
    xs, zs = np.meshgrid(g, g)
    keep = (np.abs(xs) > 0.2 + TEXEL / 4) | (np.abs(zs) > 0.2 + TEXEL / 4)
    pts = np.stack([xs[keep], np.zeros(keep.sum()), zs[keep]], 1)
    normals = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    got, want, seen = direct_light(bake_device, tris, pts, normals, *light)
    band = (seen > 0) & (seen < 1)
    assert band.sum() > 200, band.sum()
    err = np.abs(got - want) / want.max()
    assert (err[band] > 0.005).mean() <= 1 / 200 and err[band].max() < 1.1 / 64, (np.sort(err[band])[-5:])
    assert abs(got[band].mean() / want[band].mean() - 1) < 0.001, (got[band].mean(), want[band].mean())
    np.testing.assert_allclose(got[seen == 1], want[seen == 1], rtol=1e-3)


def test_wall_floor_and_ceiling_joins_of_a_room_have_no_lines(bake_device):
    """A closed 2 m room (inward faces) with a light 5 mm under its ceiling: points on the
    walls a quarter texel to two texels from the floor and ceiling joins, and on the floor
    and ceiling as near the walls, each within 1 % of the ray-cast irradiance."""
    room = box([-1, 0, -1], [1, 2, 1], inward=True)
    light = ([-0.25, 1.995, -0.2], [0.5, 0, 0], [0, 0, 0.4])
    offs = np.array([0.25, 0.5, 1.0, 2.0]) * TEXEL
    along = np.linspace(-0.8, 0.8, 9)
    pts, normals = [], []
    for off in offs:
        for y in (off, 2 - off):  # the wall x = -1 near its floor and ceiling joins, the wall z = 1 too
            pts += [np.stack([np.full(9, -1.0), np.full(9, y), along], 1), np.stack([along, np.full(9, y), np.full(9, 1.0)], 1)]
            normals += [np.tile([1.0, 0, 0], (9, 1)), np.tile([0, 0, -1.0], (9, 1))]
        pts.append(np.stack([np.full(9, -1 + off), np.zeros(9), along], 1))  # the floor beside the wall x = -1
        normals.append(np.tile([0, 1.0, 0], (9, 1)))
    pts, normals = np.concatenate(pts), np.concatenate(normals)
    got, want, _ = direct_light(bake_device, room, pts, normals, *light)
    lit = want > 0
    assert lit.sum() > 0.7 * len(want)
    np.testing.assert_allclose(got, want, rtol=0.01, atol=1e-3 * want.max())


def test_shadow_maps_refused_memory_are_drawn_smaller_and_still_right(bake_device, monkeypatch, caplog):
    """Device memory that refuses the rule's shadow maps (RBVK_MEMORY_LIMIT) but holds maps
    of half the edge: the pass is made again at half the edge, with a warning, and the
    penumbra on the floor still matches ray casting; memory that holds not even MIN_FACE
    maps is OutOfDeviceMemory (the bake's sectors take it from there), nothing left
    allocated."""
    import rbvk.passes.area_light as area_light
    from rbvk.vk.errors import OutOfDeviceMemory
    from rbvk.vk.memory import Allocation

    faces = []
    made = area_light.AreaLightPass

    def recording(*args, face, **kwargs):
        faces.append(face)
        return made(*args, face=face, **kwargs)

    monkeypatch.setattr(area_light, "AreaLightPass", recording)
    tris, light = box_on_floor()
    g = np.arange(-0.6, 0.6, 2 * TEXEL) + TEXEL
    xs, zs = np.meshgrid(g, g)
    keep = (np.abs(xs) > 0.2 + TEXEL / 4) | (np.abs(zs) > 0.2 + TEXEL / 4)
    pts = np.stack([xs[keep], np.zeros(keep.sum()), zs[keep]], 1)
    normals = np.broadcast_to([0.0, 1.0, 0.0], pts.shape)
    start = Allocation.live_bytes
    Allocation.reset_peak()
    direct_light(bake_device, tris, pts, normals, *light)
    need, (face,) = Allocation.peak_bytes - start, faces
    assert face // 2 // 8 * 8 >= area_light.MIN_FACE, face

    faces.clear()
    maps = 2 * 6 * 4  # bytes a face texel: depth and ids, six faces
    monkeypatch.setenv("RBVK_MEMORY_LIMIT", str(start + need - maps * face * face // 2))
    with caplog.at_level("WARNING", logger="rbvk.bake"):
        got, want, seen = direct_light(bake_device, tris, pts, normals, *light)
    assert faces == [face, face // 2 // 8 * 8], faces
    assert any("shadow-map faces" in r.message and f"drawing them at {faces[1]}^2" in r.message
               for r in caplog.records), caplog.text
    band = (seen > 0) & (seen < 1)
    assert band.sum() > 20, band.sum()
    assert abs(got[band].mean() / want[band].mean() - 1) < 0.002, (got[band].mean(), want[band].mean())
    np.testing.assert_allclose(got[seen == 1], want[seen == 1], rtol=1e-3)

    faces.clear()
    monkeypatch.setenv("RBVK_MEMORY_LIMIT", str(start + need - maps * (face * face - 32 * 32)))
    with pytest.raises(OutOfDeviceMemory):
        direct_light(bake_device, tris, pts, normals, *light)
    assert faces[0] == face and min(faces) >= area_light.MIN_FACE and len(faces) >= 2, faces
    assert Allocation.live_bytes == start
