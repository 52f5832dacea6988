"""Which meshes are Phong-tessellated: `rbvk:tessellation` / `rbvk:phongAlpha`, the CLI's
override, and the bake's one-shape rule (its shaders take one alpha and one height scale)."""
from __future__ import annotations

import numpy as np

from tests.render import scenes
from tests.render.tessellated_scenes import octahedron


def _load(path, mode="auto"):
    from rbvk.bake.displacement import load_displacement, load_tessellation
    from rbvk.usd_io.common import open_stage
    from rbvk.usd_io.materials import load_materials
    from rbvk.usd_io.mesh import load_triangles

    stage, _ = open_stage(path)
    meshes = load_triangles(stage)
    materials = load_materials(stage, meshes.prim_paths, None)
    bake_warnings, render_warnings = [], []
    return (load_displacement(stage, meshes, materials, None, bake_warnings), bake_warnings,
            load_tessellation(stage, meshes, materials, None, render_warnings, mode), render_warnings, meshes)


def _ball(name: str, attrs: str) -> str:
    return octahedron(None).replace('"Ball"', f'"{name}"').replace('subdivisionScheme = "none"',
                                                                   'subdivisionScheme = "none"' + attrs)


def test_one_phong_shape_is_baked_and_rendered(tmp_path):
    path = scenes.write_stage(tmp_path / "a.usda", scenes.material("Grey"), octahedron("phong"), scenes.ground())
    disp, bw, tess, rw, meshes = _load(path)
    ball = meshes.tri_prim == meshes.prim_paths.index("/Ball")
    assert not bw and not rw
    assert disp.phong_alpha == 0.75 and disp.scale == 0.0 and np.array_equal(disp.mask(len(ball)), ball)
    assert np.array_equal(tess.mask, ball) and np.all(tess.alpha[ball] == 0.75) and np.all(tess.scale == 0)
    corners = meshes.triangles[ball] - np.array([0.0, 1.0, 0.0])  # the octahedron's smooth normals are radial
    np.testing.assert_allclose(tess.normals[ball], corners / np.linalg.norm(corners, axis=2, keepdims=True),
                               atol=1e-12)


def test_two_phong_shapes_render_per_mesh_and_bake_flat_with_a_warning(tmp_path):
    a = _ball("A", '\n    uniform token rbvk:tessellation = "phong"')
    b = _ball("B", '\n    uniform token rbvk:tessellation = "phong"\n    float rbvk:phongAlpha = 0.5')
    path = scenes.write_stage(tmp_path / "b.usda", scenes.material("Grey"), a, b)
    disp, bw, tess, rw, meshes = _load(path)
    assert disp is None and len(bw) == 2 and all("bake keeps" in w for w in bw)
    assert sorted(set(tess.alpha)) == [0.5, 0.75] and tess.mask.all() and not rw


def test_unknown_tessellation_token_warns_and_the_override_wins(tmp_path):
    path = scenes.write_stage(tmp_path / "c.usda", scenes.material("Grey"),
                              _ball("C", '\n    uniform token rbvk:tessellation = "loop"'))
    disp, bw, tess, rw, _ = _load(path)
    assert disp is None and tess is None and any("'loop'" in w and "/C" in w for w in rw)
    assert _load(path, "phong")[2].mask.all()
    phong = scenes.write_stage(tmp_path / "d.usda", scenes.material("Grey"), octahedron("phong"))
    assert _load(phong, "off")[2] is None
