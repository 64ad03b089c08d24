"""Benchmark of the exact check of one arm base (`ers place --verify`, the viewer's "Exact check").

    .venv/bin/python benchmarks/bench_verify.py [--bases 40] [--arm NAME|FILE]

The default scene; ``--bases`` arm bases drawn around the cup (0.3-0.7 m from it, seed 0), each
checked exactly on its own (17 directions: IK, collisions, RRT-Connect) through one in-process
executor, as the viewer does: the first check builds the evaluator (the arm's hulls from the hull
cache, the collision checker, the planner), the next ones reuse it. Prints the first check's time
and the median, 90th percentile and maximum of the others, in milliseconds.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from datetime import date


def main() -> int:
    import numpy as np

    from ease_of_reach.exact import Executor, verify_bases
    from ease_of_reach.planning import silence_leak_warnings
    from ease_of_reach.scene import load_default_scene

    silence_leak_warnings()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bases", type=int, default=40)
    ap.add_argument("--arm", default=None)
    args = ap.parse_args()
    scene = load_default_scene().with_arm(args.arm)
    rng = np.random.default_rng(0)
    c = np.asarray(scene.target.position, dtype=float)
    r = rng.uniform(0.3, 0.7, args.bases + 1)
    a = rng.uniform(-np.pi, np.pi, args.bases + 1)
    bases = c + np.column_stack([r * np.cos(a), r * np.sin(a)])
    ex = Executor(1)
    t = time.perf_counter()
    verify_bases(scene, [bases[0]], executor=ex)
    first = time.perf_counter() - t
    ts, cdgt = [], []
    for b in bases[1:]:
        t = time.perf_counter()
        v = verify_bases(scene, [b], executor=ex)[0]
        ts.append(time.perf_counter() - t)
        cdgt.append(v["cdgt"])
    ts_ms = sorted(1e3 * x for x in ts)
    print(f"exact check of one base, default scene, arm {scene.arm.name or 'jaco'}; {platform.machine()}, "
          f"{os.cpu_count()} cores, Python {platform.python_version()}; {date.today()}")
    print(f"first check (evaluator built): {1e3 * first:.0f} ms")
    print(f"next {len(ts)} checks: median {statistics.median(ts_ms):.1f} ms, 90th percentile "
          f"{ts_ms[int(0.9 * (len(ts_ms) - 1))]:.1f} ms, max {ts_ms[-1]:.1f} ms; "
          f"CDGT of the bases: {min(cdgt)}-{max(cdgt)} (mean {np.mean(cdgt):.1f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
