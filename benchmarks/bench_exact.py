"""Benchmark of the exact engine: 20 x 20 cells x 17 directions, the paper's "26 minutes a map".

    .venv/bin/python benchmarks/bench_exact.py [--workers N] [--repeat R] [--arm NAME|FILE] [--out FILE.json]

Measures, on this machine, in a fresh cache folder:
  1. the empty scene from scratch (what the shipped cache saves);
  2. the default three-obstacle scene given the cached empty map (the normal case);
  3. the same, the first map of the process: its worker processes started for it (``ers exact`` on
     the command line; rows 1, 2 and 4 reuse the workers an earlier map of the process started);
  4. the same scene with no cache at all (empty map + scene).
The workers are started once before the first row (a map of the empty scene, not timed). Prints a
Markdown table for docs/BENCHMARKS.md and writes the raw figures as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import date


def main() -> int:
    from ease_of_reach.exact import ExactOptions, compute_exact, shutdown_workers
    from ease_of_reach.planning import silence_leak_warnings
    from ease_of_reach.scene import load_default_scene

    silence_leak_warnings()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--arm", default=None, help="the arm (a shipped name or an arm file; default: the JACO)")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()

    scene = load_default_scene().with_arm(args.arm)
    opts = ExactOptions()
    cold = "3 obstacles (empty map cached), workers started for it"
    rows = {"empty (from scratch)": [], "3 obstacles (empty map cached)": [], cold: [],
            "3 obstacles (nothing cached)": []}
    facts = {}
    with tempfile.TemporaryDirectory() as cache:  # start the worker processes (not timed)
        compute_exact(scene.empty(), opts, seed=0, workers=args.workers, cache_dir=cache, packaged=False)
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            t = time.perf_counter()
            e = compute_exact(scene.empty(), opts, seed=0, workers=args.workers, cache_dir=cache, packaged=False)
            rows["empty (from scratch)"].append(time.perf_counter() - t)
            t = time.perf_counter()
            r = compute_exact(scene, opts, seed=0, workers=args.workers, cache_dir=cache, packaged=False)
            rows["3 obstacles (empty map cached)"].append(time.perf_counter() - t)
            shutdown_workers()
            t = time.perf_counter()
            r2 = compute_exact(scene, opts, seed=0, workers=args.workers, cache_dir=cache, packaged=False)
            rows[cold].append(time.perf_counter() - t)
            assert (r2.map.cdgt == r.map.cdgt).all()
            facts = {"empty_cdgt_max": int(e.map.cdgt_max_empty), "empty_cdgt_sum": int(e.map.cdgt.sum()),
                     "scene_cdgt_sum": int(r.map.cdgt.sum())}
        with tempfile.TemporaryDirectory() as cache:
            t = time.perf_counter()
            compute_exact(scene, opts, seed=0, workers=args.workers, cache_dir=cache, packaged=False)
            rows["3 obstacles (nothing cached)"].append(time.perf_counter() - t)

    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    paper = 26 * 60.0
    print(f"Exact map, 20 x 20 cells x 17 directions, arm {scene.arm.name or 'jaco'}, {args.workers} workers; "
          f"{machine}; {date.today()}")
    print("| case | median s | min s | vs paper's 26 min |")
    print("|---|---|---|---|")
    for name, ts in rows.items():
        med = statistics.median(ts)
        print(f"| {name} | {med:.2f} | {min(ts):.2f} | {paper / med:.0f}x |")
    print(json.dumps(facts))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"date": str(date.today()), "machine": machine, "workers": args.workers,
                       "seconds": rows, **facts}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
