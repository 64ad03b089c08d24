"""Where a new scene's re-plan (``body.paths``) spends its time: the UR5's bottle scenes (issue 29).

For each scene of ``ur5_bottle_are.py`` the estimate is run once with the re-plan replaced by a recorder
(so the pairs it would re-plan, the body check's counted pairs on the model's own 20 x 20 empty map, are
known without planning), then :func:`~ease_of_reach.blocking.paths.lost_pairs` is timed on them, its
answer never read from the user cache:

* in this process (``workers=1``), with counts: the cells re-checked, the grasps, the directions the
  engine evaluates afresh (an obstacle meets the cached motions), the RRT-Connect queries found and
  failed with their CPU time, the straight lines (free or not) with theirs, and the rest (the compiled
  re-check of the cached motions, IK, the approach checks, the evaluator's set-up);
* on ``--workers`` processes (default 2): wall time and the CPU time of this process and of the
  engine's worker processes together (read from ``/proc``; ``time.process_time`` alone sees only this process,
  which plans nothing then), and whether the dropped pairs are the same array.

    ERS_CACHE_DIR=/tmp/ers-cache-x nice -n 10 python benchmarks/ur5_paths_cost.py [--iterations 1500] [--workers 2]
        [--scenes bottle1 bottle2 bottle3] [--cells 12]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def _recorded_inputs(scene, model) -> tuple:
    """The arguments the estimate of ``scene`` passes to ``lost_pairs`` (nothing planned: the recorder
    answers "nothing lost")."""
    import numpy as np

    from ease_of_reach.blocking import paths
    from ease_of_reach.estimate import estimate

    got = {}
    real = paths.lost_pairs

    def record(empty_key, obstacles, cup_xy, counted, check, **kw):
        got["args"] = (empty_key, list(obstacles), tuple(cup_xy), np.array(counted, dtype=bool), check)
        return np.zeros(np.shape(counted), dtype=bool)

    paths.lost_pairs = record
    try:
        estimate(scene, model)
    finally:
        paths.lost_pairs = real
    return got["args"]


def _counted_run(args) -> tuple:
    """``lost_pairs`` in this process with its work counted: (lost, CPU seconds, counts and the wall time)."""
    import ease_of_reach.exact.evaluator as evaluator
    import ease_of_reach.planning as planning
    from ease_of_reach.blocking.paths import lost_pairs

    rrt, lines, fresh = [], [], [0]
    plan, segment, direction = planning.Planner.plan, evaluator.CellEvaluator.segment_free, \
        evaluator.CellEvaluator._evaluate_direction

    def timed_plan(self, start, goal, seed=None):
        t = time.process_time()
        p = plan(self, start, goal, seed)
        rrt.append((p is not None, time.process_time() - t))
        return p

    def timed_segment(self, a, b, approach=False):
        t = time.process_time()
        free = segment(self, a, b, approach)
        lines.append((free, time.process_time() - t))
        return free

    def counted_direction(self, *a, **k):
        fresh[0] += 1
        return direction(self, *a, **k)

    planning.Planner.plan, evaluator.CellEvaluator.segment_free = timed_plan, timed_segment
    evaluator.CellEvaluator._evaluate_direction = counted_direction
    try:
        c, t = time.process_time(), time.perf_counter()
        lost = lost_pairs(*args, keep=False, progress=False, workers=1)
        cpu, wall = time.process_time() - c, time.perf_counter() - t
    finally:
        planning.Planner.plan, evaluator.CellEvaluator.segment_free = plan, segment
        evaluator.CellEvaluator._evaluate_direction = direction
    return lost, cpu, {"rrt": rrt, "lines": lines, "fresh": fresh[0], "wall": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=1500, help="RRT-Connect's budget of one query")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cells", type=int, default=12)
    ap.add_argument("--scenes", nargs="*", default=None)
    args = ap.parse_args()

    import numpy as np

    from ease_of_reach.blocking.paths import PathCheck, lost_pairs
    from ease_of_reach.estimate import load_model, shipped_model_path
    from ease_of_reach.scene import scene_from_dict
    from ur5_bottle_are import SCENES, cpu_with_workers, scene_dict

    model = load_model(shipped_model_path(arm="ur5")).with_paths(PathCheck(args.iterations))
    for name in args.scenes or list(SCENES):
        inputs = _recorded_inputs(scene_from_dict(scene_dict(name, "ur5", args.cells)), model)
        counted = inputs[3]
        lost, cpu, n = _counted_run(inputs)
        found = [t for ok, t in n["rrt"] if ok]
        failed = [t for ok, t in n["rrt"] if not ok]
        free = sum(1 for ok, _ in n["lines"] if ok)
        t_lines = sum(t for _, t in n["lines"])
        rest = cpu - sum(found) - sum(failed) - t_lines
        print(f"{name}: {int(counted.any(axis=0).sum())} cells, {int(counted.sum())} grasps, {n['fresh']} directions "
              f"evaluated afresh, {int(lost.sum())} dropped; one process {cpu:.1f} s CPU ({n['wall']:.1f} s wall): RRT-Connect found "
              f"{len(found)} ({sum(found):.1f} s, median {1e3 * float(np.median(found or [0])):.0f} ms), failed "
              f"{len(failed)} ({sum(failed):.1f} s), straight lines {len(n['lines'])} ({free} free, {t_lines:.1f} s), "
              f"the rest {rest:.1f} s", flush=True)
        c, t = cpu_with_workers(), time.perf_counter()
        again = lost_pairs(*inputs, keep=False, progress=False, workers=args.workers)
        wall, cpu_all = time.perf_counter() - t, cpu_with_workers() - c
        print(f"    on {args.workers} processes: {wall:.1f} s wall, {cpu_all:.1f} s CPU with the workers; "
              f"the same pairs dropped: {bool(np.array_equal(again, lost))}", flush=True)


if __name__ == "__main__":
    main()
