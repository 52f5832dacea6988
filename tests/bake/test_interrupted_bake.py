"""Issue 13 item 2: a bake killed at any stage leaves its input and any earlier outputs as
they were, SIGINT and SIGTERM end it with a message, and `--resume` ends with the light
maps of an uninterrupted bake (rbvk.bake.interrupt, staging, checkpoint)."""
from __future__ import annotations

import shutil
import signal
from pathlib import Path

import numpy as np
import pytest

from tests.bake.bake_process import OUTPUT, bake, light_maps, snapshot, stage_in, visible

pytestmark = pytest.mark.gpu

# Half floats differ by a rounding where the GPU's float atomics summed in another order
# (two uninterrupted bakes differ ~1e-9 relative in float64): at most two half ULPs.
HALF_TOLERANCE = 2.0 ** -9


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An uninterrupted bake: its folder (input and outputs)."""
    folder = tmp_path_factory.mktemp("reference")
    stage_in(folder)
    done = bake(folder)
    assert done.returncode == 0, done.stderr
    return folder


def _with_old_outputs(tmp_path, reference):
    """A folder holding the input and a finished earlier bake's outputs."""
    shutil.copytree(reference, tmp_path, dirs_exist_ok=True)
    return snapshot(tmp_path)


@pytest.mark.parametrize("point, sig", [("loading", "SIGINT"), ("atlas", "SIGTERM"), ("direct", "SIGKILL"),
                                        ("exchange", "SIGINT"), ("exchange", "SIGKILL"), ("output", "SIGTERM"),
                                        ("output", "SIGKILL")])
def test_a_killed_bake_leaves_input_and_old_outputs_intact(tmp_path, reference, point, sig):
    before = _with_old_outputs(tmp_path, reference)
    done = bake(tmp_path, "--seed", "1", signal_at=f"{point}:{sig}")  # another seed: other light maps
    number = getattr(signal, sig)
    after = snapshot(tmp_path)
    if number == signal.SIGKILL:
        assert done.returncode == -number
    else:
        assert done.returncode == 128 + number, done.stderr
        assert f"error: interrupted by {sig}: no output was changed" in done.stderr
        hint = "before its first checkpoint" if point == "loading" else "--resume` continues from box.baked.usda.checkpoint"
        assert hint in done.stderr
        assert "Traceback" not in done.stderr, done.stderr
        # nothing hidden left behind either: temporaries removed, the lock released
        assert {f for f in after if "checkpoint" not in f} == set(before), sorted(after)
    for name, data in before.items():  # the input and every old output, byte for byte
        assert after.get(name) == data, name
    new = visible(after) - set(before)
    assert all(f.startswith(OUTPUT + ".checkpoint/") for f in new), sorted(new)


def _assert_same_maps(folder, reference):
    got, want = light_maps(folder), light_maps(reference)
    assert got.keys() == want.keys() and want
    for name in want:
        np.testing.assert_allclose(got[name], want[name], rtol=HALF_TOLERANCE, atol=1e-6, err_msg=name)


