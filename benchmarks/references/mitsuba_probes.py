"""Mitsuba 3's irradiance at light-probe points: run with the Python of an environment that has ``mitsuba``.

    python mitsuba_probes.py DESC.json PROBES.npz OUT.npz --variant llvm_ad_rgb --samples 256 --max-seconds 120

``DESC.json``: the stage described by ``usd_to_mitsuba.describe_stage`` (metres);
``PROBES.npz``: ``positions`` (P, 3) metres and ``normals`` (K, 3) unit. For every probe and
normal n the irradiance E(n) is estimated as the sum of two independent parts, so that no
light is counted twice and none is missed (a probe is a point in empty space, where the
path tracer's own next-event estimation never runs):

* the emitters, seen directly: next-event estimation from the probe
  (``scene.sample_emitter_direction`` with visibility: area lights, emissive meshes, the
  DomeLight, DistantLights, point lights), weight x max(0, n . w);
* everything else: pi x the radiance the path tracer (``hide_emitters``: the emitters
  seen directly are the first part's) returns along cosine-distributed rays around n.

From the same samples, each probe's SH L2 of incident radiance (``sh``, (P, 9, 3)): the
bake's own quantity, so that its error can be told from the error of SH L2 itself (a
sun's irradiance from L2 is off by up to 9.4 %, README).

Passes of ``--samples`` each (new seeds) until ``--max-seconds``; the output holds the
mean (P, K, 3), the means of the even and odd passes (two independent halves, for the
noise) and the seconds and samples.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from references.usd_to_mitsuba import scene_dict  # noqa: E402


def sh_basis(w: np.ndarray) -> np.ndarray:
    """(n, 9) real SH to L2 in Sloan's order at unit directions (n, 3) (Ramamoorthi and
    Hanrahan's constants, as rbvk's light maps use them; written out here, not imported,
    so that the reference stays independent of rbvk)."""
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    return np.stack([np.full_like(x, 0.282095), 0.488603 * y, 0.488603 * z, 0.488603 * x, 1.092548 * x * y,
                     1.092548 * y * z, 0.315392 * (3 * z * z - 1), 1.092548 * x * z, 0.546274 * (x * x - y * y)],
                    axis=1)


def irradiance_pass(mi, dr, scene, positions: np.ndarray, normals: np.ndarray, samples: int, seed: int):
    """One pass's estimates: E (P, K, 3) at each probe and normal, and the SH L2 of each
    probe's incident radiance (P, 9, 3), c_k = integral L Y_k dw, from the same samples:
    the emitters' next-event samples weighted by Y_k of their direction, and the rays'
    radiance by Y_k / p(w), p the mixture of the K cosine lobes (for the six axis normals
    (|x| + |y| + |z|) / (6 pi))."""
    p, k = len(positions), len(normals)
    n = p * k * samples
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(seed, n)
    origin = np.repeat(positions, k * samples, axis=0)
    normal = np.tile(np.repeat(normals, samples, axis=0), (p, 1))
    o = mi.Point3f(*[mi.Float(np.ascontiguousarray(origin[:, i], np.float32)) for i in range(3)])
    nrm = mi.Vector3f(*[mi.Float(np.ascontiguousarray(normal[:, i], np.float32)) for i in range(3)])
    frame = mi.Frame3f(nrm)
    rays = mi.Ray3f(o, frame.to_world(mi.warp.square_to_cosine_hemisphere(sampler.next_2d())))
    radiance, _, _ = scene.integrator().sample(scene, sampler, rays)
    ref = dr.zeros(mi.Interaction3f)
    ref.p = o
    ds, weight = scene.sample_emitter_direction(ref, sampler.next_2d(), True)
    direct = weight * dr.maximum(0.0, dr.dot(nrm, ds.d))
    ray_l = np.asarray(radiance, np.float64).T
    nee = np.asarray(direct, np.float64).T
    e = np.pi * ray_l + nee
    ray_d = np.asarray(rays.d, np.float64).T
    nee_d = np.asarray(ds.d, np.float64).T
    nee_w = np.asarray(weight, np.float64).T  # the emitter sample's L / pdf, visibility included
    p_mix = np.clip(ray_d @ normals.T, 0.0, None).sum(axis=1) / (k * np.pi)  # the K cosine lobes' mixture
    sh = (ray_l[:, None, :] * (sh_basis(ray_d) / np.maximum(p_mix, 1e-12)[:, None])[..., None]
          + nee_w[:, None, :] * sh_basis(nee_d)[..., None])
    return (e.reshape(p, k, samples, 3).mean(axis=2),
            sh.reshape(p, k * samples, 9, 3).mean(axis=1))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("desc")
    ap.add_argument("probes")
    ap.add_argument("out")
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--samples", type=int, default=256, help="Samples a probe and normal in each pass.")
    ap.add_argument("--max-seconds", type=float, default=120.0)
    ap.add_argument("--max-passes", type=int, default=1000)
    ap.add_argument("--max-depth", type=int, default=64)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    import drjit as dr
    import mitsuba as mi

    mi.set_variant(args.variant)
    desc = json.loads(Path(args.desc).read_text())
    with np.load(args.probes) as z:
        positions, normals = np.asarray(z["positions"], float), np.asarray(z["normals"], float)
    scene = mi.load_dict(scene_dict(mi, desc, 1, args.max_depth, 0, hide_lights=True))
    halves = np.zeros((2, len(positions), len(normals), 3))
    sh_halves = np.zeros((2, len(positions), 9, 3))
    start, passes = time.perf_counter(), 0
    while passes < args.max_passes and (passes < 2 or time.perf_counter() - start < args.max_seconds):
        e, sh = irradiance_pass(mi, dr, scene, positions, normals, args.samples, args.seed * 1_000_003 + passes)
        halves[passes % 2] += e
        sh_halves[passes % 2] += sh
        passes += 1
    seconds = time.perf_counter() - start
    counts = np.array([(passes + 1) // 2, passes // 2]).reshape(2, 1, 1, 1)
    halves /= counts
    sh_halves /= counts
    weights = counts.reshape(2, 1, 1, 1) / passes
    np.savez(args.out, irradiance=(halves * weights).sum(axis=0), halves=halves, sh=(sh_halves * weights).sum(axis=0),
             sh_halves=sh_halves, seconds=seconds, passes=passes, samples=passes * args.samples, variant=args.variant)
    print(f"mitsuba probes: {len(positions)} probes x {len(normals)} normals, {passes * args.samples} samples each "
          f"in {seconds:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
