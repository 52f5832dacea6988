"""The whole fuzz corpus (tests/fuzz): every malformed or hostile stage through `rbvk
bake` and, where it bakes, `rbvk render`; prints one line per failing case and a table
of cases, outcomes and time per mutation class (BENCHMARKS.md section 23).

    python benchmarks/bench_fuzz.py [--jobs 2] [--only CLASS ...] [--every N [--start K]] [--keep DIR] [--messages]

Each case runs in its own processes (tests/fuzz/harness.py); --jobs runs that many
cases at once. Exit status 1 when any case fails.
"""
from __future__ import annotations

import argparse
import collections
import shutil
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import tests.conftest  # noqa: E402,F401 - the checkout's rbvk.usd_io and rbvk.cli

from tests.fuzz.harness import PASSING, run_case  # noqa: E402
from tests.fuzz.mutations import corpus  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--only", nargs="*", default=None, help="mutation classes to run")
    ap.add_argument("--every", type=int, default=1, help="run every N-th case only")
    ap.add_argument("--start", type=int, default=0, help="with --every: the first case to run")
    ap.add_argument("--keep", type=Path, default=None, help="keep the failing cases' folders here")
    ap.add_argument("--messages", action="store_true", help="print every case's outcome and message")
    args = ap.parse_args()
    cases = [c for c in corpus() if args.only is None or c.klass in args.only][args.start::args.every]
    work = Path(tempfile.mkdtemp(prefix="rbvk-fuzz-"))
    start = time.perf_counter()

    def one(case):
        result = run_case(case, work / case.name)
        if args.messages:
            print(f"{case.name}: {result.outcome}: " + " / ".join(result.detail.splitlines()[:2]), flush=True)
        if result.outcome not in PASSING:
            print(f"FAIL {case.name}: {result.outcome}: {' | '.join(result.notes)}\n    "
                  + result.detail.replace("\n", "\n    "), flush=True)
            if args.keep:
                shutil.copytree(work / case.name, args.keep / case.name, dirs_exist_ok=True)
        shutil.rmtree(work / case.name, ignore_errors=True)
        return result

    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(one, cases))
    shutil.rmtree(work, ignore_errors=True)
    print_table(results, time.perf_counter() - start, args.jobs)
    return int(any(r.outcome not in PASSING for r in results))


def print_table(results, wall: float, jobs: int) -> None:
    kinds = ["rendered", "baked, render refused", "refused", "failed"]
    rows = collections.defaultdict(lambda: collections.Counter())
    secs = collections.defaultdict(float)
    for r in results:
        rows[r.case.klass][r.outcome if r.outcome in PASSING else "failed"] += 1
        secs[r.case.klass] += r.seconds
    print(f"\n| class | cases | {' | '.join(kinds)} | s (sum) |")
    print("|---|---:|" + "---:|" * len(kinds) + "---:|")
    for klass in sorted(rows):
        c = rows[klass]
        print(f"| {klass} | {sum(c.values())} | " + " | ".join(str(c[k]) for k in kinds) + f" | {secs[klass]:.0f} |")
    total = collections.Counter()
    for c in rows.values():
        total.update(c)
    print(f"| **all** | {len(results)} | " + " | ".join(str(total[k]) for k in kinds)
          + f" | {sum(secs.values()):.0f} |")
    print(f"\n{len(results)} cases in {wall:.0f} s wall ({jobs} at once)")


if __name__ == "__main__":
    sys.exit(main())
