"""The dynamic renderer's G-buffer through the tessellation stages, against numpy:
Phong-tessellated positions vs a ray cast of the Phong surface (written out in numpy,
with the octahedron's analytic smooth normals), displaced positions, depth and normals vs
the analytic height field, and no tessellation pipeline where no mesh asks for it."""
from __future__ import annotations

import numpy as np
import pytest

from tests.bake.displaced_stage import displaced_stage
from tests.gpu.displaced_scenes import sinusoid_map
from tests.render import scenes
from tests.render.frames import render
from tests.render.rays import first_hit, pixel_rays
from tests.render.tessellated_scenes import (CENTRE, FACES, OCTAHEDRON, facing, floor_distances, floor_slope,
                                             gbuffer_distances, octahedron, phong_mesh, ray_distances)

pytestmark = pytest.mark.gpu


def test_phong_tessellated_gbuffer_positions_lie_on_the_phong_surface(device, commands, tmp_path):
    """A flat octahedron marked rbvk:tessellation = "phong" is drawn as its Phong surface
    (alpha 0.75): each pixel's G-buffer point is where its ray meets the numpy Phong
    surface, within the flat micro-triangles' own error along the ray: a quadratic patch's
    interpolation error over micro-triangles 1/level the size is at most 4/3 of its
    deviation from the flat face over level^2 (the circumradius of an equilateral
    micro-triangle against its half edge), at the level the renderer chose, which keeps
    it within a pixel; the flat faces are ~0.2 m away."""
    w = h = 48
    path = scenes.write_stage(tmp_path / "phong.usda", scenes.material("Grey"), octahedron("phong"),
                              scenes.distant_light(3.0, (-90, 0, 0)), scenes.camera_down())
    [f] = render(device, commands, path, w, h)
    assert f.tess_level is not None and f.tess_level >= 2 and not f.warnings
    origins, dirs = pixel_rays(f.world_to_clip, w, h)
    fine, deviation = phong_mesh(0.75, 32)
    expected = ray_distances(origins, dirs, fine)
    flat = ray_distances(origins, dirs, np.array([OCTAHEDRON[list(t)] for t in FACES]) + CENTRE)
    got, hit = gbuffer_distances(f.position, f.centre, origins, dirs)
    ref_hit = np.isfinite(expected)
    edge = scenes.near_edge(ref_hit.reshape(h, w), 1).reshape(-1)
    assert np.array_equal(hit[~edge], ref_hit[~edge])
    cos = facing(origins, dirs, expected, ref_hit, w, h)
    inside = ref_hit & hit & ~scenes.near_edge(ref_hit.reshape(h, w), 2).reshape(-1) & (cos > 0.5)
    assert inside.sum() > 300
    chord = deviation / f.tess_level ** 2 + deviation / 32 ** 2
    error = np.abs(got[inside] - expected[inside])
    assert np.all(error <= 4 / 3 * chord / cos[inside] + 1e-4), (error.max(), chord)
    pixel = 2 * 1.0 / (np.linalg.norm(f.world_to_clip[1, :3]) * h)  # at the top corner, 1 m from the eye
    assert deviation / f.tess_level ** 2 <= pixel
    assert np.abs(flat[inside] - expected[inside]).max() > 0.1  # the test tells curved from flat


def test_displaced_gbuffer_depth_and_normals_follow_the_height_field(device, commands, tmp_path):
    """The displaced floor of tests/bake/displaced_stage seen from above: each pixel
    ray's distance to its G-buffer point vs the numpy intersection of the ray with the
    analytic height field, within the micro-triangles' chord error (a micro-edge is at
    most a pixel: edge^2 / 8 times the curvature); normals vs the field's gradient."""
    w = h = 48
    scale = 0.1
    path = displaced_stage(tmp_path, sinusoid_map(256, 2), scale)
    [f] = render(device, commands, path, w, h, camera="/World/Camera")
    assert f.tess_level is not None and not f.warnings
    origins, dirs = pixel_rays(f.world_to_clip, w, h)
    expected = floor_distances(origins, dirs, scale)
    point = origins + expected[:, None] * dirs
    inside = (np.abs(point[:, 0]) < 0.97) & (np.abs(point[:, 2]) < 0.97)
    got, hit = gbuffer_distances(f.position, f.centre, origins, dirs)
    assert hit[inside].all()
    pixel = 2 * 2.0 / (np.linalg.norm(f.world_to_clip[1, :3]) * h)  # at the nearest corner's distance, ~2 m
    chord = (pixel ** 2 / 8) * scale * 0.5 * (2 * np.pi) ** 2
    error = np.abs(got - expected)[inside]
    assert error.max() <= 2 * chord / np.abs(dirs[inside, 1]).min() + 2e-4, (error.max(), chord)
    flat = np.abs(-origins[:, 1] / dirs[:, 1] - expected)[inside]
    assert flat.max() > 0.09  # the flat floor would be off by up to the full height
    slope = floor_slope(point[:, 0], scale)
    normal = np.stack([-slope, np.ones_like(slope), np.zeros_like(slope)], axis=1)
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    np.testing.assert_allclose(f.normal[..., :3].reshape(-1, 3)[inside], normal[inside], atol=0.03)


