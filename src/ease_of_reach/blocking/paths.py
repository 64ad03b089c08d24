"""A path round the obstacles: the exact engine's own re-check at the directions the body check counts.

The body check (:mod:`.body`) counts a (cell, direction) where one of its grasps (the cached one, the
top grasp's other rolls, the other IK branches) is clear of every obstacle; it plans nothing. The exact
engine, where an obstacle meets the cached path home → pre-grasp (or the cached grasp), plans a new one
(RRT-Connect) and calls the direction ``no_path`` where it finds none. Re-checking the cached paths
alone calls too many lost (the engine re-plans most of them: docs/BLOCKING.md, "The cached path
re-checked too"), so where a model asks for it (its file's ``body.paths``) the estimate runs the
engine's own re-check (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.recheck`, the same seed,
planner and straight line first) on the pairs it would count, cell by cell of its empty map, and
drops those the engine does not reach. Where the cached path and grasp are clear that is the compiled
re-check alone; the planner runs only where an obstacle meets them. Measured on the UR5's bottle scenes
(docs/BLOCKING.md, "A path round the obstacles"): every over-estimated direction there is ``no_path``.

It is the engine at those pairs, so its cost is the engine's there: seconds of CPU for a new scene,
against a tenth of a second for the body check alone. Each scene's answer is kept in the user cache
(``paths-<hash>.npz``: the dropped pairs, under the empty map's identity, the obstacles, the pairs
asked and the budget), so a later process estimating the same scene plans nothing. Off by default
(no shipped model has it: a new scene would cost seconds). Lengths are metres, angles radians.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PathCheck:
    """How the estimate re-plans (:func:`lost_pairs`): ``iterations``, RRT-Connect's budget of one query
    (the engine's ``planning_iterations``; its default 1500); ``seed``: the engine's seed (its default 0)."""

    iterations: int = 1500
    seed: int = 0

    def __post_init__(self):
        if int(self.iterations) < 1:
            raise ValueError(f"iterations must be at least 1, not {self.iterations}")

    def to_dict(self) -> dict:
        """The model file's ``body.paths``."""
        return {"iterations": int(self.iterations), "seed": int(self.seed)}


#: Version of the ``paths-<hash>.npz`` files (:func:`lost_pairs`).
PATHS_FORMAT = 1


def lost_pairs(empty_key: tuple, obstacles, cup_xy, counted: np.ndarray, check: PathCheck,
               keep: bool = True, progress: bool = True, workers: int | None = None) -> np.ndarray:
    """(17, ny, nx) bool: the pairs of ``counted`` (17, ny, nx) bool, on the cells of the empty scene of
    ``empty_key`` (the exact engine's empty-map key: that scene's JSON, the engine settings' JSON), that
    the exact engine's re-check of the cell does not find ``ok`` with ``obstacles`` (the scene's own, as the
    engine checks them: boxes, cylinders, meshes and point clouds, world positions, in a scene whose target
    is at ``cup_xy``, m: moved with the target onto the empty scene's; a mesh's or a cloud's file is part of
    the cached answer's key by its contents). Only the cached ``ok`` records of counted pairs are re-checked; a cell with none is not
    visited. ``check``: the planner's budget and seed. ``keep``: read the answer from the user cache, or
    compute it and keep it there (a read-only cache: one line of warning, computed again next time).
    ``progress``: one line on stderr before it plans (seconds to a minute a new scene: the wait is said).
    ``workers``: the engine's local processes the cells are shared among (default: every core; the
    answer does not depend on them, the engine's seeds being per cell and direction)."""
    import hashlib

    from ..exact.cache import default_cache_dir, write_cache_npz
    from ..exact.cache import empty_key as map_key
    from ..exact.empty import empty_scene_records
    from ..exact.engine import own_executor, run_cells
    from ..exact.evaluator import CellTask
    from ..exact.records import OK, ExactOptions
    from ..fileio import load_checked_npz
    from ..planning import silence_leak_warnings
    from ..scene import scene_from_dict

    counted = np.asarray(counted, dtype=bool)
    lost = np.zeros(counted.shape, dtype=bool)
    if not counted.any() or not len(obstacles):
        return lost
    silence_leak_warnings()
    empty = scene_from_dict(json.loads(empty_key[0]), source="<empty scene>")
    shift = np.asarray(empty.target.position, dtype=float) - np.asarray(cup_xy, dtype=float)
    moved = [o.model_copy(update={"position": (float(o.position[0] + shift[0]), float(o.position[1] + shift[1]))})
             for o in obstacles]
    d = empty.to_dict()
    d["obstacles"] = [o.model_dump(mode="json") for o in moved]
    scene = scene_from_dict(d, source="<estimate's path check>")
    options = ExactOptions(**{**json.loads(empty_key[1]), "planning_iterations": int(check.iterations)})
    ident = json.dumps({"format": PATHS_FORMAT, "empty": map_key(empty, ExactOptions(**json.loads(empty_key[1])), 0),
                        "scene": hashlib.sha256(empty_key[0].encode()).hexdigest(), "obstacles": d["obstacles"],
                        "files": scene.file_hashes(), "check": check.to_dict(),
                        "counted": hashlib.sha256(np.packbits(counted).tobytes()).hexdigest(),
                        "shape": list(counted.shape)}, sort_keys=True)
    path = default_cache_dir() / f"paths-{hashlib.sha256(ident.encode()).hexdigest()[:24]}.npz"
    if keep:
        z = load_checked_npz(path)
        if z is not None and str(z.get("key")) == ident and z.get("lost") is not None and z["lost"].shape == lost.shape:
            return z["lost"].astype(bool) & counted
    records = empty_scene_records(empty_key[0], empty_key[1], False)
    todo = [((ix, iy), cached) for (ix, iy), rows in sorted(records.items(), key=lambda kv: (kv[0][1], kv[0][0]))
            if (cached := [r for r in rows if r.status == OK and counted[r.direction, iy, ix]])]
    workers = max(1, int(workers or os.cpu_count() or 1))
    if progress and todo:
        import sys

        print(f"ers: the estimate re-plans where its body check counts a direction (the model's body.paths): "
              f"the exact engine's re-check of {sum(len(c) for _, c in todo)} grasps at {len(todo)} bases, "
              f"on {workers} processes, once for this scene (seconds to a minute on 2 cores), then cached",
              file=sys.stderr, flush=True)
    gx, gy = scene.grid_xy()
    # each cell's re-check (CellEvaluator.recheck of its cached records, what evaluate_task does with them)
    tasks = [CellTask(ix, iy, float(gx[ix]), float(gy[iy]), int(check.seed), cached) for (ix, iy), cached in todo]
    with own_executor(None, workers) as ex:
        got = run_cells(scene, options, tasks, ex)
    for (ix, iy), cached in todo:
        for r, g in zip(cached, got[(ix, iy)]):
            if g.status != OK:
                lost[r.direction, iy, ix] = True
    if keep:
        write_cache_npz(path, key=np.array(ident), lost=lost)
    return lost
