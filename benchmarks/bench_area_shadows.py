"""The area lights' shadow-map error in a bake's direct light (`--bounces 0`): the
bake's own light samples and texel sample points are recorded, and the irradiance of a
subset of texels is recomputed with numpy ray casting of the visibility between each
texel point and each light sample (tests/reference/visibility.py), so the difference
is the shadow maps' error alone (same samples, same points, same radiometry).

    env -u PYTHONPATH .venv/bin/python benchmarks/bench_area_shadows.py examples/cornell_box.usda [--texels 3000]

Prints the bake's time, the area-light pass's GPU time and the error: relative mean
absolute and mean signed error over all sampled texels and over the penumbra ones
(0 < visible fraction < 1), the worst texels, and per-mesh sums.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("RBVK_VALIDATION", "0")  # timings without the validation layers
import tests.conftest  # noqa: E402,F401  (maps usd_io/ and cli/ into rbvk in a checkout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("stage", type=Path)
    ap.add_argument("--texels", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from rbvk.bake import solver
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    from rbvk.passes import area_light
    from tests.reference.visibility import area_light_irradiance

    record = {"runs": []}
    pass_init, pass_run, area = area_light.AreaLightPass.__init__, area_light.AreaLightPass.run, solver._area_light

    def init(self, device, commands, geometry, texel_points, *a, **k):
        record["points"], record["center"] = np.array(texel_points, float), geometry.center
        record["triangles"] = geometry.world_triangles
        pass_init(self, device, commands, geometry, texel_points, *a, **k)
        record["face"] = getattr(self, "face", None)

    def run(self, samples, normals, radiance, *a, **k):
        record["runs"].append((np.array(samples, float), np.array(normals, float),
                               np.broadcast_to(np.asarray(radiance, float), (len(samples), 3)).copy()))
        out = pass_run(self, samples, normals, radiance, *a, **k)
        record["gpu_ms"] = self.gpu_ms
        return out

    def wrapped(*a, **k):
        t = time.perf_counter()
        out = area(*a, **k)
        record["area_s"] = time.perf_counter() - t
        record["direct"] = out[0].reshape(-1, 3)
        return out

    area_light.AreaLightPass.__init__, area_light.AreaLightPass.run, solver._area_light = init, run, wrapped
    out = Path("/tmp") / (args.stage.stem + ".shadows.baked.usda")
    start = time.perf_counter()
    summary = bake_stage(args.stage, BakeOptions(output=out, bounces=0))
    seconds = time.perf_counter() - start
    print(f"bake {seconds:.1f} s (summary {summary.seconds:.1f} s), atlas {summary.atlas}, texel {summary.texel_size:.4g} m,"
          f" face {record.get('face')}; area lights {record['area_s']:.2f} s, GPU {record['gpu_ms']:.0f} ms")

    pts = record["points"]
    covered = np.flatnonzero(pts[:, 1, 3] > 0)
    rng = np.random.default_rng(args.seed)
    pick = np.sort(rng.choice(covered, min(args.texels, len(covered)), replace=False))
    samples = np.concatenate([r[0] for r in record["runs"]])
    normals = np.concatenate([r[1] for r in record["runs"]])
    weights = np.concatenate([r[2] for r in record["runs"]])
    c = record["center"]
    t0 = time.perf_counter()
    want, seen = area_light_irradiance(pts[pick, 0, :3] + c, pts[pick, 1, :3], samples + c, normals, weights,
                                      len(samples), record["triangles"])
    got = record["direct"][pick]
    print(f"{len(samples)} light samples, {len(pick)} texels, numpy reference {time.perf_counter() - t0:.0f} s")
    g, w = got.sum(1), want.sum(1)
    scale = w.mean()
    p, n = pts[pick, 0, :3] + c, pts[pick, 1, :3]
    low = p[:, 1] - record["triangles"][..., 1].min()
    bottom = (np.abs(n[:, 1]) < 0.5) & (low < 2 * summary.texel_size)  # vertical faces' bottom two texels
    for name, m in (("all", np.ones(len(pick), bool)), ("penumbra", (seen > 0) & (seen < 1)),
                    ("umbra", seen == 0), ("lit", seen == 1), ("bottom", bottom)):
        if not m.any():
            continue
        print(f"{name:9s} {m.sum():5d} texels: mean |err| {np.abs(g - w)[m].mean() / scale:.4f}, "
              f"mean err {(g - w)[m].mean() / scale:+.4f}, rms {np.sqrt(((g - w)[m] ** 2).mean()) / scale:.4f}"
              f" (of the mean irradiance)")
    worst = np.argsort(-np.abs(g - w))[:8]
    for i in worst:
        p = pts[pick[i], 0, :3] + c
        print(f"  texel {pick[i]} at {np.round(p, 3)} n {np.round(pts[pick[i], 1, :3], 2)}: got {g[i]:.4f} "
              f"want {w[i]:.4f} seen {seen[i]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
