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
from dataclasses import dataclass, field

import numpy as np

from .errors import ErsError
from .grid import ErsMap

__all__ = ["OBJECTIVES", "TargetMaps", "combine", "combine_values", "estimate_targets", "compute_exact_targets",
           "target_dir_name", "verify_targets"]

#: What ``place`` may maximise over the targets: the weighted mean ERS, or the minimum over the targets.
OBJECTIVES = ("weighted", "min")


def target_dir_name(i: int) -> str:
    """The folder of target ``i``'s outputs in ``--out``: ``target-<i>`` (0 is the primary)."""
    return f"target-{i}"


def combine_values(values: np.ndarray, weights: np.ndarray, objective: str = "weighted") -> np.ndarray:
    """Combine per-target values ``values`` (n_targets, ...) with ``weights`` (n_targets,): their
    weighted mean (``objective="weighted"``, weights normalised to sum 1) or their minimum (``"min"``)."""
    v = np.asarray(values, dtype=float)
    if objective == "min":
        return v.min(axis=0)
    if objective != "weighted":
        raise ErsError(f"objective: must be one of {', '.join(OBJECTIVES)} (got {objective!r})")
    w = np.asarray(weights, dtype=float)
    w = w / w.sum()
    return np.tensordot(w, v, axes=1)


@dataclass
class TargetMaps:
    """Every target's map and their combinations, on one grid: ``maps[i]`` target i's (the map of
    ``scene.for_target(i)``), ``combined`` the weighted mean (``meta["combined"]`` says so, and
    ``meta["ers_min"]`` holds the minimum over the targets), ``minimum`` the minimum (ny, nx);
    ``results`` the exact engine's results (records) per target, None for an estimate."""

    scene: object
    maps: list[ErsMap]
    combined: ErsMap
    minimum: np.ndarray
    results: list | None = field(default=None)

    @property
    def weights(self) -> np.ndarray:
        """The targets' weights, normalised to sum 1."""
        return self.scene.weights


def combine(scene, maps: list[ErsMap], seconds: float | None = None) -> tuple[ErsMap, np.ndarray]:
    """The combined map of per-target ``maps`` of ``scene`` (the weighted mean, same ``kind``, no CDGT) and
    the minimum over the targets (ny, nx). The maps must be on the same cells (they are, from
    :meth:`~ease_of_reach.scene.Scene.for_target`); else an :class:`ErsError`."""
    first = maps[0]
    for i, m in enumerate(maps[1:], start=1):
        if not (np.array_equal(m.x, first.x) and np.array_equal(m.y, first.y)):
            raise ErsError(f"target {i}: its map is not on the cells of target 0's (internal error)")
    stack = np.stack([np.asarray(m.ers, dtype=float) for m in maps])
    w = scene.weights
    ers = combine_values(stack, w, "weighted")
    minimum = stack.min(axis=0)
    meta = {"combined": {"of": "weighted mean of the targets' ERS, sum_i w_i ERS_i / sum_i w_i",
                         "targets": len(maps), "weights": [float(t.weight) for t in scene.targets],
                         "maps": [f"{target_dir_name(i)}/map.json" for i in range(len(maps))]},
            "ers_min": [[float(v) for v in row] for row in minimum]}
    if any("scene" in m.meta for m in maps):
        meta["scene"] = scene.to_dict()
    out = ErsMap(kind=first.kind, x=np.asarray(first.x), y=np.asarray(first.y), ers=ers, cdgt=None,
                 cdgt_max_empty=None, directions=first.directions,
                 seconds=float(sum(m.seconds for m in maps) if seconds is None else seconds), meta=meta)
    return out, minimum


def estimate_targets(scene, model=None, empty=None, provenance: bool = False) -> TargetMaps:
    """The ERS estimate of every target of ``scene`` (each on ``scene.for_target(i)``, by
    :func:`~ease_of_reach.estimate.estimate` with ``model``, ``empty``, ``provenance``) and their
    combinations (:class:`TargetMaps`), all on the scene's grid (m)."""
    from .estimate import estimate, estimator

    t0 = time.perf_counter()
    est = estimator(model, empty, scene)  # one model (and its arm check) for every target
    maps = [estimate(scene.for_target(i), est, provenance=provenance) for i in range(len(scene.targets))]
    combined, minimum = combine(scene, maps, time.perf_counter() - t0)
    return TargetMaps(scene, maps, combined, minimum)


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
