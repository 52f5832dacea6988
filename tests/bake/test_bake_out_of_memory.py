"""A bake whose atlas does not fit the device's memory (forced by RBVK_MEMORY_LIMIT)
falls back to sectors with a warning and bakes what an explicit sector bake of that
size bakes; one that cannot fit even so ends with one clear error, exit 1."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gpu

ROOT = Path(__file__).resolve().parents[2]
ENTRY = ROOT / "tests" / "fuzz" / "cli_entry.py"
# Fine texels and coarse bundles: the atlas's buffers, not the bundles' lists, are what
# fill memory; Jacobi's one bounce of few directions keeps each bake a few seconds.
FAST = ["--texel-size", "0.04", "--bundle-res", "32", "--solver", "jacobi", "--bounces", "1", "--directions", "32",
        "--target-error", "0.2", "--error-camera", "none", "--seed", "5", "--json"]


def tiles_stage(path: Path, tiles: int = 6) -> Path:
    """A row of `tiles` 1 m floor tiles, each its own mesh (sectors group meshes, never
    split one), under a small glowing quad: no explicitly sampled light, so no shadow map
    competes for memory."""
    from tests.render.scenes import material, write_stage

    meshes = []
    for i in range(tiles + 1):
        if i < tiles:
            pts, name, mat = [(i, 0, 0), (i, 0, 1), (i + 1, 0, 1), (i + 1, 0, 0)], f"tile{i}", "Grey"
        else:
            c = tiles / 2
            pts, name, mat = [(c - .3, 1, .2), (c + .3, 1, .2), (c + .3, 1, .8), (c - .3, 1, .8)], "glow", "Glow"
        meshes.append(f"""
def Mesh "{name}" (prepend apiSchemas = ["MaterialBindingAPI"])
{{
    uniform token subdivisionScheme = "none"
    point3f[] points = [{", ".join(str(p) for p in pts)}]
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    rel material:binding = </{mat}>
}}
""")
    return write_stage(path, material("Grey"), material("Glow", (0, 0, 0), (4, 4, 4)), *meshes)


def bake(folder: Path, out: str, *args: str, limit: int | None = None) -> subprocess.CompletedProcess:
    env = {**os.environ, "RBVK_VALIDATION": "1"}
    env.pop("RBVK_MEMORY_LIMIT", None)
    if limit is not None:
        env["RBVK_MEMORY_LIMIT"] = str(limit)
    r = subprocess.run([sys.executable, str(ENTRY), "bake", "tiles.usda", "-o", out, *FAST, *args], cwd=folder,
                       env=env, capture_output=True, text=True, timeout=600)
    assert "rbvk.validation" not in r.stderr and "Traceback" not in r.stderr, r.stderr[-3000:]
    return r


def light_maps(folder: Path) -> dict[str, np.ndarray]:
    from rbvk.bake.textures import read_exr

    return {f.name: read_exr(f) for f in sorted((folder / "textures").glob("*.irradiance.exr"))}


def test_an_atlas_refused_memory_is_baked_in_sectors(tmp_path):
    tiles_stage(tmp_path / "tiles.usda")
    whole = bake(tmp_path, "whole/tiles.baked.usda")
    assert whole.returncode == 0, whole.stderr
    one = json.loads(whole.stdout)
    assert one["sectors"] == 1
    # room for two thirds of what the bake in one piece held at its peak
    limited = bake(tmp_path, "limited/tiles.baked.usda", limit=2 * one["peak_gpu_bytes"] // 3)
    assert limited.returncode == 0, limited.stderr
    fell = json.loads(limited.stdout)
    said = re.search(r"out of device memory \(vkAllocateMemory\(.*VkErrorOutOfDeviceMemory.*\) for ~\d+ texels at "
                     r"once: baking again in sectors of at most (\d+) texels \(as --max-texels \1\)", limited.stderr)
    assert said, limited.stderr
    assert fell["sectors"] > 1 and any("out of device memory" in w for w in fell["warnings"])
    # what an explicit sector bake of that size gives: the fallback is that bake, not an approximation
    split = bake(tmp_path, "split/tiles.baked.usda", "--max-texels", said.group(1))
    assert split.returncode == 0, split.stderr
    assert json.loads(split.stdout)["sectors"] == fell["sectors"]
    got, want = light_maps(tmp_path / "limited"), light_maps(tmp_path / "split")
    assert got.keys() == want.keys() and len(got) == fell["sectors"]
    for name in got:  # the GPU's float atomics add in any order: two half-float ULPs
        np.testing.assert_allclose(got[name], want[name], rtol=2 ** -9, atol=1e-6, err_msg=name)


def test_a_bake_that_fits_nowhere_is_one_clear_error(tmp_path):
    tiles_stage(tmp_path / "tiles.usda")
    r = bake(tmp_path, "out/tiles.baked.usda", limit=64 << 10)
    assert r.returncode == 1, (r.returncode, r.stderr)
    errors = [line for line in r.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "out of device memory" in errors[0], r.stderr
    assert "tiles.usda" in errors[0] and "--texel-size" in errors[0]
    assert not (tmp_path / "out" / "tiles.baked.usda").exists()


def test_the_checkpoint_forgets_the_larger_atlas_and_keeps_the_fallback(tmp_path):
    """Checkpoint.restart: the parts saved for the atlas that did not fit go (they would
    be restored into a sector's), and a resumed bake learns the sector size."""
    from rbvk.bake.checkpoint import Checkpoint

    key = {"stage": "s", "options": "o", "code": "c"}
    first = Checkpoint(tmp_path / "out.usda", key, resume=False)
    assert first.fallback_texels() is None
    (first.folder / "part-0.direct.npz").write_bytes(b"the whole atlas's direct light")
    first.part(None, None)
    first.restart(fallback_texels=1234)
    assert not list(first.folder.glob("part-*")) and first.part(None, None).stem.name == "part-0"
    assert Checkpoint(tmp_path / "out.usda", key, resume=True).fallback_texels() == 1234
    assert Checkpoint(tmp_path / "out.usda", key, resume=False).fallback_texels() is None  # a new bake starts over