def test_only_scenes_with_tessellated_meshes_build_the_tessellation_pipeline(device, commands, tmp_path):
    """The ground alone, a flat octahedron, and the displaced floor with --tessellation off
    build no tessellation pipeline; the octahedron with `phong` (or the override) does."""
    light = scenes.distant_light(3.0, (-90, 0, 0))
    plain = scenes.write_stage(tmp_path / "plain.usda", scenes.material("Grey"), scenes.ground(), light,
                               scenes.camera_down())
    flat = scenes.write_stage(tmp_path / "flat.usda", scenes.material("Grey"), octahedron(None), light,
                              scenes.camera_down())
    ball = scenes.write_stage(tmp_path / "ball.usda", scenes.material("Grey"), octahedron("phong"), light,
                              scenes.camera_down())
    assert render(device, commands, plain, 16, 16)[0].tess_level is None
    assert render(device, commands, flat, 16, 16)[0].tess_level is None
    assert render(device, commands, displaced_stage(tmp_path, sinusoid_map(16, 1), 0.1), 16, 16,
                  camera="/World/Camera", tessellation="off")[0].tess_level is None
    assert render(device, commands, ball, 16, 16, tessellation="off")[0].tess_level is None
    assert render(device, commands, ball, 16, 16)[0].tess_level is not None
    assert render(device, commands, flat, 16, 16, tessellation="phong")[0].tess_level is not None


@pytest.mark.parametrize("light", ["distant", "sphere"])
def test_tessellated_meshes_cast_the_shadow_of_their_shaded_surface(device, commands, tmp_path, light):
    """The Phong octahedron over the ground: ground pixels are dark exactly where a numpy
    ray towards the light meets the numpy Phong surface (shadow-map texel edges left out),
    which differs from the flat octahedron's shadow; the ball's own pixels facing the light
    are lit where numpy finds nothing in the way (no self-shadowing from a shadow-casting
    surface unlike the shaded one)."""
    from rbvk.usd_io.lights import load_lights

    w = h = 128
    piece = (scenes.distant_light(2.0, (-90.0 + 50.0, 30.0, 0)) if light == "distant"
             else scenes.sphere_light(40.0, 0.01, (1.2, 2.6, 0.9)))
    path = scenes.write_stage(tmp_path / "s.usda", scenes.material("Grey"), scenes.ground(), octahedron("phong"),
                              piece, scenes.camera_down(3.5))
    [f] = render(device, commands, path, w, h)
    assert f.tess_level is not None
    world = f.position[..., :3].reshape(-1, 3).astype(np.float64) + f.centre
    hit = f.position[..., 3].reshape(-1) > 0
    if light == "distant":
        [sun] = load_lights(str(path))
        towards = np.broadcast_to(-sun.axis, world.shape)
        t_max = np.inf
    else:
        towards, t_max = np.array([1.2, 2.6, 0.9]) - world, 1.0
    ground = hit & (np.abs(world[:, 1]) < 1e-4)
    p = world[ground] + [0.0, 1e-6, 0.0]

    def shadowed(triangles):
        out = np.zeros(len(world), bool)
        t = np.concatenate([first_hit(p[k:k + 256], towards[ground][k:k + 256], triangles, t_max=t_max)
                            for k in range(0, len(p), 256)])
        out[ground] = np.isfinite(t)
        return out

    shadow = shadowed(phong_mesh(0.75, 16)[0])
    flat = shadowed(np.array([OCTAHEDRON[list(t)] for t in FACES]) + CENTRE)
    keep = ~scenes.near_edge(shadow.reshape(h, w)).reshape(-1)
    lit = ground & ~shadow
    assert shadow[keep].sum() > 50 and lit[keep].sum() > 100, "the scene must show both"
    assert (shadow != flat)[keep].sum() > 10, "the Phong and flat shadows must differ here"
    dark = f.radiance[..., 0].reshape(-1) <= 1e-6
    assert not dark[lit & keep].any(), f"{(dark & lit & keep).sum()} lit ground pixels shadowed"
    assert dark[shadow & keep].all(), f"{(~dark & shadow & keep).sum()} shadowed ground pixels lit"
    # The ball's own pixels facing the light: lit wherever a numpy ray from 3 cm towards
    # the light (beyond the micro-triangles' 2 cm chord error) misses the Phong surface (the
    # Phong octahedron is not convex: it does shadow parts of itself, and those may be dark)
    ball = hit & ~ground & (np.einsum("ni,ni->n", f.normal[..., :3].reshape(-1, 3),
                                      towards / np.linalg.norm(towards, axis=1, keepdims=True)) > 0.2)
    start = world[ball] + 0.03 * towards[ball] / np.linalg.norm(towards[ball], axis=1, keepdims=True)
    fine = phong_mesh(0.75, 32)[0]
    blocked = np.concatenate([first_hit(start[k:k + 128], towards[ball][k:k + 128], fine, t_max=t_max)
                              for k in range(0, len(start), 128)])
    free = np.zeros(len(world), bool)
    free[ball] = ~np.isfinite(blocked)
    assert free.sum() > 1000 and not dark[free].any(), f"{(dark & free).sum()} ball pixels wrongly self-shadowed"


