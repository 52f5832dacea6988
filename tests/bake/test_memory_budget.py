"""`rbvk bake --memory-budget`: the bake's device memory stays under the budget, what
does not fit falls back as on a smaller device, and the light maps do not change. A
floor of tiles seen by fine bundles (1024^2) whose lists are most of the bake's memory:
under 60 % of the unconstrained peak the lists are traced in tiles (the seed's
multi-pass tiling), the exchange runs over the tiled bundles, the peak stays under the
budget and the maps equal the unconstrained bake's to the half floats' rounding."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.bake.test_bake_out_of_memory import ENTRY, light_maps, tiles_stage

pytestmark = pytest.mark.gpu

FINE_BUNDLES = ["--texel-size", "0.1", "--bundle-res", "1024", "--solver", "jacobi", "--bounces", "1",
                "--directions", "32", "--target-error", "0.2", "--error-camera", "none", "--seed", "5", "--json"]


def bake(folder, out: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "RBVK_VALIDATION": "1"}
    env.pop("RBVK_MEMORY_LIMIT", None)
    r = subprocess.run([sys.executable, str(ENTRY), "bake", "tiles.usda", "-o", out, *FINE_BUNDLES, *args],
                       cwd=folder, env=env, capture_output=True, text=True, timeout=600)
    assert "rbvk.validation" not in r.stderr and "Traceback" not in r.stderr, r.stderr[-3000:]
    return r


def test_lists_over_the_budget_are_traced_in_tiles_and_bake_the_same_maps(tmp_path, device):
    from rbvk.vk.memory import DEFAULT_SHARE, device_memory

    tiles_stage(tmp_path / "tiles.usda")
    whole = bake(tmp_path, "whole/tiles.baked.usda")
    assert whole.returncode == 0, whole.stderr
    free = json.loads(whole.stdout)
    assert free["memory_budget_bytes"] == int(DEFAULT_SHARE * device_memory(device)) > free["peak_gpu_bytes"]
    # where the time went: the bake's stages, adding up to no more than its time
    stages = free["stage_seconds"]
    assert {"scene", "device", "layout", "texels", "exchange", "output"} <= set(stages)
    assert all(s >= 0 for s in stages.values()) and sum(stages.values()) <= free["seconds"]
    assert "where the time went: " in whole.stderr
    budget = 6 * free["peak_gpu_bytes"] // 10
    tight = bake(tmp_path, "tight/tiles.baked.usda", "--memory-budget", str(budget))
    assert tight.returncode == 0, tight.stderr
    held = json.loads(tight.stdout)
    assert held["memory_budget_bytes"] == budget and held["peak_gpu_bytes"] <= budget
    assert held["sectors"] == 1  # the lists gave way, not the atlas
    assert "traced in tiles" in tight.stderr, tight.stderr[-3000:]
    got, want = light_maps(tmp_path / "tight"), light_maps(tmp_path / "whole")
    assert got.keys() == want.keys() and got
    for name in got:  # the GPU's float atomics add in any order: two half-float ULPs
        np.testing.assert_allclose(got[name], want[name], rtol=2 ** -9, atol=1e-6, err_msg=name)


def test_a_budget_that_is_not_bytes_is_refused_before_any_work(tmp_path):
    tiles_stage(tmp_path / "tiles.usda")
    r = bake(tmp_path, "out/tiles.baked.usda", "--memory-budget", "lots")
    assert r.returncode == 2 and "--memory-budget" in r.stderr and "'lots' is not a number of bytes" in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_budget_in_force_is_the_smaller_of_the_option_and_the_environment(monkeypatch):
    from rbvk.vk.memory import memory_budget, memory_limit, parse_bytes

    assert parse_bytes("512M") == 512 << 20 and parse_bytes("1.5G") == 3 << 29 and parse_bytes("4096") == 4096
    assert parse_bytes("0") is None and parse_bytes("-3K") is None and parse_bytes("x") is None
    monkeypatch.delenv("RBVK_MEMORY_LIMIT", raising=False)
    assert memory_limit() is None
    with memory_budget(8 << 20):
        assert memory_limit() == 8 << 20
        monkeypatch.setenv("RBVK_MEMORY_LIMIT", "4M")
        assert memory_limit() == 4 << 20
        monkeypatch.setenv("RBVK_MEMORY_LIMIT", "1G")
        assert memory_limit() == 8 << 20
    assert memory_limit() == 1 << 30  # the budget ends with its block


def test_a_camera_view_over_the_budget_is_drawn_smaller_and_weighs_the_same(tmp_path):
    """The error estimate's view of the camera (a 1024^2 lookup image, 16 MiB of render
    target) under a budget 8 MiB below the unconstrained peak: drawn at half the edge,
    with one warning, and the estimate it weighs barely moves."""
    import shutil
    from pathlib import Path

    shutil.copy(Path(__file__).resolve().parents[2] / "examples" / "cornell_box.usda", tmp_path / "tiles.usda")
    coarse = ["--texel-size", "0.1", "--bundle-res", "64", "--error-camera", "all"]
    free = bake(tmp_path, "free/c.baked.usda", *coarse)
    assert free.returncode == 0, free.stderr
    whole = json.loads(free.stdout)
    budget = whole["peak_gpu_bytes"] - (8 << 20)
    tight = bake(tmp_path, "tight/c.baked.usda", *coarse, "--memory-budget", str(budget))
    assert tight.returncode == 0, tight.stderr
    held = json.loads(tight.stdout)
    assert held["peak_gpu_bytes"] <= budget and held["sectors"] == 1 and held["error_cameras"] == ["/Camera"]
    assert tight.stderr.count("out of device memory for the error estimate's 512x512 view") == 1
    assert "drawing it at 256x256" in tight.stderr
    assert held["estimated_error"] == pytest.approx(whole["estimated_error"], rel=0.05)
