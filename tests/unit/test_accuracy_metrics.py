"""The metric code of benchmarks/bench_accuracy.py on synthetic images and a tiny stage:
rmse/mean and the reference noise from two halves, the compared-pixel mask (emitters seen
directly, sky and back faces left out), the per-prim split and the leak fraction."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_accuracy as ba  # noqa: E402
from references.usd_to_mitsuba import describe_stage  # noqa: E402
from tests.unit.test_usd_to_mitsuba import HEIGHT as H, STAGE as LIGHT_AND_CAMERA, WIDTH as W  # noqa: E402

# test_usd_to_mitsuba's 2 x 1 m RectLight at the origin and camera 5 m away, plus a wall 1 m behind the light
WALL = """
def Mesh "Wall"
{
    int[] faceVertexCounts = [4]
    int[] faceVertexIndices = [0, 1, 2, 3]
    point3f[] points = %s
}
"""
FRONT = "[(-3, -2, -1), (3, -2, -1), (3, 2, -1), (-3, 2, -1)]"  # counter-clockwise seen from the camera


def _stage(tmp_path: Path, points: str) -> Path:
    path = tmp_path / "wall.usda"
    path.write_text(LIGHT_AND_CAMERA % {"turn": 180} + WALL % points)
    return path


def test_rmse_over_mean_and_reference_noise():
    ref = np.full((4, 4, 3), 2.0)
    ref[0] = 6.0  # mean 3, RMS sqrt(12)
    mask = np.ones((4, 4), bool)
    img = ref + 0.3
    assert ba.rmse_over_mean(img, ref, mask) == pytest.approx(0.1)
    assert ba.scores(img, ref, mask, factor=2)["rmse_over_rms"] == pytest.approx(0.3 / np.sqrt(12))
    assert ba.scores(img, ref, mask, factor=2)["mean_ratio"] == pytest.approx(3.3 / 3)
    # low frequency: an error of zero mean in each 2x2 block vanishes after downsampling
    checker = np.indices((4, 4)).sum(0) % 2 * 2 - 1.0
    s = ba.scores(ref + 0.3 * checker[..., None], ref, mask, factor=2)
    assert s["rmse_over_mean"] == pytest.approx(0.1) and s["lowfreq_rmse_over_mean"] == pytest.approx(0.0, abs=1e-12)
    noise = np.random.default_rng(1).normal(0, 0.06, ref.shape)
    # halves t + n, t - n: the mean's own error is 0, the estimate RMS(2 n) / 2 / mean = RMS(n) / mean
    est = ba.reference_noise(np.stack([ref + noise, ref - noise]), mask)
    assert est == pytest.approx(np.sqrt(np.mean(noise ** 2)) / 3)


def test_mask_leaves_out_emitters_seen_directly_sky_and_back_faces(tmp_path):
    desc = describe_stage(_stage(tmp_path, FRONT), "/Camera", W, H)
    ids, names, emitter, back = ba.prim_ids(desc)
    assert names == ["/Wall", "/Light"] and emitter == [False, True]
    # the 2 x 1 m light at z = 0, 5 m away: |x| < W/2 * 0.2 / 0.36 pixels from the centre, as Mitsuba draws it
    half_w, half_h = W / 2 * 0.2 / 0.36, H / 2 * 0.1 / 0.24
    cols, rows = np.arange(W) + 0.5 - W / 2, np.arange(H) + 0.5 - H / 2
    inside = (np.abs(rows)[:, None] < half_h - 0.5) & (np.abs(cols)[None, :] < half_w - 0.5)
    outside = (np.abs(rows)[:, None] > half_h + 0.5) | (np.abs(cols)[None, :] > half_w + 0.5)
    assert np.all(ids[inside] == 1) and np.all(ids[outside] == 0) and not back.any()
    mask = ba.compared_mask(ids, emitter, back)
    assert not mask[inside].any() and mask[outside].all()
    # the wall 6 x 4 m at 6 m fills the frame (36 mm / 50 mm x 6 m = 4.3 m wide): no sky
    assert (ids >= 0).all()
    # clockwise seen from the camera: its back, left out too
    path = _stage(tmp_path, "[(-3, 2, -1), (3, 2, -1), (3, -2, -1), (-3, -2, -1)]")
    ids, _, emitter, back = ba.prim_ids(describe_stage(path, "/Camera", W, H))
    assert back[outside].all() and not ba.compared_mask(ids, emitter, back).any()
    # nothing hit: left out
    assert not ba.compared_mask(np.full((2, 2), -1), [False])[0, 0]


def test_per_prim_split_and_leak_fraction():
    ids = np.array([[0, 0], [1, 1]])
    ref = np.ones((2, 2, 3))
    img = ref.copy()
    img[1] = 1.5  # all the error on prim 1
    mask = np.ones((2, 2), bool)
    rows = ba.per_prim(img, ref, mask, ids, ["/A/floor", "/B/floor"])
    assert rows[0]["prim"] == "/B/floor" and rows[0]["error_share"] == pytest.approx(1.0)
    assert rows[0]["mean_ratio"] == pytest.approx(1.5) and rows[1]["rmse_over_mean"] == 0
    assert ba.luminance_fraction(img, mask, ids, ["/A/floor", "/B/floor"], "/B") == pytest.approx(1.5 / 2.5)


def test_prim_edges_are_the_pixels_next_to_another_prim():
    ids = np.zeros((5, 6), int)
    ids[:, 3:] = 1
    edges = ba.prim_edges(ids)
    assert edges[:, 2:4].all() and edges[0].all() and not edges[1:4, 1].any() and not edges[1:4, 4].any()


def test_parse_bake_reads_either_solvers_summary():
    tail = ("estimated error 0.83%, atlas 233x213 (37149 texels of 0.0271 m), bundles 262^2, peak GPU memory 19 MiB")
    it = ba.parse_bake(f"baked in 61.2 s: stochastic iteration, 20 rounds (9 burn-in), 2816 directions, {tail}")
    assert (it["solver"], it["bounces"], it["burn_in"], it["directions"]) == ("iteration", 20, 9, 2816)
    assert it["estimated_error"] == pytest.approx(0.0083) and it["texels"] == 37149
    jac = ba.parse_bake(f"baked in 235.0 s: 7 bounces, 832 directions in the last, {tail}")
    assert (jac["solver"], jac["bounces"], jac["directions"]) == ("jacobi", 7, 832)


def test_pooled_references_weigh_by_their_noise_and_its_estimate_holds():
    """Two independent noisy renders of a known image, the second with 4x the samples and a
    sampler 3x less noisy a sample: the pooled mean's actual rmse/mean against the truth
    matches the pooled noise figure and beats either alone, and it beats weighting by samples."""
    rng = np.random.default_rng(3)
    truth = rng.uniform(0.5, 2.0, (64, 64, 3))
    mask = np.ones((64, 64), bool)
    renders = []
    for spp, spread in ((1000, 3.0), (4000, 1.0)):  # per-sample relative spread: noise spread / sqrt(spp)
        halves = truth + rng.normal(0.0, 1.0, (2, 64, 64, 3)) * truth * spread / np.sqrt(spp / 2)
        renders.append((halves.mean(0), spp, ba.reference_noise(halves, mask)))
    mean, spp, noise = ba.pooled(*renders)
    actual = ba.scores(mean, truth, mask)["rmse_over_mean"]
    assert spp == 5000
    assert noise == pytest.approx(actual, rel=0.05)
    assert actual < min(ba.scores(r[0], truth, mask)["rmse_over_mean"] for r in renders)
    by_samples = (1000 * renders[0][0] + 4000 * renders[1][0]) / 5000
    assert actual < ba.scores(by_samples, truth, mask)["rmse_over_mean"]
    assert noise < renders[1][2]


def test_a_merge_refuses_a_render_whose_seed_the_reference_used():
    """Pooling a render that repeats an earlier one's seed counts its samples twice (the
    pooled noise figure would claim a convergence that is not there): refused, by the
    recorded seeds or, for references older than the record, the legacy ones."""
    recorded = {"d64_seeds": np.array([11, 3101])}
    assert ba.check_new_seeds("s", "d64", recorded, {"d64.seed": np.array(3105)}).tolist() == [11, 3101, 3105]
    with pytest.raises(SystemExit, match="seed 3101 was used"):
        ba.check_new_seeds("s", "d64", recorded, {"d64.seed": np.array(3101)})
    with pytest.raises(SystemExit, match="seed 12 was used"):
        ba.check_new_seeds("s", "d2", {}, {"d2.seed": np.array(12)})  # before the record: the legacy seeds
    for name in ("cornell", "indirect", "spherewall"):  # the committed references carry their seeds
        with np.load(ba.DATA / f"{name}.npz") as z:
            assert "d64_seeds" in z.files and "d2_seeds" in z.files
