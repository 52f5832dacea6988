"""GPU time of each GI pass (RSM, ISM splat and pull-push, G-buffer split, interleaved
VPL gather, filter) on the bundled Cornell box, with measured errors beside the times.

The G-buffer is ray-cast in numpy from the stage's /Camera (the renderer's G-buffer
pass lives on another branch); the RectLight gives the RSM. Reported per pass: the
median GPU ms over the frames (timestamps), the frame's host wall time (it includes the
RSM read-back and the host VPL sampling), and two errors: the per-frame relative RMS
noise of the indirect radiance against the mean of all frames (the estimator's noise at
this VPL count, not its bias), and the ISM visibility misclassification against numpy ray
casting over random (VPL, pixel) pairs of the last frame.

    python benchmarks/bench_gi_passes.py --width 320 --height 240 --frames 16
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

PASSES = ("rsm_raster", "rsm_resolve", "vpl_scan", "vpl_sample", "ism_splat", "ism_pull_push", "gbuffer_split",
          "vpl_gather", "gi_filter")


def ray_cast_gbuffer(tris, albedo, eye, world_to_clip, width, height):
    """Nearest hits of the camera's pixel-centre rays: (H, W, 4) position (w = 1 hit),
    normal (facing the eye), albedo."""
    inv = np.linalg.inv(world_to_clip)
    xs = (np.arange(width) + 0.5) / width * 2 - 1
    ys = (np.arange(height) + 0.5) / height * 2 - 1
    nx, ny = np.meshgrid(xs, ys)
    far = np.stack([nx, ny, np.full_like(nx, 0.5), np.ones_like(nx)], -1).reshape(-1, 4) @ inv.T
    d = far[:, :3] / far[:, 3:] - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    best = np.full(len(d), np.inf)
    which = np.full(len(d), -1)
    for start in range(0, len(d), 8192):
        dd = d[start:start + 8192, None, :]
        p = np.cross(dd, e2)
        det = np.einsum("ntk,tk->nt", p, e1)
        inv_det = np.divide(1.0, det, out=np.zeros_like(det), where=np.abs(det) > 1e-12)
        s = eye - v0
        u = np.einsum("tk,ntk->nt", s, p) * inv_det
        q = np.cross(s, e1)
        v = np.einsum("ntk,tk->nt", dd, q) * inv_det
        t = np.einsum("tk,tk->t", e2, q)[None, :] * inv_det
        t = np.where((inv_det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-6), t, np.inf)
        best[start:start + 8192] = t.min(1)
        which[start:start + 8192] = np.where(np.isfinite(t.min(1)), t.argmin(1), -1)
    hit = which >= 0
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    normal = np.zeros((len(d), 4))
    normal[hit, :3] = n[which[hit]] * np.where(np.einsum("nk,nk->n", n[which[hit]], d[hit]) > 0, -1.0, 1.0)[:, None]
    position = np.zeros((len(d), 4))
    position[hit, :3] = eye + best[hit, None] * d[hit]
    position[hit, 3] = 1.0
    alb = np.zeros((len(d), 4))
    alb[hit, :3], alb[hit, 3] = albedo[which[hit]], 1.0
    shape = (height, width, 4)
    return position.reshape(shape), normal.reshape(shape), alb.reshape(shape)


def host_pass_times(gi, lights, commands, repeats: int) -> dict[str, float]:
    """Median host wall ms of each pass group in its own submission (lavapipe's
    timestamps inside one command buffer are not trustworthy: a dispatch's time can land
    in the next interval), and the host alternative to the GPU sampler: RSM read-back
    plus numpy sampling."""
    from rbvk.render.gi.rsm_light import rsm_light
    from rbvk.render.gi.vpl import sample_vpls

    light = rsm_light(next(l for l in lights if l.kind in ("rect", "disk", "sphere", "distant")), gi.geometry.center)
    out: dict[str, list[float]] = {"rsm": [], "vpl_sample (GPU)": [], "host read-back + sampling": [], "ism": [],
                                   "gather + filter": []}
    for _ in range(repeats):
        t = [time.perf_counter()]
        with commands.one_shot("bench/rsm") as cmd:
            gi.rsm.record(cmd, light)
        t.append(time.perf_counter())
        with commands.one_shot("bench/vpl_sample") as cmd:
            gi.sampler.record(cmd, gi.vpl_count, int(gi.rng.integers(2 ** 32)))
        t.append(time.perf_counter())
        sample_vpls(gi.rsm.read(), gi.vpl_count, gi.rng)  # timed only: the GPU's VPLs stay
        t.append(time.perf_counter())
        with commands.one_shot("bench/ism") as cmd:
            gi.ism.record(cmd)
        t.append(time.perf_counter())
        with commands.one_shot("bench/gather") as cmd:
            gi.gather.record(cmd, gi.ism)
        t.append(time.perf_counter())
        for key, t0, t1 in zip(out, t, t[1:]):
            out[key].append(1e3 * (t1 - t0))
    return {k: float(np.median(v)) for k, v in out.items()}


def main(argv=None) -> int:
    import os

    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from rbvk.bake.pipeline import load_scene
    from rbvk.bundle.geometry import BundleGeometry
    from rbvk.render.gi.indirect import IndirectLight
    from rbvk.usd_io.camera import load_camera
    from rbvk.usd_io.lights import load_lights
    from rbvk.vk.commands import CommandPool
    from rbvk.vk.device import Device
    from gi.test_gather import GBuffer
    from reference.visibility import segments_blocked

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", default=str(ROOT / "examples" / "cornell_box.usda"))
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--height", type=int, default=240)
    ap.add_argument("--frames", type=int, default=16)
    ap.add_argument("--vpls", type=int, default=256)
    ap.add_argument("--interleave", type=int, default=8)
    ap.add_argument("--points", type=int, default=16384)
    ap.add_argument("--rsm", type=int, default=256)
    ap.add_argument("--footprint", type=float, default=1.0, help="ISM splat size (1: each point's disc)")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    scene = load_scene(Path(args.stage), None)
    lights = load_lights(scene.stage)
    camera = load_camera(scene.stage, "/Camera", args.width, args.height)
    device = Device(args.device)
    commands = CommandPool(device, "bench/commands")
    try:
        with BundleGeometry(device, commands, scene.triangles) as geometry:
            center = geometry.center
            position, normal, albedo = ray_cast_gbuffer(scene.triangles, scene.albedo, camera.position,
                                                        camera.world_to_clip, args.width, args.height)
            position[..., :3] -= center * position[..., 3:]
            with GBuffer(device, commands, position, normal, albedo) as gb, \
                    IndirectLight(device, commands, geometry, scene.triangles, scene.albedo, args.width, args.height,
                                  vpl_count=args.vpls, interleave=args.interleave, rsm_size=args.rsm,
                                  point_count=args.points, seed=1, footprint=args.footprint) as gi:
                times, walls, frames = [], [], []
                for i in range(args.frames + 1):  # frame 0 warms up
                    start = time.perf_counter()
                    gi.frame(lights, gb.images["position"], gb.images["normal"], gb.images["albedo"])
                    wall = time.perf_counter() - start
                    frames.append(gi.gather.indirect.read(commands)[..., :3].astype(np.float64))
                    if i:
                        times.append(gi.gpu_ms)
                        print({k: round(v, 2) for k, v in gi.gpu_ms.items()}, f"wall {1e3 * wall:.0f} ms", file=sys.stderr)
                        walls.append(wall)
                frames = np.array(frames[1:])
                # ISM visibility of the last frame's VPLs against ray casting
                rng = np.random.default_rng(0)
                hit = np.flatnonzero(position[..., 3].ravel() == 1.0)
                pix = rng.choice(hit, 20000)
                vi = rng.integers(0, len(gi.vpls), 20000)
                b = position.reshape(-1, 4)[pix, :3]
                nb = normal.reshape(-1, 4)[pix, :3]
                a = gi.vpls["position"][vi, :3].astype(np.float64)
                front = np.einsum("nk,nk->n", b - a, gi.vpls["normal"][vi, :3]) > 1e-3 * np.linalg.norm(b - a, axis=1)
                truth = ~segments_blocked(a[front] + center, b[front] + center, scene.triangles)
                got = gi.ism.visibility(b[front], nb[front], vi[front]) > 0.5
                misclassified = float(np.mean(got != truth))
                missed, false_shadow = float(np.mean(got[~truth])), float(np.mean(~got[truth]))
                host = host_pass_times(gi, lights, commands, args.frames)
    finally:
        commands.destroy()
        name = device.record.name
        device.destroy()

    mean = frames.mean(0)
    surface = position[..., 3] == 1.0
    noise = float(np.sqrt(np.mean((frames[:, surface] - mean[surface]) ** 2)) / np.mean(mean[surface]))
    med = {k: float(np.median([t.get(k, 0.0) for t in times])) for k in PASSES}
    total = sum(med.values())
    print(f"\n{name}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: {Path(args.stage).name}, "
          f"{args.width}x{args.height}, {args.vpls} VPLs, {args.interleave}x{args.interleave} interleave, "
          f"RSM {args.rsm}^2 cube faces, VPLs sampled on the GPU, ISMs 64^2 x {args.vpls}, {args.points} points, "
          f"median of {args.frames} frames\n")
    print("GPU ms per pass (timestamps, median over frames):\n")
    print("| " + " | ".join(PASSES) + " | GPU total ms | frame wall ms (host) | noise (rel. RMS per frame) | ISM misclassified |")
    print("|" + "---|" * (len(PASSES) + 4))
    print("| " + " | ".join(f"{med[k]:.2f}" for k in PASSES) + f" | {total:.2f} | {1e3 * np.median(walls):.0f} | "
          f"{noise:.3f} | {misclassified:.4f} of {int(front.sum())} pairs (missed shadow {missed:.3f}, "
          f"false shadow {false_shadow:.3f}) |")
    print("\nHost wall ms per pass group, each in its own submission (median):\n")
    print("| " + " | ".join(host) + " |")
    print("|" + "---|" * len(host))
    print("| " + " | ".join(f"{v:.1f}" for v in host.values()) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