def test_a_moving_tessellated_mesh_has_the_motion_of_its_surface_points(device, commands, tmp_path):
    """The Phong octahedron translated by 0.3 m (and turned 30 degrees about y) between
    two time samples: each of its G-buffer pixels' previous position (motion target) is
    the same point of the previous frame's Phong surface, the current one moved back by
    the inverse motion (the previous frame's patch is tessellated with its own normals)."""
    from rbvk.render.dynamic import DynamicRenderer, RenderOptions, frame_lights, frame_view
    from rbvk.render.dynamic_scene import load_dynamic_scene

    ball = octahedron("phong").replace(
        "double3 xformOp:translate = (0, 1, 0)",
        "double3 xformOp:translate.timeSamples = { 0: (0, 1, 0), 1: (0.3, 1, 0) }\n"
        "    float xformOp:rotateY.timeSamples = { 0: 0, 1: 30 }").replace(
        'xformOpOrder = ["xformOp:translate"]', 'xformOpOrder = ["xformOp:translate", "xformOp:rotateY"]')
    path = scenes.write_stage(tmp_path / "m.usda", scenes.material("Grey"), ball, scenes.distant_light(3.0),
                              scenes.camera_down(), time_range=(0, 1))
    opts = RenderOptions(48, 48, estimator="direct")
    scene = load_dynamic_scene(path, 0.0)
    renderer = DynamicRenderer(device, commands, scene, opts)
    try:
        for t in (0.0, 1.0):
            if scene.set_time(t):
                renderer.update_scene()
            renderer.render(frame_view(scene, opts, t, set()), frame_lights(scene, opts, renderer))
        position = renderer.gbuffer.position.read(commands).reshape(-1, 4).astype(np.float64)
        motion = renderer.gbuffer.motion.read(commands).reshape(-1, 4).astype(np.float64)
        assert renderer.gbuffer_pass.tess_level is not None
    finally:
        renderer.destroy()
    hit = position[:, 3] > 0
    assert hit.sum() > 300
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    rot = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])  # rotateY(30) for column vectors
    now = position[hit, :3] + scene.centre - [0.3, 1.0, 0.0]  # in the ball's frame at t = 1
    before = now @ rot + [0.0, 1.0, 0.0]  # rot^T applied: the same local point at t = 0
    np.testing.assert_allclose(motion[hit, :3] + scene.centre, before, atol=2e-5)
    assert np.abs(motion[hit, :3] - position[hit, :3]).max() > 0.3
