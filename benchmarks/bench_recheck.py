"""CPU time of the exact engine's re-check of cached records (Eq. 1), in one process, to compare two versions.

    nice -n 10 .venv/bin/python benchmarks/bench_recheck.py [SCENE ...] [--repeat 3]
    PYTHONPATH=/path/to/other/checkout/src .venv/bin/python benchmarks/bench_recheck.py   # the other code

For each scene (default: Table 1's scenes 1, 4 and 7) one evaluator re-checks every cell of the grid
from the empty scene's cached records (``CellEvaluator.evaluate_task``: the re-check of the cached
motions, then the re-evaluation of those an obstacle blocks), timed by ``time.process_time`` (the CPU
time of this process, which moves far less with a shared machine's other jobs than the wall time
does); the first pass is a warm-up (IK memo, coal checkers). Prints each scene's best and median
pass in seconds and the sum of the per-cell status codes (the same in both versions: the answers).
Run two versions alternately (A, B, A, B).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent / "scenes"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", default=[str(HERE / f"scene{k}.yaml") for k in (1, 4, 7)])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()

    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.engine import empty_records
    from ease_of_reach.exact.evaluator import CellEvaluator, cell_tasks
    from ease_of_reach.planning import silence_leak_warnings
    from ease_of_reach.scene import load_scene

    silence_leak_warnings()
    opts = ExactOptions()
    total = 0.0
    for path in args.scenes:
        scene = load_scene(path)
        cached, _ = empty_records(scene, opts, 0)
        x, y = scene.grid_xy()
        tasks = cell_tasks(scene, opts, x, y, 0, cached)
        ev = CellEvaluator(scene, opts)
        times, codes = [], 0
        try:
            for k in range(args.repeat + 1):
                # fresh records each pass: the swept boxes kept on the record objects are part of the work
                fresh = [t._replace(cached=[dataclasses.replace(r) for r in t.cached]) for t in tasks]
                t0 = time.process_time()
                out = [ev.evaluate_task(t) for t in fresh]
                dt = time.process_time() - t0
                if k:
                    times.append(dt)
                codes = sum(r.status for recs in out for r in recs)
        finally:
            ev.close()
        times.sort()
        total += times[0]
        print(f"{Path(path).stem}: {len(tasks)} cells, best {times[0]:.3f} s, median {times[len(times) // 2]:.3f} s "
              f"CPU; status sum {codes}", flush=True)
    print(f"sum of the best passes: {total:.3f} s CPU")


if __name__ == "__main__":
    main()
