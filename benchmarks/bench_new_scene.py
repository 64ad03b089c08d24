"""CPU time of the default estimate for a new scene and for one obstacle moved, to compare two versions.

    nice -n 10 .venv/bin/python benchmarks/bench_new_scene.py [SCENE] [--repeat 15]
    PYTHONPATH=/path/to/other/checkout/src .venv/bin/python benchmarks/bench_new_scene.py   # the other code

A process estimates SCENE (default: Table 1's scene 7) once and three new scenes (warm-up), then
``--repeat`` times: a new scene (every obstacle moved by a distance no call used: ``evaluate.shifted``,
so no memo knows it) and the previous scene with one obstacle moved, each timed in CPU time (this
process's and its live worker processes', :func:`cpu_time.cpu_with_workers`: a model that re-plans,
``body.paths``, plans on the engine's workers; on a shared machine CPU time moves far less with the
other jobs than the wall time does). Prints the medians and minima in milliseconds. Run two versions
alternately (A, B, A, B) to compare them; ``bench_user_cost.py`` gives the same rows in wall time.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cpu_time import cpu_with_workers

DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "scene7.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default=str(DEFAULT_SCENE))
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args()
    from ease_of_reach.estimate import estimate
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.scene import load_scene

    scene = load_scene(args.scene)
    estimate(scene, None)
    for _ in range(3):
        estimate(shifted(scene), None)
    new, moved = [], []
    for _ in range(args.repeat):
        s = shifted(scene)
        t = cpu_with_workers()
        estimate(s, None)
        new.append(cpu_with_workers() - t)
        s = shifted(scene, [0])
        t = cpu_with_workers()
        estimate(s, None)
        moved.append(cpu_with_workers() - t)
    new.sort()
    moved.sort()
    print(f"new scene {new[len(new) // 2] * 1e3:.1f} ms (min {new[0] * 1e3:.1f}); "
          f"one obstacle moved {moved[len(moved) // 2] * 1e3:.1f} ms (min {moved[0] * 1e3:.1f}); CPU time, "
          f"median of {args.repeat}")


if __name__ == "__main__":
    main()
