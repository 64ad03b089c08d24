"""How many fine cells a new target's first placement computes, round by round, and how many it needs.

    .venv/bin/python benchmarks/fine_rounds.py [SCENE] [--arm NAME|FILE] [--cache DIR] [--json OUT]

The placement of a scene whose target or mount the package never saw reads its estimate between the
10 cm cells from a 2 cm fine map that the exact engine computes only where the placement reads it
(:class:`ease_of_reach.estimate.LazyFineMap`, :func:`ease_of_reach.placement.exact_picks`: the picks'
reading points computed, the bases rescored, the search run again until the picks' scores are the
engine's). This prints, for one scene from an empty cache (default: a new temporary folder), each round
that screened or computed fine cells (:meth:`~ease_of_reach.estimate.LazyFineMap.screen`, where the
code has it, or the engine): the cells of the computed scene (the quadrant where the scene turns
alike), those where the bound leaves a direction, and the round's wall time; the fine cells computed
and screened in all; the robust score's calls (one a round's rescoring); the placement's CPU time
(this process and its workers, ``RUSAGE_CHILDREN``, the workers stopped after the placement) and
wall time; and the floor: the cells the final picks' reading points read (the best pose and every
runner-up), which any method computes. ``SCENE`` defaults to the default scene with a bottle
(``bench_new_target.py``'s). The estimator and the scene's preparation (its own 20 x 20 empty map,
the body check) are computed first and not counted. Runs on main's code too (``PYTHONPATH``), which
has no screen.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from bench_new_target import scene_arguments, scene_of, use_cache


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + r.ru_utime + r.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    scene_arguments(ap)
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args()
    tmp = use_cache(args.cache, "ers-fine-rounds-")

    from ease_of_reach.estimate import estimator, load_model
    from ease_of_reach.exact.executor import shutdown_workers
    from ease_of_reach.placement import PlacementOptions, place, reading_points

    scene = scene_of(args.scene, args.arm)
    est = estimator(load_model(arm=scene.arm.name), scene=scene)
    prepared = est.prepare(scene)
    shutdown_workers()
    lazy = getattr(getattr(prepared.estimator, "empty", None), "lazy", None)
    if lazy is None:
        print("this scene's estimate has no fine map computed where it is read", file=sys.stderr)
        return 1

    rounds = []
    compute, screen = type(lazy)._compute, getattr(type(lazy), "_screen", None)

    def counted(self, cells):
        self._setup()
        engine = int(sum(bool((self.part_bound[:, iy, ix] > 0.5).any()) for ix, iy in cells))
        t0 = time.perf_counter()
        compute(self, cells)
        rounds.append({"kind": "engine", "cells": int(len(cells)), "bound_allows": engine,
                       "wall_s": time.perf_counter() - t0})

    def screened(self, cells):
        t0 = time.perf_counter()
        screen(self, cells)
        rounds.append({"kind": "screen", "cells": int(len(cells)), "bound_allows": None,
                       "wall_s": time.perf_counter() - t0})

    from ease_of_reach import placement as P

    scoring = {"calls": 0, "wall_s": 0.0}
    robust = P.robust_ers

    def timed_robust(*a, **k):  # the robust score, the larger part of a round's rescoring
        t0 = time.perf_counter()
        try:
            return robust(*a, **k)
        finally:
            scoring["calls"] += 1
            scoring["wall_s"] += time.perf_counter() - t0

    P.robust_ers = timed_robust
    type(lazy)._compute = counted
    if screen is not None:
        type(lazy)._screen = screened
    c0, t0 = _cpu(), time.perf_counter()
    result = place(scene, model=est)
    shutdown_workers()
    cpu, wall = _cpu() - c0, time.perf_counter() - t0
    picks = [p for p in [result.best, *result.runners_up] if p is not None]
    at = reading_points(np.array([p.base_xy for p in picks]).reshape(-1, 2), PlacementOptions().localisation_sigma)
    flat = lazy.cells(at - prepared.cup_xy)
    flat = flat[~lazy.coarse.ravel()[flat]]
    need = lazy.part_of(flat) if len(flat) else np.zeros((0, 2), dtype=int)
    need_engine = int(sum(bool((lazy.part_bound[:, iy, ix] > 0.5).any()) for ix, iy in need))
    need_dirs = int(sum(int((lazy.part_bound[:, iy, ix] > 0.5).sum()) for ix, iy in need))
    need_ok = int(sum(int(lazy.part[:, iy, ix].sum()) for ix, iy in need))
    out = {"scene": str(args.scene or "default scene with a bottle"), "arm": scene.arm.name or "jaco",
           "when": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "load": os.getloadavg()[0],
           "machine": f"{platform.platform()}, {os.cpu_count()} cores", "rounds": rounds,
           "computed_cells": int(lazy.computed_cells), "placement_cpu_s": cpu, "placement_wall_s": wall,
           "picks": len(picks), "floor_cells": int(len(need)), "floor_engine_cells": need_engine,
           "floor_bound_directions": need_dirs, "floor_ok_directions": need_ok,
           "best": None if result.best is None else [*map(float, result.best.base_xy), float(result.best.yaw),
                                                      float(result.best.ers), float(result.best.robust_ers)]}
    print(f"{out['scene']}; the arm {out['arm']}; {out['machine']}; {out['when']}; load {out['load']:.2f}")
    print("\n| round | what | fine cells | the bound allows a direction | wall s |\n|---|---|---|---|---|")
    for i, r in enumerate(rounds):
        print(f"| {i + 1} | {r['kind']} | {r['cells']} | {'' if r['bound_allows'] is None else r['bound_allows']} "
              f"| {r['wall_s']:.2f} |")
    out["screened_cells"] = int(getattr(lazy, "screened_cells", 0))
    out["robust_calls"], out["robust_wall_s"] = scoring["calls"], scoring["wall_s"]
    print(f"\nthe robust score computed {scoring['calls']} times, {scoring['wall_s']:.2f} s wall in all")
    print(f"\nin all {out['computed_cells']} fine cells computed by the engine, {out['screened_cells']} screened; "
          f"the placement {cpu:.1f} CPU s, {wall:.1f} s wall")
    print(f"the floor: the {len(picks)} picks' reading points read {len(need)} fine cells of the computed scene "
          f"({need_engine} with a direction the bound allows; {need_dirs} (cell, direction) pairs allowed, "
          f"{need_ok} reached)")
    print(f"best: {out['best']}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1))
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
