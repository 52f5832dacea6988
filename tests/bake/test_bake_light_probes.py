"""`rbvk bake --probes`: the light probes in the layer (a UsdGeom.Points prim at
/rbvk_light_probes, in stage units, SH L2 per point), their option's errors, and the
summary; the probes' light itself is tested in tests/gpu/test_light_probes.py."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gpu

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"
FAST = ["--bundle-res", "64", "--directions", "128", "--target-error", "0.2",
        "--error-camera", "none", "--json"]

# Centimetres (metersPerUnit 0.01), Z up: a 4 m ground, a closed 1 m box on it, a sun.
STAGE = """#usda 1.0
(
    metersPerUnit = 0.01
    upAxis = "Z"
)
def Xform "World"
{
    def Mesh "Ground"
    {
        uniform token subdivisionScheme = "none"
        point3f[] points = [(-200, -200, 0), (200, -200, 0), (200, 200, 0), (-200, 200, 0)]
        int[] faceVertexCounts = [4]
        int[] faceVertexIndices = [0, 1, 2, 3]
    }
    def Mesh "Box"
    {
        uniform token subdivisionScheme = "none"
        point3f[] points = [(-50, -50, 0), (50, -50, 0), (50, 50, 0), (-50, 50, 0),
                            (-50, -50, 100), (50, -50, 100), (50, 50, 100), (-50, 50, 100)]
        int[] faceVertexCounts = [4, 4, 4, 4, 4, 4]
        int[] faceVertexIndices = [0, 3, 2, 1, 4, 5, 6, 7, 0, 1, 5, 4, 1, 2, 6, 5, 2, 3, 7, 6, 3, 0, 4, 7]
    }
    def DistantLight "Sun"
    {
        float inputs:intensity = 3
        float3 xformOp:rotateXYZ = (20, 0, 0)
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]
    }
}
"""


def bake(folder: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RBVK_VALIDATION": "1"}
    r = subprocess.run([sys.executable, str(ENTRY), "bake", "stage.usda", "-o", "out/stage.baked.usda", *args],
                       cwd=folder, env=env, capture_output=True, text=True, timeout=600)
    assert "Traceback" not in r.stderr and "rbvk.validation" not in r.stderr, r.stderr[-3000:]
    return r


def test_the_probes_are_a_points_prim_in_stage_units(tmp_path):
    from pxr import Usd, UsdGeom

    (tmp_path / "stage.usda").write_text(STAGE)
    before = (tmp_path / "stage.usda").read_bytes()
    r = bake(tmp_path, *FAST, "--texel-size", "0.2", "--probes", "0.5")
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads(r.stdout)["light_probes"]
    assert summary["spacing_m"] == pytest.approx(0.5) and summary["count"] > 0 and summary["dropped"] > 0
    assert (tmp_path / "stage.usda").read_bytes() == before
    stage = Usd.Stage.Open(str(tmp_path / "out" / "stage.baked.usda"))
    prim = stage.GetPrimAtPath("/rbvk_light_probes")
    points = UsdGeom.Points(prim)
    assert prim.IsA(UsdGeom.Points)
    p = np.array(points.GetPointsAttr().Get())
    assert len(p) == summary["count"]
    sh = UsdGeom.PrimvarsAPI(prim).GetPrimvar("rbvk:probe:sh")
    assert sh.GetElementSize() == 9 and sh.GetInterpolation() == UsdGeom.Tokens.vertex
    coefficients = np.array(sh.Get()).reshape(len(p), 9, 3)
    assert prim.GetAttribute("rbvk:probe:gridSpacing").Get() == pytest.approx(50.0)  # 0.5 m in centimetres
    # the grid spans the scene's bounds (4 x 4 x 1 m) in centimetres; none inside the box
    assert np.all(np.abs(p[:, :2]) < 200) and np.all((p[:, 2] > 0) & (p[:, 2] < 100))
    assert not np.any((np.abs(p[:, :2]) < 50).all(axis=1))
    assert len(p) + summary["dropped"] == int(np.prod(prim.GetAttribute("rbvk:probe:gridDims").Get()))
    # the probes see the sun from above: L1's z coefficient (Y10 = 0.4886 z) is positive
    assert np.all(coefficients[:, 0] > 0) and np.median(coefficients[:, 2, 0]) > 0


@pytest.mark.parametrize("value", ["-1", "0", "nan", "many"])
def test_a_bad_probes_value_is_a_usage_error(tmp_path, value):
    (tmp_path / "stage.usda").write_text(STAGE)
    r = bake(tmp_path, *FAST, "--probes", value)
    assert r.returncode == 2 and "--probes" in r.stderr and value in r.stderr, r.stderr
    assert not (tmp_path / "out").exists()


def test_a_bake_in_sectors_writes_the_probes_of_its_coarse_solution(tmp_path):
    """--max-texels small enough for sectors: the probes come from the coarse whole-scene
    solution (whose bundles cover every probe), the same grid and drops as the bake in
    one piece, their light within 10 % of its."""
    from pxr import Usd, UsdGeom

    (tmp_path / "stage.usda").write_text(STAGE)
    fine = [*FAST, "--texel-size", "0.1", "--probes", "0.5"]
    whole = bake(tmp_path, *fine)
    assert whole.returncode == 0, whole.stderr[-3000:]
    r = subprocess.run([sys.executable, str(ENTRY), "bake", "stage.usda", "-o", "split/stage.baked.usda", *fine,
                        "--max-texels", "1024"], cwd=tmp_path, env={**os.environ, "RBVK_VALIDATION": "1"},
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr[-3000:]
    one, split = json.loads(whole.stdout), json.loads(r.stdout)
    assert one["sectors"] == 1 and split["sectors"] > 1
    assert split["light_probes"]["count"] == one["light_probes"]["count"]
    assert split["light_probes"]["dropped"] == one["light_probes"]["dropped"]

    def coefficients(layer):
        stage = Usd.Stage.Open(str(tmp_path / layer))  # held: its prims die with it
        prim = stage.GetPrimAtPath("/rbvk_light_probes")
        return np.array(UsdGeom.PrimvarsAPI(prim).GetPrimvar("rbvk:probe:sh").Get()).reshape(-1, 9, 3)

    a, b = coefficients("out/stage.baked.usda"), coefficients("split/stage.baked.usda")
    assert abs(b[:, 0].mean() / a[:, 0].mean() - 1) < 0.1, (a[:, 0].mean(), b[:, 0].mean())
