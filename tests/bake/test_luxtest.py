"""The bake's direct light on the public UsdLux test scenes against the spec's radiance
integrated independently (usd_io.light_field quadrature): within 1 % on the floor.

shared/scenes/luxtest (CC BY 4.0): a 10 m floor, a small angled quad above it and one
light per scene. Texels whose view of the light the quad could block (tested by numpy
segment casting against the quad's triangles) are left out; bounces are off, so the
floor receives direct light only.
"""
from __future__ import annotations

import numpy as np
import pytest

from tests.data_paths import LUXTEST as _LUXTEST

LUXTEST = _LUXTEST / "usd"

pytestmark = [pytest.mark.gpu, pytest.mark.skipif(not LUXTEST.exists(), reason=f"{LUXTEST} not present")]


def segments_blocked(p, q, tris) -> np.ndarray:
    """(P, Q) bool: does segment p_i -> q_j cross any triangle (Moller-Trumbore)."""
    d = q[None, :, None, :] - p[:, None, None, :]  # (P, Q, 1, 3)
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("pqtk,tk->pqt", h, e1)
    s = p[:, None, None, :] - a
    inv = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-12)
    u = np.einsum("pqtk,pqtk->pqt", np.broadcast_to(s, h.shape), h) * inv
    qv = np.cross(np.broadcast_to(s, h.shape), e1)
    v = np.einsum("pqtk,pqtk->pqt", np.broadcast_to(d, qv.shape), qv) * inv
    t = np.einsum("pqtk,tk->pqt", qv, e2) * inv
    hit = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6) & (t < 1 - 1e-6)
    return hit.any(axis=2)


def reference(light, point, normal):
    """Closed forms where they exist (unshaped rect: Lambert's polygon formula; unshaped
    sphere: the cap formula; distant), the spec's radiance integrated by quadrature
    otherwise (disk, cylinder, ShapingAPI through Shaping.factor)."""
    from rbvk.usd_io import light_field as lf

    exact = {"rect": lf.rect_irradiance_exact, "sphere": lf.sphere_irradiance_exact}
    if light.kind in exact and light.shaping is None:
        return exact[light.kind](light, point, normal)
    if light.kind == "distant":
        return lf.distant_irradiance_exact(light, normal)
    return lf.irradiance(light, point, normal, n=256)




# frame 1 of each scene is unshaped; cylinder 38: ShapingAPI focus 2.5 (emission ~ |cos|^2.5 off its axis)
@pytest.mark.parametrize("name, frame", [("rect", 1), ("disk", 1), ("sphere", 1), ("distant", 1), ("cylinder", 1),
                                         ("cylinder", 38)])
def test_floor_irradiance_matches_the_spec_within_one_percent(bake_device, name, frame):
    from rbvk.bake.atlas import build_atlas, texel_points
    from rbvk.bake.pipeline import load_scene
    from rbvk.bake.loop import bake_of
    from rbvk.usd_io.lights import load_lights

    device, commands = bake_device
    path = LUXTEST / f"{name}.usda"
    scene = load_scene(path, float(frame))
    lights = load_lights(str(path), float(frame))
    assert len(lights) == 1 and (lights[0].shaping is None) == (frame == 1), "frame 1 must be unshaped"
    atlas = build_atlas(scene.triangles, scene.groups, 0.1)
    r = bake_of(device, commands, scene.triangles, scene.albedo, scene.emission, atlas, 2, 0, 512, 0, scene.dome,
             tuple(scene.distant), tuple(scene.area), target_error=0.002)
    pts = texel_points(atlas, scene.triangles).reshape(atlas.height, atlas.width, 2, 4)
    owner = scene.groups[np.maximum(atlas.texel_triangle, 0)]
    floor = atlas.covered & (owner == 0) & (atlas.texel_area > 0.99 * 0.01)
    idx = np.argwhere(floor)
    idx = idx[np.random.default_rng(0).choice(len(idx), 300, replace=False)]
    p = pts[idx[:, 0], idx[:, 1], 0, :3]
    light = lights[0]
    if scene.area:  # enough light samples that a texel the quad shades by 1 % is caught
        q = scene.area[0].sample(np.random.default_rng(1).uniform(size=(1024, 2)))[0]
    else:  # distant: a far point towards the light
        q = p.mean(axis=0) + 1e3 * -light.axis[None]
    blockers = scene.triangles[scene.groups != 0]
    if name == "distant":
        clear = ~segments_blocked(p, q, blockers)[:, 0] & ~segments_blocked(p, p - 1e3 * light.axis, blockers).any(1)
    else:
        clear = np.concatenate([~segments_blocked(p[i:i + 8], q, blockers).any(axis=1) for i in range(0, len(p), 8)])
    assert clear.sum() > 200
    got = r.irradiance[idx[clear, 0], idx[clear, 1]]
    want = np.array([reference(light, x, [0, 1, 0]) for x in p[clear]])
    lit = want[:, 0] > 1e-3 * want[:, 0].max()
    np.testing.assert_allclose(got[lit], want[lit], rtol=0.01)
