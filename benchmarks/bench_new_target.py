"""Where the first placement of a target or mount the package never saw spends its time (issue 28).

    .venv/bin/python benchmarks/bench_new_target.py [SCENE] [--arm NAME|FILE] [--cache DIR]

What `ers place SCENE --verify` does with an empty cache, stage by stage, in one process: the
estimator for the scene (its own 20 x 20 exact empty map, and with it, in the same pass over its cells,
the grasps the body check reads: the top grasp's rolls, the home branches, the other IK branches;
the hand's sweep to its target), the scene prepared (the arm's body at those grasps against the
scene's obstacles), the placement (the fine map between the cells, computed where the placement reads
it), and the exact check of the chosen base. (Before the one pass, the grasps were computed in the
second stage, after the map.) ``SCENE`` defaults to the default scene with a bottle
(radius 3.2 cm, height 16 cm) as its target. ``--cache``: the empty-map cache folder (default: a new
temporary folder, removed afterwards: the cache empty). The exact engine's worker processes are
stopped after each stage so that their CPU time is counted in it (``RUSAGE_CHILDREN``); a stage's
wall time includes their start (about 0.4 s). CPU time is the figure to compare on a shared
machine: the other engineers' jobs slow the wall clock, not the work. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import sys
import tempfile
import time
from datetime import date
from pathlib import Path

BOTTLE = {"position": [0.0, 0.0], "radius": 0.032, "height": 0.16}


def scene_of(path, arm):
    """The scene at ``path`` (None: the default scene with :data:`BOTTLE` as its target), its arm set to
    ``arm`` (None: the scene's)."""
    from ease_of_reach.scene import load_default_scene, load_scene, scene_from_dict

    if path is not None:
        scene = load_scene(path)
    else:
        d = load_default_scene().to_dict()
        d["target"] = dict(BOTTLE)
        scene = scene_from_dict(d)
    return scene.with_arm(arm)


def scene_arguments(ap: argparse.ArgumentParser) -> None:
    """The scene, ``--arm`` and ``--cache`` arguments of the new-target benchmarks (this and
    ``fine_rounds.py``)."""
    ap.add_argument("scene", nargs="?", type=Path, default=None)
    ap.add_argument("--arm", default=None)
    ap.add_argument("--cache", type=Path, default=None)


def use_cache(cache: Path | None, prefix: str):
    """Point ``ERS_CACHE_DIR`` at ``cache``, or at a new temporary folder (the cache empty): the
    ``TemporaryDirectory`` to clean up, or None."""
    tmp = None
    if cache is None:
        tmp = tempfile.TemporaryDirectory(prefix=prefix)
        cache = Path(tmp.name)
    os.environ["ERS_CACHE_DIR"] = str(cache)
    return tmp


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    scene_arguments(ap)
    args = ap.parse_args()
    tmp = use_cache(args.cache, "ers-new-target-")
    rows = []
    t_all, c_all = time.perf_counter(), time.process_time() + _children_cpu()

    def stage(name, fn):
        from ease_of_reach.exact.executor import shutdown_workers

        t, c = time.perf_counter(), time.process_time() + _children_cpu()
        out = fn()
        shutdown_workers()
        rows.append((name, time.perf_counter() - t, time.process_time() + _children_cpu() - c))
        return out

    def load():
        from ease_of_reach.estimate import load_model

        scene = scene_of(args.scene, args.arm)
        return scene, load_model(arm=scene.arm.name)

    scene, model = stage("imports, the scene, the model file", load)
    from ease_of_reach.estimate import estimator
    from ease_of_reach.exact import verify_bases
    from ease_of_reach.placement import place

    est = stage("the scene's own 20 x 20 exact empty map and its grasps (rolls, homes, other IK branches), "
                "the hand's sweep", lambda: estimator(model, scene=scene))
    prepared = stage("the arm's body at its grasps, the scene's obstacles checked", lambda: est.prepare(scene))
    result = stage("the placement (its fine map where it reads it)", lambda: place(scene, model=est))
    lazy = getattr(getattr(prepared.estimator, "empty", None), "lazy", None)
    fine_cells = None if lazy is None else lazy.computed_cells
    check = stage("the exact check of the chosen base (--verify)",
                  lambda: verify_bases(scene, [result.best.base_xy])[0] if result.best else None)
    wall, cpu = time.perf_counter() - t_all, time.process_time() + _children_cpu() - c_all
    print(f"new target; {platform.platform()}, {os.cpu_count()} cores; {date.today()}; load average "
          f"{os.getloadavg()[0]:.2f}; the arm {scene.arm.name or 'jaco'}; the target {scene.target.model_dump(mode='json', exclude_defaults=True)}")
    print("\n| stage | wall s | CPU s (with the workers) |\n|---|---|---|")
    for name, w, c in rows:
        print(f"| {name} | {w:.1f} | {c:.1f} |")
    print(f"| **in all** (this process; Python's own start not included) | **{wall:.1f}** | **{cpu:.1f}** |")
    if fine_cells is not None:
        print(f"\nfine cells computed: {fine_cells} (of {lazy.computed.grid.cells ** 2} in the scene the engine computes)")
    if result.best is not None:
        b = result.best
        print(f"best base ({b.base_xy[0]:.3f}, {b.base_xy[1]:.3f}) m, ERS_est {b.ers:.3f}, robust {b.robust_ers:.3f}; "
              f"exact ERS {check['ers']:.3f}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