@pytest.mark.parametrize("point", ["exchange:SIGKILL:2", "direct:SIGTERM"])
def test_resume_ends_with_the_uninterrupted_light_maps(tmp_path, reference, point):
    stage_in(tmp_path)
    killed = bake(tmp_path, signal_at=point, every=0)
    assert killed.returncode != 0
    checkpoint = tmp_path / (OUTPUT + ".checkpoint")
    assert (checkpoint / "part-0.direct.npz").is_file()
    if point.startswith("exchange"):
        assert (checkpoint / "part-0.iteration.npz").is_file()
    resumed = bake(tmp_path, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed: part-0: the direct light from the checkpoint" in resumed.stderr
    if point.startswith("exchange"):
        assert "resumed: part-0: stochastic iteration after 1 rounds" in resumed.stderr
    _assert_same_maps(tmp_path, reference)
    assert not checkpoint.exists()  # removed on success
    assert visible(snapshot(tmp_path)) == visible(snapshot(reference))
    assert {f for f in snapshot(tmp_path) if f.startswith("out/")} == \
        {f for f in snapshot(reference) if f.startswith("out/")}  # SIGKILL's temporaries are gone too


def test_resume_is_refused_when_the_stage_or_options_changed(tmp_path):
    stage = stage_in(tmp_path)
    nothing = bake(tmp_path, "--resume")
    assert nothing.returncode == 1 and "no checkpoint to resume from" in nothing.stderr, nothing.stderr
    assert bake(tmp_path, signal_at="direct:SIGTERM").returncode == 128 + signal.SIGTERM
    other = bake(tmp_path, "--resume", "--seed", "3")
    assert other.returncode == 1 and "the bake's options changed" in other.stderr, other.stderr
    stage.write_text(stage.read_text() + "\n")
    edited = bake(tmp_path, "--resume")
    assert edited.returncode == 1 and "the stage (or a file it uses) changed" in edited.stderr, edited.stderr
    assert "Traceback" not in other.stderr + edited.stderr


def test_resume_may_add_denoise_which_filters_only_the_finished_maps(tmp_path):
    """--denoise is left out of the checkpoint's key: nothing the checkpoint holds depends on it."""
    pytest.importorskip("pyoidn")
    stage_in(tmp_path)
    assert bake(tmp_path, signal_at="direct:SIGTERM").returncode == 128 + signal.SIGTERM
    resumed = bake(tmp_path, "--resume", "--denoise")
    assert resumed.returncode == 0, resumed.stderr
    assert "resumed: part-0: the direct light from the checkpoint" in resumed.stderr
    assert "denoised the light maps with OIDN RTLightmap" in resumed.stderr


def test_resume_restores_the_sh_accumulators(tmp_path):
    """SH maps sum on the GPU over every round: a resumed SH bake must get them back."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    for folder in (whole, cut):
        stage_in(folder)
    assert bake(whole, "--sh", "1").returncode == 0
    assert bake(cut, "--sh", "1", signal_at="exchange:SIGKILL:2", every=0).returncode == -signal.SIGKILL
    resumed = bake(cut, "--sh", "1", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "stochastic iteration after 1 rounds" in resumed.stderr
    assert any(".sh.L1" in name for name in light_maps(whole))
    _assert_same_maps(cut, whole)


def test_a_sector_bake_resumes_in_its_second_sector(tmp_path):
    """A vast-scene bake has a transport pass per sector after the coarse one: a kill in
    the first sector's exchange resumes the coarse pass and that sector from their saved
    states (part-0, part-1) and ends with the uninterrupted sector maps."""
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    for folder in (whole, cut):
        stage_in(folder)
    sectors = ("--max-texels", "1024")  # the box at 0.2 m needs more: a coarse pass and two sectors
    assert bake(whole, *sectors).returncode == 0
    # exchange arrivals 1-2 are the coarse pass's two rounds, 3-4 the first sector's
    assert bake(cut, *sectors, signal_at="exchange:SIGKILL:4", every=0).returncode == -signal.SIGKILL
    resumed = bake(cut, *sectors, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    for part in ("part-0", "part-1"):
        assert f"resumed: {part}: stochastic iteration after 1 rounds" in resumed.stderr
    assert "resumed: part-2" not in resumed.stderr
    assert any(".s1." in name for name in light_maps(whole))
    _assert_same_maps(cut, whole)


def _layer_files(folder) -> tuple[int, list[str]]:
    """The bake layer's texture generation and the files it names (rbvk.bake.generations)."""
    from pxr import Sdf

    info = dict(Sdf.Layer.OpenAsAnonymous(str(folder / OUTPUT)).customLayerData)["rbvk:bake"]
    return info["textureGeneration"], [str(Path(OUTPUT).parent / f) for f in info["textures"]]


def test_a_signal_during_the_renames_waits_for_them(tmp_path, reference):
    """SIGTERM sent between the first and second rename is held back until the whole
    set is in place: the new layer names the other generation's textures, all new, and
    the old layer's textures are gone."""
    before = _with_old_outputs(tmp_path, reference)
    generation, old_files = _layer_files(tmp_path)
    done = bake(tmp_path, "--seed", "1", signal_at="commit:SIGTERM")
    assert done.returncode == 128 + signal.SIGTERM, done.stderr
    assert "interrupted by SIGTERM after the outputs were written: the layer and light maps are whole and new" \
        in done.stderr and "Traceback" not in done.stderr
    after = snapshot(tmp_path)
    assert after["out/box.baked.usda"] != before["out/box.baked.usda"]
    new_generation, new_files = _layer_files(tmp_path)
    assert new_generation == 1 - generation and old_files and not set(old_files) & set(new_files)
    assert all(f in after and f not in before for f in new_files)
    assert not [f for f in old_files if f in after]  # removed once the new layer was in place
    assert visible(after) - visible(before) <= set(new_files) | {f for f in visible(after) if ".checkpoint/" in f}


@pytest.mark.parametrize("nth", [1, 3])
def test_a_kill_during_the_renames_leaves_the_old_layer_whole(tmp_path, reference, nth):
    """SIGKILL after the first or third rename of the commit: the old layer is as it was
    and every file it names too (the new textures went under the other generation's
    names); a bake after it ends whole and removes the old generation."""
    before = _with_old_outputs(tmp_path, reference)
    generation, old_files = _layer_files(tmp_path)
    done = bake(tmp_path, "--seed", "1", signal_at=f"commit:SIGKILL:{nth}")
    assert done.returncode == -signal.SIGKILL
    after = snapshot(tmp_path)
    assert after["out/box.baked.usda"] == before["out/box.baked.usda"]
    assert old_files and all(after.get(f) == before[f] for f in old_files)
    again = bake(tmp_path, "--seed", "1")
    assert again.returncode == 0, again.stderr
    final = snapshot(tmp_path)
    new_generation, new_files = _layer_files(tmp_path)
    assert new_generation == 1 - generation and all(f in final for f in new_files)
    assert not [f for f in old_files if f in final]
