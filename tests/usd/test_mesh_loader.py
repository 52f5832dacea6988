"""usd_io.load_triangles: triangulation, winding, placement, units, filtering, validation."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pxr")



from rbvk.usd_io import SceneError, load_triangles
from rbvk.vk.errors import RbvkError

HEADER = '#usda 1.0\n(\n    metersPerUnit = {mpu}\n    upAxis = "Y"\n)\n'


def mesh(name: str, points, counts, indices, extra: str = "", indent: str = "") -> str:
    pts = ", ".join(f"({x}, {y}, {z})" for x, y, z in points)
    body = [
        f'def Mesh "{name}"',
        "{",
        f"    point3f[] points = [{pts}]",
        f"    int[] faceVertexCounts = [{', '.join(map(str, counts))}]",
        f"    int[] faceVertexIndices = [{', '.join(map(str, indices))}]",
        '    uniform token subdivisionScheme = "none"',
        *[f"    {line}" for line in extra.splitlines() if line.strip()],
        "}",
    ]
    return "\n".join(indent + line for line in body) + "\n"


def xform(name: str, children: str, extra: str = "") -> str:
    inner = "\n".join("    " + line for line in children.splitlines())
    head = "\n".join("    " + line for line in extra.splitlines() if line.strip())
    return f'def Xform "{name}"\n{{\n{head}\n{inner}\n}}\n'


def write(tmp_path: Path, body: str, mpu: float = 1, name: str = "scene.usda") -> Path:
    path = tmp_path / name
    path.write_text(HEADER.format(mpu=mpu) + body)
    return path


QUAD = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)]  # counter-clockwise seen from +z


def normals(tris: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def areas(tris: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)


# ----------------------------------------------------------------------------- triangulation
def test_quad_gives_two_front_facing_triangles(tmp_path):
    scene = load_triangles(write(tmp_path, mesh("Quad", QUAD, [4], [0, 1, 2, 3])))
    assert scene.triangles.shape == (2, 3, 3) and scene.triangles.dtype == np.float64
    np.testing.assert_allclose(scene.triangles[0], [QUAD[0], QUAD[1], QUAD[2]])
    np.testing.assert_allclose(scene.triangles[1], [QUAD[0], QUAD[2], QUAD[3]])
    np.testing.assert_allclose(normals(scene.triangles), [[0, 0, 1]] * 2, atol=1e-12)
    assert scene.prim_paths == ["/Quad"]
    assert scene.tri_prim.tolist() == [0, 0] and scene.tri_face.tolist() == [0, 0]
    assert scene.meters_per_unit == 1 and scene.up_axis == "Y"
    assert scene.warnings == []


def test_pentagon_and_triangle_fan(tmp_path):
    ang = np.deg2rad(90 + 72 * np.arange(5))
    penta = [(round(np.cos(a), 6), round(np.sin(a), 6), 0) for a in ang]
    pts = penta + [(2, 0, 0), (3, 0, 0), (2, 1, 0)]
    scene = load_triangles(write(tmp_path, mesh("M", pts, [5, 3], [0, 1, 2, 3, 4, 5, 6, 7])))
    assert len(scene) == 4
    assert scene.tri_face.tolist() == [0, 0, 0, 1]
    fan = scene.triangles[:3]
    np.testing.assert_allclose(fan[:, 0], np.repeat([penta[0]], 3, axis=0))  # fan from v0
    np.testing.assert_allclose(fan[:, 1:], [[penta[1], penta[2]], [penta[2], penta[3]], [penta[3], penta[4]]])
    np.testing.assert_allclose(areas(fan).sum(), 2.5 * np.sin(np.deg2rad(72)), rtol=1e-5)
    np.testing.assert_allclose(normals(scene.triangles), [[0, 0, 1]] * 4, atol=1e-9)


def test_left_handed_orientation_flips_winding(tmp_path):
    body = mesh("L", QUAD, [4], [0, 1, 2, 3], 'uniform token orientation = "leftHanded"')
    scene = load_triangles(write(tmp_path, body))
    np.testing.assert_allclose(normals(scene.triangles), [[0, 0, -1]] * 2, atol=1e-12)


def test_mirroring_transform_keeps_the_transformed_front(tmp_path):
    # scale x by -1 mirrors the quad; its front must still be +z (the transformed normal).
    body = xform("M", mesh("Q", QUAD, [4], [0, 1, 2, 3]),
                 'double3 xformOp:scale = (-1, 1, 1)\nuniform token[] xformOpOrder = ["xformOp:scale"]')
    scene = load_triangles(write(tmp_path, body))
    assert scene.triangles[..., 0].max() <= 0
    np.testing.assert_allclose(normals(scene.triangles), [[0, 0, 1]] * 2, atol=1e-12)


def test_holes_and_degenerate_faces(tmp_path):
    pts = QUAD + [(2, 0, 0), (3, 0, 0), (2, 1, 0)]
    body = mesh("H", pts, [4, 3, 2], [0, 1, 2, 3, 4, 5, 6, 0, 1], "int[] holeIndices = [0]")
    scene = load_triangles(write(tmp_path, body))
    assert scene.tri_face.tolist() == [1]
    assert any("fewer than 3 vertices" in w and "/H" in w for w in scene.warnings)


# ----------------------------------------------------------------------------- placement & units
def test_xform_translate_and_scale(tmp_path):
    ops = ('double3 xformOp:translate = (10, 20, 30)\nfloat3 xformOp:scale = (2, 3, 4)\n'
           'uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:scale"]')
    scene = load_triangles(write(tmp_path, xform("X", mesh("Q", QUAD, [4], [0, 1, 2, 3]), ops)))
    expected = np.array(QUAD, float) * [2, 3, 4] + [10, 20, 30]  # scale first, then translate
    np.testing.assert_allclose(scene.triangles[0], expected[[0, 1, 2]])
    np.testing.assert_allclose(scene.triangles[1], expected[[0, 2, 3]])
    assert scene.prim_paths == ["/X/Q"]


def test_meters_per_unit_scales_to_metres(tmp_path):
    ops = 'double3 xformOp:translate = (100, 0, 0)\nuniform token[] xformOpOrder = ["xformOp:translate"]'
    scene = load_triangles(write(tmp_path, xform("X", mesh("Q", QUAD, [4], [0, 1, 2, 3]), ops), mpu=0.01))
    assert scene.meters_per_unit == pytest.approx(0.01)
    np.testing.assert_allclose(scene.triangles[0], (np.array(QUAD[:3], float) + [100, 0, 0]) * 0.01)


def test_unauthored_meters_per_unit_warns(tmp_path):
    path = tmp_path / "nompu.usda"
    path.write_text("#usda 1.0\n" + mesh("Q", QUAD, [4], [0, 1, 2, 3]))
    scene = load_triangles(path)
    assert scene.meters_per_unit == pytest.approx(0.01)
    assert any("metersPerUnit is not authored" in w for w in scene.warnings)


def test_frame_selects_time_samples(tmp_path):
    ops = ('double3 xformOp:translate.timeSamples = {1: (0, 0, 0), 2: (5, 0, 0)}\n'
           'uniform token[] xformOpOrder = ["xformOp:translate"]')
    path = write(tmp_path, xform("X", mesh("Q", QUAD, [4], [0, 1, 2, 3]), ops))
    assert load_triangles(path).triangles[..., 0].min() == 0  # earliest sample
    assert load_triangles(path, frame=2).triangles[..., 0].min() == 5


# ----------------------------------------------------------------------------- filtering
def test_invisible_prims_are_skipped(tmp_path):
    body = (xform("Hidden", mesh("Child", QUAD, [4], [0, 1, 2, 3]), 'token visibility = "invisible"')
            + mesh("OwnInvisible", QUAD, [4], [0, 1, 2, 3], 'token visibility = "invisible"')
            + mesh("Shown", QUAD, [4], [0, 1, 2, 3]))
    scene = load_triangles(write(tmp_path, body))
    assert scene.prim_paths == ["/Shown"] and len(scene) == 2


def test_guide_and_proxy_purposes_are_skipped(tmp_path):
    body = (mesh("Guide", QUAD, [4], [0, 1, 2, 3], 'uniform token purpose = "guide"')
            + mesh("Proxy", QUAD, [4], [0, 1, 2, 3], 'uniform token purpose = "proxy"')
            + mesh("Render", QUAD, [4], [0, 1, 2, 3], 'uniform token purpose = "render"')
            + xform("G", mesh("Inherits", QUAD, [4], [0, 1, 2, 3]), 'uniform token purpose = "guide"')
            + mesh("Default", QUAD, [4], [0, 1, 2, 3]))
    scene = load_triangles(write(tmp_path, body))
    assert scene.prim_paths == ["/Render", "/Default"]


def test_instance_proxies_are_traversed(tmp_path):
    proto = xform("Proto", mesh("Geo", QUAD, [4], [0, 1, 2, 3]))
    body = (proto.replace('def Xform "Proto"', 'class Xform "Proto"', 1)
            + 'def Xform "A" (\n    instanceable = true\n    references = </Proto>\n)\n{\n'
              '    double3 xformOp:translate = (5, 0, 0)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n'
            + 'def Xform "B" (\n    instanceable = true\n    references = </Proto>\n)\n{\n'
              '    double3 xformOp:translate = (0, 7, 0)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n}\n')
    path = write(tmp_path, body)
    from pxr import Usd

    assert Usd.Stage.Open(str(path)).GetPrimAtPath("/A").IsInstance()
    scene = load_triangles(path)
    assert scene.prim_paths == ["/A/Geo", "/B/Geo"]  # the abstract class itself is not drawn
    a, b = scene.triangles[scene.tri_prim == 0], scene.triangles[scene.tri_prim == 1]
    np.testing.assert_allclose(a[0], np.array(QUAD[:3], float) + [5, 0, 0])
    np.testing.assert_allclose(b[0], np.array(QUAD[:3], float) + [0, 7, 0])


def test_point_instancer(tmp_path):
    tri = mesh("Tri", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2], indent="        ")
    body = f'''def Xform "World"
{{
    double3 xformOp:translate = (0, 0, 100)
    uniform token[] xformOpOrder = ["xformOp:translate"]
    def PointInstancer "PI"
    {{
        point3f[] positions = [(0, 0, 0), (10, 0, 0), (20, 0, 0), (30, 0, 0)]
        float3[] scales = [(1, 1, 1), (1, 1, 1), (2, 2, 2), (1, 1, 1)]
        int[] protoIndices = [0, 1, 0, 1]
        int64[] invisibleIds = [3]
        rel prototypes = [</World/PI/Protos/A>, </World/PI/Protos/B>]
        def Scope "Protos"
        {{
            def Xform "A"
            {{
                double3 xformOp:translate = (0, 5, 0)
                uniform token[] xformOpOrder = ["xformOp:translate"]
{tri}            }}
{mesh("B", QUAD, [4], [0, 1, 2, 3], indent="            ")}        }}
    }}
}}
'''
    scene = load_triangles(write(tmp_path, body))
    assert scene.prim_paths == ["/World/PI/Protos/A/Tri", "/World/PI/Protos/B"]
    assert scene.prim_instancer == {0: "/World/PI", 1: "/World/PI"}
    # A at instances 0 and 2 (1 triangle each), B at instance 1 (2 triangles); 3 is masked.
    assert sorted(zip(scene.tri_prim.tolist(), scene.tri_instance.tolist())) == [(0, 0), (0, 2), (1, 1), (1, 1)]
    tri0 = scene.triangles[(scene.tri_prim == 0) & (scene.tri_instance == 0)][0]
    np.testing.assert_allclose(tri0, [[0, 5, 100], [1, 5, 100], [0, 6, 100]])
    tri2 = scene.triangles[(scene.tri_prim == 0) & (scene.tri_instance == 2)][0]
    # The prototype root's xform applies before the instance's scale and position.
    np.testing.assert_allclose(tri2, [[20, 10, 100], [22, 10, 100], [20, 12, 100]])
    quad = scene.triangles[scene.tri_prim == 1]
    np.testing.assert_allclose(quad[0], np.array(QUAD[:3], float) + [10, 0, 100])


def test_subdivision_surfaces_warn(tmp_path):
    body = mesh("Sub", QUAD, [4], [0, 1, 2, 3]).replace('"none"', '"catmullClark"')
    scene = load_triangles(write(tmp_path, body))
    assert len(scene) == 2
    assert any("/Sub" in w and "baked as its control cage" in w for w in scene.warnings)


# ----------------------------------------------------------------------------- validation
def test_nan_point_is_an_error(tmp_path):
    body = mesh("Bad", [(0, 0, 0), (1, 0, 0), ("nan", 1, 0)], [3], [0, 1, 2])
    path = write(tmp_path, body)
    with pytest.raises(SceneError) as info:
        load_triangles(path)
    assert isinstance(info.value, RbvkError)
    msg = str(info.value)
    assert f"{path}: /Bad: points:" in msg and "non-finite" in msg


def test_every_problem_is_listed_at_once(tmp_path):
    body = (mesh("OutOfRange", QUAD, [4], [0, 1, 2, 9])
            + mesh("Ok", QUAD, [4], [0, 1, 2, 3])
            + mesh("BadCounts", QUAD, [4, 3], [0, 1, 2, 3, 0])
            + mesh("NaN", [(0, 0, 0), ("inf", 0, 0), (0, 1, 0)], [3], [0, 1, 2]))
    path = write(tmp_path, body)
    with pytest.raises(SceneError) as info:
        load_triangles(path)
    problems = info.value.problems
    assert len(problems) == 3, problems
    assert problems[0].startswith(f"{path}: /OutOfRange: faceVertexIndices: ") and "out of range" in problems[0]
    assert "9" in problems[0]
    assert problems[1].startswith(f"{path}: /BadCounts: faceVertexCounts: ")
    assert problems[2].startswith(f"{path}: /NaN: points: ")
    for p in problems:
        assert p in str(info.value)


def test_zero_area_face_dropped_with_warning(tmp_path):
    pts = QUAD + [(2, 0, 0), (3, 0, 0), (4, 0, 0)]  # face 1 is three collinear points
    scene = load_triangles(write(tmp_path, mesh("Z", pts, [4, 3, 3], [0, 1, 2, 3, 4, 5, 6, 0, 0, 1])))
    assert len(scene) == 2 and scene.tri_face.tolist() == [0, 0]
    zero = [w for w in scene.warnings if "zero-area" in w]
    assert len(zero) == 1 and "/Z" in zero[0] and "faces 1, 2" in zero[0]


def test_missing_and_unreadable_files(tmp_path):
    missing = tmp_path / "nope.usda"
    with pytest.raises(SceneError, match="nope.usda: no such file"):
        load_triangles(missing)
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\ndef Mesh \"M\" {\n  this is not usda\n")
    with pytest.raises(SceneError) as info:
        load_triangles(broken)
    assert str(broken) in str(info.value) and "cannot open" in str(info.value)
    with pytest.raises(SceneError, match="not a file"):
        load_triangles(tmp_path)


def test_loader_never_modifies_the_stage(tmp_path):
    from pxr import Usd

    body = (mesh("Q", QUAD, [4], [0, 1, 2, 3]) + mesh("Bad", QUAD, [4], [0, 1, 2, 3]).replace('"none"', '"loop"'))
    path = write(tmp_path, body)
    before = path.read_bytes()
    stage = Usd.Stage.Open(str(path))
    text_before = stage.GetRootLayer().ExportToString()
    scene = load_triangles(stage)
    assert len(scene) == 4
    assert not stage.GetRootLayer().dirty
    assert stage.GetSessionLayer().empty
    assert stage.GetRootLayer().ExportToString() == text_before
    load_triangles(path)
    assert path.read_bytes() == before


def test_nested_point_instancers_and_mirrored_instances(tmp_path):
    tri = mesh("Tri", [(0, 0, 0), (1, 0, 0), (0, 1, 0)], [3], [0, 1, 2], indent="                ")
    body = f'''def PointInstancer "Outer"
{{
    point3f[] positions = [(0, 0, 0), (100, 0, 0)]
    int[] protoIndices = [0, 0]
    rel prototypes = [</Outer/Protos/Inner>]
    def Scope "Protos"
    {{
        def PointInstancer "Inner"
        {{
            point3f[] positions = [(0, 0, 0), (0, 10, 0)]
            float3[] scales = [(1, 1, 1), (-1, 1, 1)]
            int[] protoIndices = [0, 0]
            rel prototypes = [</Outer/Protos/Inner/Protos/Tri>]
            def Scope "Protos"
            {{
{tri}            }}
        }}
    }}
}}
'''
    scene = load_triangles(write(tmp_path, body))
    assert len(scene) == 4 and scene.prim_paths == ["/Outer/Protos/Inner/Protos/Tri"]
    origins = sorted(tuple(t[0]) for t in scene.triangles)
    assert origins == [(0, 0, 0), (0, 10, 0), (100, 0, 0), (100, 10, 0)]
    np.testing.assert_allclose(normals(scene.triangles), [[0, 0, 1]] * 4, atol=1e-12)  # mirrored ones too
    mirrored = scene.triangles[scene.triangles[:, :, 0].min(axis=1) < scene.triangles[:, 0, 0] - 0.5]
    assert len(mirrored) == 2


def test_triangle_corners_index_face_vertices(tmp_path):
    """tri_corners maps every triangle corner back to its face-vertex index, so
    face-varying primvars (the baked st1) can be written for the original polygons."""
    from pxr import Usd, UsdGeom

    path = tmp_path / "pent.usda"
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    mesh = UsdGeom.Mesh.Define(stage, "/m")
    angles = np.linspace(0, 2 * np.pi, 6)[:-1]
    mesh.CreatePointsAttr([(float(np.cos(a)), float(np.sin(a)), 0.0) for a in angles] + [(0, 0, 1), (1, 0, 1), (0, 1, 1)])
    mesh.CreateFaceVertexCountsAttr([5, 3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 4, 5, 6, 7])
    stage.Save()
    scene = load_triangles(path)
    assert scene.tri_corners.shape == (4, 3)
    indices = np.array([0, 1, 2, 3, 4, 5, 6, 7])
    points = np.array(mesh.GetPointsAttr().Get())
    np.testing.assert_allclose(points[indices[scene.tri_corners]], scene.triangles)
    assert set(scene.tri_corners[scene.tri_face == 1].ravel()) == {5, 6, 7}


@pytest.mark.parametrize("header, expect", [
    ('metersPerUnit = 0\n    upAxis = "Y"', "/: metersPerUnit: 0: must be a finite number > 0"),
    ('metersPerUnit = -1\n    upAxis = "Y"', "/: metersPerUnit: -1: must be a finite number > 0"),
    ('metersPerUnit = 1\n    upAxis = "W"', "/: upAxis: 'W': must be 'Y' or 'Z'"),
])
def test_bad_stage_metadata_is_an_error(tmp_path, header, expect):
    """Found by the fuzz corpus: upAxis "W" reached UsdGeom.SetStageUpAxis in the bake
    layer and raised Tf.ErrorException; metersPerUnit 0 scaled the scene to a point."""
    path = tmp_path / "meta.usda"
    path.write_text(f"#usda 1.0\n(\n    {header}\n)\n" + mesh("M", QUAD, [4], [0, 1, 2, 3]))
    with pytest.raises(SceneError) as info:
        load_triangles(path)
    assert info.value.problems == [f"{path}: {expect}"]


def test_triangles_flattened_by_their_placement_are_dropped_with_a_warning(tmp_path):
    """Found by the fuzz corpus: an instance at 3.4e38 kept triangles whose float64 edges
    are zero there, and the atlas divided by their zero chart size. A zero scale is the
    same; the local zero-area test cannot see either."""
    flat = xform("Flat", mesh("M", QUAD, [4], [0, 1, 2, 3]),
                 'float3 xformOp:scale = (0, 0, 0)\nuniform token[] xformOpOrder = ["xformOp:scale"]')
    far = xform("Far", mesh("M", QUAD, [4], [0, 1, 2, 3]),
                'double3 xformOp:translate = (3e38, 0, 0)\nuniform token[] xformOpOrder = ["xformOp:translate"]')
    scene = load_triangles(write(tmp_path, flat + far + mesh("Kept", QUAD, [4], [0, 1, 2, 3])))
    assert scene.prim_paths == ["/Kept"] and len(scene) == 2
    assert sum("zero area once placed" in w for w in scene.warnings) == 2, scene.warnings


def test_an_xform_op_of_the_wrong_type_is_an_error_naming_the_prim(tmp_path):
    """Found by the fuzz corpus: a token-valued xformOp:translate made USD raise
    Tf.ErrorException out of ComputeLocalToWorldTransform."""
    bad = mesh("M", QUAD, [4], [0, 1, 2, 3],
               'token xformOp:translate = "far"\nuniform token[] xformOpOrder = ["xformOp:translate"]')
    path = write(tmp_path, bad)
    with pytest.raises(SceneError) as info:
        load_triangles(path)
    assert info.value.problems[0].startswith(f"{path}: /M: xformOpOrder: the transform cannot be computed: ")
