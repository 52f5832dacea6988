"""The exchange loop's chain step, fused against separate, in one run.

A chain step of stochastic iteration (rbvk.bake.iteration) uploads the source radiance,
clears the accumulators, traces one batch of directions and reads the accumulators
back. This bakes the Cornell box (stochastic iteration, a fixed number of directions,
no target error) with `chain_step="fused"` (one submission, no count pass while the node
buffer fits: rbvk.passes.exchange_step) and `"separate"` (the earlier path: a submission
and a fence wait for each, an exact count before every build), alternating, `--repeat`
times each, and reports per chain step and per direction:

- wall time of `Transport.gather` (the whole chain step) and of `trace_batch` in it;
- GPU time per stage from the tracer's timestamps (count, clear, raster, walk, exchange);
- the raster limit: the tracer's plain list-append raster of one direction of the same
  bake (clear + append, the probe of shared/docs/measured-limits.md), and its ratio to
  the wall time per direction inside a real batch;
- each pass of that direction alone, timed over back-to-back submissions when the
  exchange loop ends (one pass a submission: lavapipe's timestamps do not bracket
  compute dispatches within a long command buffer, so the per-stage GPU times above are
  indicative only): append raster, the count pass's counter-only raster, walk, and the
  exchange with and without the per-deposit sample count (`count_samples`, toggled
  through the uniform, alternating).

The irradiance of the two paths is compared (same seed: same directions and jitter).

    python benchmarks/bench_chain_step.py --directions 1024 --repeat 2
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))


def main(argv=None) -> int:
    os.environ.setdefault("RBVK_VALIDATION", "0")  # benchmarks run without validation
    import conftest  # noqa: F401  (maps cli/ and usd_io/ into rbvk in a checkout)

    from bench_bundle import batch_seconds
    from rbvk.bake import loop, solver
    from rbvk.bake.pipeline import BakeOptions, bake_stage
    import vulkan as vk

    from rbvk.bundle.tracer import RayBundleTracer
    from rbvk.vk import sync

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stage", default=str(Path(__file__).resolve().parent.parent / "examples" / "cornell_box.usda"))
    ap.add_argument("--directions", type=int, default=1024, help="directions of each bake (all chains)")
    ap.add_argument("--repeat", type=int, default=2, help="bakes of each path, alternating")
    ap.add_argument("--sh", default="0")
    ap.add_argument("--device", default=None)
    args = ap.parse_args(argv)

    run: dict = {}
    real_gather, real_batch, real_bake = solver.Transport.gather, RayBundleTracer.trace_batch, loop.bake

    def gather(self, *a, **kw):
        start = time.perf_counter()
        out = real_gather(self, *a, **kw)
        run["gather_s"].append(time.perf_counter() - start)
        return out

    def trace_batch(self, directions, *a, **kw):
        start = time.perf_counter()
        stats = real_batch(self, directions, *a, **kw)
        if self.consumers and getattr(self.consumers[0], "name", "") == "exchange":
            run["batch_s"].append(time.perf_counter() - start)
            run["directions"].append(len(stats))
            run["counted"].append(stats[0].counted)
            for s in stats:
                for k, v in s.gpu_ms.items():
                    run["gpu_ms"][k] = run["gpu_ms"].get(k, 0.0) + v
            run["tracer"] = self
        return stats

    def bake(*a, **kw):
        result = real_bake(*a, **kw)
        run["irradiance"] = result.irradiance
        return result

    def pass_ms(tracer, exchange) -> dict[str, float]:
        """Each pass of slot 0 of the last batch on its own, back to back (ms a pass):
        the list-append raster (the raster limit), the count pass's counter-only raster,
        the walk, and the exchange with and without the per-deposit sample count."""
        out = {}
        for variant in ("append", "counter_only"):
            cmd, _ = tracer.variant_command(variant)
            out[variant] = batch_seconds(cmd, 200.0)[0] * 1e3
        run["fragments"] = int(tracer.counters_host.view(np.uint32, 1)[0])
        tracer.variant_command("append")[0].submit()  # the lists again, for the walk
        cmd, _ = tracer.variant_command("walk")
        out["walk"] = batch_seconds(cmd, 200.0)[0] * 1e3
        cmd = tracer.commands.allocate("bench/exchange_only")
        with cmd.record() as c:
            sync.memory_barrier(c, vk.VK_PIPELINE_STAGE_ALL_COMMANDS_BIT, sync.COMPUTE,
                                vk.VK_ACCESS_MEMORY_WRITE_BIT, sync.SHADER_RW)
            exchange.record(c, tracer.plan.tiles[0], 0)
        params = exchange.target._params
        for _ in range(2):  # alternating: the uniform is read at execution, no re-recording
            for counted in (1, 0):
                params["count_samples"] = counted
                ms = batch_seconds(cmd, 200.0)[0] * 1e3
                key = "exchange_counted" if counted else "exchange"
                out[key] = min(out.get(key, ms), ms)
        params["count_samples"] = 0
        cmd.free()
        return out

    real_set_consumers = RayBundleTracer.set_consumers

    def set_consumers(self, consumers):
        # The exchange loop is over when the bake takes its consumer away; the light-map
        # target is still alive then.
        ending = [c for c in self.consumers if getattr(c, "name", "") == "exchange"]
        if ending and not consumers and "pass_ms" not in run:
            self.device.wait_idle()
            run["pass_ms"] = pass_ms(self, ending[0])
        real_set_consumers(self, consumers)

    solver.Transport.gather, RayBundleTracer.trace_batch, loop.bake = gather, trace_batch, bake
    RayBundleTracer.set_consumers = set_consumers
    results: dict[str, list[dict]] = {"separate": [], "fused": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(args.repeat):
            for mode in ("separate", "fused"):
                run.clear()
                run.update(gather_s=[], batch_s=[], directions=[], counted=[], gpu_ms={})
                options = BakeOptions(output=Path(tmp) / "cornell.baked.usda", directions=args.directions,
                                      target_error=None, device=args.device, solver="iteration", sh=args.sh,
                                      chain_step=mode)
                summary = bake_stage(Path(args.stage), options)
                run.pop("tracer", None)
                results[mode].append(dict(run, summary=summary))
                steps, dirs = len(run["gather_s"]), sum(run["directions"])
                print(f"{mode}: {summary.seconds:.1f} s bake, {steps} chain steps, "
                      f"{1e3 * sum(run['gather_s']) / dirs:.2f} ms/dir", file=sys.stderr)

    s0 = results["separate"][0]["summary"]
    print(f"\n{s0.device}, {time.strftime('%Y-%m-%d')}, `{' '.join(sys.argv)}`: {Path(args.stage).name}, "
          f"atlas {s0.atlas[0]}x{s0.atlas[1]}, bundles {s0.bundle_res}^2, {args.directions} directions a bake, "
          f"{args.repeat} bakes a path, alternating, load average {os.getloadavg()[0]:.1f}\n")
    stages = sorted({k for rs in results.values() for r in rs for k in r["gpu_ms"]})
    print("| path | chain steps | steps counted first or after an overflow | wall ms/step | wall ms/dir: step | wall ms/dir: trace_batch | "
          + " | ".join(f"GPU {k} ms/dir" for k in stages)
          + " | raster limit ms/dir | raster limit / step wall per dir |")
    print("|---" * (8 + len(stages)) + "|")
    per_dir = {}
    for mode, rs in results.items():
        dirs = sum(sum(r["directions"]) for r in rs)
        steps = sum(len(r["gather_s"]) for r in rs)
        step_ms = 1e3 * sum(sum(r["gather_s"]) for r in rs)
        batch_ms = 1e3 * sum(sum(r["batch_s"]) for r in rs)
        gpu = {k: sum(r["gpu_ms"].get(k, 0.0) for r in rs) / dirs for k in stages}
        raster = float(np.median([r["pass_ms"]["append"] for r in rs]))
        per_dir[mode] = step_ms / dirs
        counted = sum(sum(r["counted"]) for r in rs)
        print(f"| {mode} | {steps} | {counted} | {step_ms / steps:.1f} | {step_ms / dirs:.2f} | {batch_ms / dirs:.2f} | "
              + " | ".join(f"{gpu[k]:.2f}" for k in stages)
              + f" | {raster:.2f} | {100 * raster / (step_ms / dirs):.0f} % |")
    passes = [r["pass_ms"] for rs in results.values() for r in rs]
    names = list(passes[0])
    print(f"\nEach pass of one direction of the last batch alone, back-to-back submissions "
          f"({results['fused'][-1]['fragments']} fragments), median over the {len(passes)} bakes:\n")
    print("| " + " | ".join(f"{k} ms" for k in names) + " | exchange: counted / not |")
    print("|---" * (len(names) + 1) + "|")
    med = {k: float(np.median([p[k] for p in passes])) for k in names}
    ratio = float(np.median([p["exchange_counted"] / p["exchange"] for p in passes]))
    print("| " + " | ".join(f"{med[k]:.2f}" for k in names) + f" | {ratio:.3f} |")
    a, b = results["separate"][-1]["irradiance"], results["fused"][-1]["irradiance"]
    scale = float(np.abs(a).max()) or 1.0
    print(f"\nfused / separate wall per direction: {per_dir['fused'] / per_dir['separate']:.3f}; "
          f"irradiance, fused against separate: max |difference| {np.abs(a - b).max() / scale:.2e} of the max, "
          f"bit-identical: {np.array_equal(a, b)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
