"""A new scene's and one moved obstacle's estimate with the hand's sweep compiled and in NumPy, paired in one
process (CPU ms), to see a saving smaller than the machine's spells between processes.

    nice -n 5 .venv/bin/python benchmarks/paired_hand_sweep.py [SCENE] [--pairs 60]

Estimates SCENE (default: Table 1's scene 7) once and three new scenes (warm-up), then ``--pairs`` times
both readings of the hand's sweep (``blocking.hand.hand_blocked``: the compiled column test,
``arm.kernels.hand_columns``, or its NumPy twin, the order alternating): a new scene (every obstacle moved by
a distance no call used, ``evaluate.shifted``) and that scene with one obstacle moved, each timed in CPU time
(this process and its workers, :func:`cpu_time.cpu_with_workers`). Prints each reading's median and minimum
and the median of the paired differences (NumPy minus compiled), ms. Both readings mark the same sweeps
(``tests/test_directional.py``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cpu_time import cpu_with_workers

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "scene7.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE))
    ap.add_argument("--pairs", type=int, default=60)
    args = ap.parse_args()
    from ease_of_reach.arm import kernels
    from ease_of_reach.estimate import estimate
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.scene import load_scene

    compiled = kernels.hand_columns
    if kernels._LIB is None:
        raise SystemExit("the compiled kernels are not built: nothing to compare")
    readings = {1: compiled, 0: lambda *a, **k: None}  # None: hand_blocked runs its NumPy test
    scene = load_scene(args.scene)
    estimate(scene, None)
    for _ in range(3):
        estimate(shifted(scene), None)
    cpu = {(m, k): [] for m in readings for k in ("new", "moved")}
    try:
        for i in range(args.pairs):
            for m in ((0, 1) if i % 2 else (1, 0)):  # each reading its own scenes, no memo has seen them
                kernels.hand_columns = readings[m]
                s = shifted(scene)
                t = cpu_with_workers()
                estimate(s, None)
                cpu[(m, "new")].append(cpu_with_workers() - t)
                s = shifted(s, [0])
                t = cpu_with_workers()
                estimate(s, None)
                cpu[(m, "moved")].append(cpu_with_workers() - t)
    finally:
        kernels.hand_columns = compiled
    for kind in ("new", "moved"):
        a, b = np.array(cpu[(0, kind)]) * 1e3, np.array(cpu[(1, kind)]) * 1e3
        print(f"{'new scene' if kind == 'new' else 'one obstacle moved'}: NumPy {np.median(a):.2f} (min {a.min():.2f}) ms, "
              f"compiled {np.median(b):.2f} (min {b.min():.2f}) ms; the paired differences' median {np.median(a - b):.2f} ms "
              f"(CPU, {args.pairs} pairs)")


if __name__ == "__main__":
    main()
