"""Ray-bundle throughput: fragments appended per second against triangles and R.

For each (triangles, R) it measures, on the selected device, back-to-back batches of
about `--batch-ms` of GPU work (never single short passes: idle clocks lie):

* `append`:       the real bundle raster (linked-list append), fragments/s;
* `empty`:        the same raster with an empty fragment stage (the raster's own cost);
* `counter_only`: one global atomic per fragment (the counter's cost);
* `walk`:         the list walk (sort, relink) over lists it sorted before (its best
  case), nodes/s; and `build` (clear, append, walk: one direction's lists) less
  `append`, the walk of freshly appended lists ("fresh walk");
* `direction`:    a whole direction through `RayBundleTracer.trace()` (count pass when
  needed, every tile, walk), with the host time per direction beside the GPU time;
* `batch`:        `trace_batch()` of `--batch` directions (every build and walk in one
  reused command buffer; the exact count of each direction first only when the node
  buffer might not fit: the first batch, or after an overflow): wall and GPU time per
  direction;
  beside it the same batch with an exact count first (`recount="always"`, the earlier path);
* `raster limit`: the `append` raster's time a pass (clear + linked-list append, what the
  probe of shared/docs/measured-limits.md measured) against a whole direction: its ratio
  to `trace()`'s GPU time, and to the wall time per direction of a batch (the bake's
  path; the target is >= 70 %).

Beside the speed, each row carries the measured error of the lists of one direction
against the independent numpy ray caster (tests/reference/raycast.py) on a random sample
of pixels: fragment-count mismatches on unambiguous pixels and the largest depth error.

The scene follows shared/docs/measured-limits.md: N random triangles in a cube sized so
that a pass makes about 2 R^2 fragments (about 5 per covered pixel). Each result is
checked (fragment counts equal between variants, lists non-empty) before it is reported.

    python benchmarks/bench_bundle.py --triangles 10000 100000 --resolutions 512 1024 -o out.json
"""
from __future__ import annotations

import argparse
import builtins
import functools
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rbvk.bundle.directions import bundle_directions  # noqa: E402
from rbvk.bundle.geometry import BundleGeometry  # noqa: E402
from rbvk.bundle.tracer import RayBundleTracer  # noqa: E402
from rbvk.vk.commands import CommandPool  # noqa: E402
from rbvk.vk.device import Device  # noqa: E402
from rbvk.vk.memory import Allocation  # noqa: E402


def random_triangles(n: int, resolution: int, rng) -> np.ndarray:
    """n triangles in [-1, 1]^3 whose projections cover about twice the image plane."""
    centres = rng.uniform(-1, 1, (n, 1, 3))
    offsets = rng.uniform(-0.5, 0.5, (n, 3, 3))
    # mean projected area of a unit-size triangle along a random direction ~ E|cross|/2 * 1/2
    mean_area = np.linalg.norm(np.cross(offsets[:, 1] - offsets[:, 0], offsets[:, 2] - offsets[:, 0]), axis=1).mean() / 4
    plane = (2 * np.sqrt(3)) ** 2  # image plane of the bounding sphere of the cube
    size = np.sqrt(2 * plane / (n * mean_area))
    return centres + offsets * size


def batch_seconds(cmd, target_ms: float) -> tuple[float, int]:
    """Seconds per submission of `cmd`, from back-to-back batches lasting ~target_ms."""
    t0 = time.perf_counter()
    cmd.submit()
    single = max(time.perf_counter() - t0, 1e-5)
    reps = int(np.clip(target_ms / 1e3 / single, 1, 2000))
    samples = []
    for _ in range(3):
        t0 = time.perf_counter()
        cmd.submit(repeat=reps)
        samples.append((time.perf_counter() - t0) / reps)
    return float(np.median(samples)), reps


