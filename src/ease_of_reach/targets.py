"""Scenes of several targets (``target:`` a list, e.g. a cup and a bottle, each with a ``weight``).

Each target's map is the single-target map of :meth:`~ease_of_reach.scene.Scene.for_target`: that
target to grasp, the other targets obstacles (when the arm grasps the cup the bottle is in its way), on
the scene's grid (the same cells in the world for every target: the grid is centred on the first
target unless ``grid.center`` says otherwise). The maps are then combined:

* **weighted** (the combined map): ERS_w(p) = Σ_i w_i ERS_i(p) / Σ_i w_i. Each ERS_i is normalised by
  its own target's best empty-scene base (Eq. 2), so 1 means every target as easy to grasp from p as
  from its best base with nothing on the table;
* **min**: ERS_min(p) = min_i ERS_i(p), how easy the hardest target is from p.

A scene of one target is left to the single-target functions (:func:`ease_of_reach.estimate.estimate`,
:func:`ease_of_reach.exact.compute_exact`); the functions here accept it too (one map, the combined
map the same). Lengths are metres, angles radians.
"""

from __future__ import annotations

import time

import numpy as np

from .estimate import estimate_targets  # noqa: F401  (the estimate's, named here beside the exact engine's)
from .target_maps import OBJECTIVES, TargetMaps, combine, combine_values, target_dir_name  # noqa: F401

__all__ = ["OBJECTIVES", "TargetMaps", "combine", "combine_values", "estimate_targets", "compute_exact_targets",
           "target_dir_name", "verify_targets"]


def compute_exact_targets(scene, options=None, seed: int = 0, workers: int | None = None, progress: bool = False,
                          cache_dir=None, use_cache: bool = True, packaged: bool = True,
                          executor=None) -> TargetMaps:
    """The exact map of every target of ``scene`` (:func:`~ease_of_reach.exact.compute_exact` of
    ``scene.for_target(i)``, one worker pool for all of them; arguments as there) and their combinations.
    Each target's ERS is its CDGT over the maximum of its own empty scene on this grid (Eq. 2)."""
    import os

    from .exact import ExactOptions, compute_exact, own_executor

    options = options or ExactOptions()
    t0 = time.perf_counter()
    n = workers or os.cpu_count() or 1
    results = []
    with own_executor(executor, n) as ex:
        for i in range(len(scene.targets)):
            results.append(compute_exact(scene.for_target(i), options, seed, progress=progress, cache_dir=cache_dir,
                                         use_cache=use_cache, packaged=packaged, executor=ex))
    maps = [r.map for r in results]
    combined, minimum = combine(scene, maps, time.perf_counter() - t0)
    combined.meta["combined"]["cdgt_max_empty"] = [int(m.cdgt_max_empty) for m in maps]  # each one's denominator
    return TargetMaps(scene, maps, combined, minimum, results)


def verify_targets(scene, bases, seed: int = 0, objective: str = "weighted", options=None) -> list[dict]:
    """The exact engine at each arm base of ``bases`` for every target of ``scene`` (each on
    ``scene.for_target(i)``, :func:`~ease_of_reach.exact.verify_bases`: its CDGT, ERS over its own
    empty scene's maximum on the scene's grid, and each direction's status). Per base: ``{"base_xy",
    "objective", "ers"`` (the ``objective``'s combination), ``"ers_weighted", "ers_min", "targets": [...]}``."""
    from .exact import verify_bases

    bases = [tuple(map(float, b)) for b in bases]
    per = [verify_bases(scene.for_target(i), bases, seed, options) for i in range(len(scene.targets))]
    w = scene.weights
    out = []
    for j, b in enumerate(bases):
        checks = [{"index": i, "weight": float(scene.targets[i].weight), **per[i][j]} for i in range(len(per))]
        ers = np.array([c["ers"] for c in checks], dtype=float)
        out.append({"base_xy": [b[0], b[1]], "objective": objective,
                    "ers": float(combine_values(ers, w, objective)), "ers_weighted": float(combine_values(ers, w)),
                    "ers_min": float(ers.min()), "targets": checks})
    return out