def measured_error(tracer, triangles, direction, samples: int, rng) -> dict:
    """Lists of `direction` against numpy ray casting through `samples` random pixels."""
    from tests.gpu.bundle_lists import collect, depth_tolerance
    from tests.reference.raycast import reference_bundle

    gpu = collect(tracer, direction)
    r = tracer.resolution
    flat = rng.choice(r * r, size=min(samples, r * r), replace=False)
    pixels = [(int(i % r), int(i // r)) for i in flat]
    ref = reference_bundle(gpu.frame, triangles, pixels=pixels)
    good = ref.evaluated & ~ref.ambiguous
    same = good & (gpu.counts == ref.counts)
    keep_g, keep_r = same[gpu.y, gpu.x], same[ref.y, ref.x]
    err = np.abs(gpu.depth[keep_g] - ref.depth[keep_r])
    tol = depth_tolerance(gpu.frame, triangles, ref.tri_id[keep_r])
    return {"error_pixels": int(good.sum()), "count_mismatches": int((good & ~same).sum()),
            "max_depth_error": float(err.max(initial=0.0)), "max_error_over_tolerance": float((err / tol).max(initial=0.0)),
            "scene_radius": float(gpu.frame.radius)}


def measure(device, commands, n_tris: int, resolution: int, directions: int, batch_ms: float, batch: int,
            rng, error_samples: int) -> dict:
    tris = random_triangles(n_tris, resolution, rng)
    row: dict = {"triangles": n_tris, "resolution": resolution}
    Allocation.reset_peak()
    with BundleGeometry(device, commands, tris) as geometry, \
            RayBundleTracer(device, geometry, resolution, benchmark_variants=True) as tracer:
        dirs = bundle_directions(directions + 1, seed=1)
        tracer.trace_all(dirs[0])  # plan and size the lists once
        per_dir = []
        for d in dirs[1:]:
            tracer.trace_all(d)
            per_dir.append(tracer.stats[-1])
        frags = np.mean([s.fragments for s in per_dir])
        row["fragments_per_pass"] = float(frags)
        row["tiles"] = tracer.plan.count
        row["direction_wall_ms"] = float(np.median([s.wall_ms for s in per_dir]))
        row["direction_host_ms"] = float(np.median([s.host_ms for s in per_dir]))
        passes = {}
        for s in per_dir:
            for k, v in s.gpu_ms.items():
                passes.setdefault(k, []).append(v)
        row["direction_gpu_ms"] = {k: float(np.median(v)) for k, v in passes.items()}
        row["count_pass_share"] = float(np.mean([s.counted for s in per_dir]))
        if tracer.plan.count == 1:
            # variant rates over the (single) tile of the last direction
            seconds = {}
            for variant in ("append", "empty", "counter_only", "build"):
                cmd, _ = tracer.variant_command(variant)
                seconds[variant], reps = batch_seconds(cmd, batch_ms)
                appended = int(tracer.counters_host.view(np.uint32, 1)[0])
                if variant in ("append", "counter_only", "build"):
                    assert appended == tracer.stats[-1].fragments, (variant, appended)
            tracer.trace_all(dirs[-1])  # rebuild the lists the walk needs
            cmd, _ = tracer.variant_command("walk")
            seconds["walk"], _ = batch_seconds(cmd, batch_ms)
            last = tracer.stats[-1].fragments
            row["ms"] = {k: v * 1e3 for k, v in seconds.items()}
            row["append_fragments"] = last
            row["append_frag_per_s"] = last / seconds["append"]
            row["empty_frag_per_s"] = last / seconds["empty"]
            row["counter_only_frag_per_s"] = last / seconds["counter_only"]
            row["walk_nodes_per_s"] = last / seconds["walk"]
            # the walk of freshly appended lists (a direction's): build (clear, append, walk) less append
            row["fresh_walk_ms"] = max(seconds["build"] - seconds["append"], 0.0) * 1e3
            row["fresh_walk_nodes_per_s"] = last / max(seconds["build"] - seconds["append"], 1e-9)
        if tracer.plan.count == 1 and batch:
            tracer.trace_batch(bundle_directions(batch, seed=2))  # record once
            # The same batch with an exact count first (recount="always": the path before
            # speculative builds), then without: A / B in one run.
            tracer.recount = "always"
            counting = tracer.trace_batch(bundle_directions(batch, seed=3))
            tracer.recount = "on_overflow"
            stats = tracer.trace_batch(bundle_directions(batch, seed=3))
            row["batch_directions"] = batch
            row["batch_counting_wall_ms_per_dir"] = float(np.mean([s.wall_ms for s in counting]))
            row["batch_wall_ms_per_dir"] = float(np.mean([s.wall_ms for s in stats]))
            row["batch_gpu_ms_per_dir"] = float(np.mean([sum(s.gpu_ms.values()) for s in stats]))
            row["batch_fragments_per_dir"] = float(np.mean([s.fragments for s in stats]))
            row["batch_counted"] = bool(stats[0].counted)  # overflowed the node buffer: counted, built again
        row["peak_gpu_bytes"] = int(Allocation.peak_bytes)
        if error_samples and n_tris <= 100_000:  # the numpy reference loops over triangles
            row.update(measured_error(tracer, tris, dirs[-1], error_samples, rng))
        row["node_capacity"] = int(tracer.capacity)
    return row


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triangles", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--resolutions", type=int, nargs="+", default=[512, 1024, 2048])
    ap.add_argument("--directions", type=int, default=5)
    ap.add_argument("--batch-ms", type=float, default=200.0)
    ap.add_argument("--batch", type=int, default=64, help="directions per trace_batch (0: skip)")
    ap.add_argument("--error-samples", type=int, default=4096, help="pixels checked against numpy (0: skip)")
    ap.add_argument("--device", default=None)
    ap.add_argument("-o", "--output", default=None)
    ap.add_argument("--report", default=None, help="print the table of a saved JSON run and exit")
    args = ap.parse_args(argv)
    if args.report:
        saved = json.loads(Path(args.report).read_text())
        print_table(saved["info"], saved["rows"])
        return 0
    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    rng = np.random.default_rng(0)
    rows = []
    with Device(args.device, validation=False) as device:
        commands = CommandPool(device, "bench/commands")
        info = {"device": device.record.name, "driver": device.record.driver,
                "api": ".".join(map(str, device.record.api_version)), "date": time.strftime("%Y-%m-%d"),
                "host": platform.node(), "python": platform.python_version(), "command": " ".join(sys.argv)}
        print(json.dumps(info), file=sys.stderr)
        for n in args.triangles:
            for r in args.resolutions:
                row = measure(device, commands, n, r, args.directions, args.batch_ms, args.batch, rng,
                              args.error_samples)
                rows.append(row)
                print(json.dumps(row), file=sys.stderr, flush=True)
        commands.destroy()
    if args.output:
        tmp = Path(args.output).with_suffix(".tmp")
        tmp.write_text(json.dumps({"info": info, "rows": rows}, indent=1))
        os.replace(tmp, args.output)
    print_table(info, rows)
    return 0


def print_table(info, rows, file=None) -> None:
    """The markdown table of BENCHMARKS.md (also: `--report out.json` reprints a saved run)."""
    print = functools.partial(builtins.print, file=file)  # noqa: A001
    print(f"\n{info['device']} ({info['driver']}, Vulkan {info['api']}), {info['date']}, `{info['command']}`\n")
    print("| triangles | R | frags/pass | tiles | append frag/s | empty frag/s | counter-only frag/s | walk nodes/s "
          "| fresh walk nodes/s "
          "| trace(): GPU ms/dir | trace(): host ms/dir | trace_batch(): wall ms/dir | trace_batch(): GPU ms/dir "
          "| trace_batch(), counting first: wall ms/dir "
          "| raster limit ms/pass (at frags/pass) | raster limit / trace() GPU | raster limit / trace_batch() wall "
          "| error: pixels checked, count mismatches, max depth error (m) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        g = lambda k: f"{r[k] / 1e6:.1f}M" if k in r else "-"  # noqa: E731
        gpu = sum(r["direction_gpu_ms"].values())
        # The raster limit per fragment (the append pass of the last direction), times
        # each measurement's own fragments per direction.
        per_frag = r.get("ms", {}).get("append", float("nan")) / r.get("append_fragments", r["fragments_per_pass"])
        limit = per_frag * r["fragments_per_pass"]

        def pct(ms: float, fragments: float) -> str:
            return f"{100 * per_frag * fragments / ms:.0f} %" if ms == ms and per_frag == per_frag else "-"
        print(f"| {r['triangles']:,} | {r['resolution']} | {r['fragments_per_pass'] / 1e6:.2f}M | {r['tiles']} | "
              f"{g('append_frag_per_s')} | {g('empty_frag_per_s')} | {g('counter_only_frag_per_s')} | "
              f"{g('walk_nodes_per_s')} | {g('fresh_walk_nodes_per_s')} | {gpu:.2f} | {r['direction_host_ms']:.2f} | "
              f"{r.get('batch_wall_ms_per_dir', float('nan')):.2f} | {r.get('batch_gpu_ms_per_dir', float('nan')):.2f} | "
              f"{r.get('batch_counting_wall_ms_per_dir', float('nan')):.2f} | "
              f"{limit:.2f} | {pct(gpu, r['fragments_per_pass'])} | "
              f"{pct(r.get('batch_wall_ms_per_dir', float('nan')), r.get('batch_fragments_per_dir', 0.0))} | "
              + (f"{r['error_pixels']}, {r['count_mismatches']}, {r['max_depth_error']:.1e} |" if "error_pixels" in r
                 else "not checked (numpy reference too slow) |"))


if __name__ == "__main__":
    sys.exit(main())
