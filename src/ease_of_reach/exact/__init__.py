"""Brute-force CDGT and ERS_act over a grid of arm base positions (the paper's ground truth).

For a base position p and each of the 17 approach directions (:mod:`ease_of_reach.grasps`), the
direction counts toward CDGT(p) when, for some IK branch:

1. the pre-grasp pose has an IK solution within the joint limits (else ``unreachable``);
2. that configuration collides with nothing, the cup included (else ``in_collision``; also every
   direction of a base whose home configuration collides in every IK branch);
3. the straight approach from pre-grasp to the grasp (contact) pose, where the open hand first
   touches the cup (:mod:`ease_of_reach.arm.contact`), IK every ``approach_step`` m on the same branch
   and collision checks every ``max_joint_step`` between, collides with nothing: the fingers may touch
   the unpadded cup, every other link keeps out of its padding (else ``approach_blocked``);
4. RRT-Connect (OMPL) connects the home configuration to the pre-grasp configuration within the
   planning budget (else ``no_path``).

The top grasp is tried at ``top_rolls`` rolls about the vertical, π/top_rolls apart, and counts if
any roll does. A direction is counted once however many branches succeed: "distinct" grasps are the paper's
approach directions π/4 apart, not IK branches. Branches are tried nearest-to-home first; at most
``max_plan_attempts`` of them are planned for, because a failed query costs its whole budget.

Speed, without changing the answer:

* IK is analytical (EAIK) and batched over all directions and approach steps of a cell.
* Before calling RRT-Connect the straight joint-space segment home → pre-grasp is checked; when it is
  free it is the path (RRT-Connect's first connection attempt would return the same segment's
  endpoints).
* The paper's Eq. 1 (obstacles only remove grasps): the empty scene's map, with every ``ok`` record's
  configuration and path, is computed once per arm/grid/settings and cached. In a scene with obstacles
  a direction that failed in the empty scene fails again, and one whose cached pre-grasp, approach and
  path stay collision-free among the obstacles is ``ok`` with that path, with no new planning. Only the
  remaining (cell, direction) pairs are evaluated from scratch, and only their IK is solved.
* A conservative sphere cover of the arm (:mod:`ease_of_reach.arm.spheres`; its loops in C,
  :mod:`ease_of_reach.arm.kernels`) proves most configurations collision-free without coal: the
  cached motions' re-check (swept spheres, bisection down to ``max_joint_step``), the straight
  segments and approaches, and RRT-Connect's edges (the same states OMPL's own validator checks, in
  one batch each: :class:`~ease_of_reach.planning.Planner`'s ``check_states``). Whatever the spheres
  cannot prove goes to coal, so every verdict is coal's, and a blocked motion is checked in bisection
  order so that it stops early.

Determinism: every (cell, direction, attempt) seeds OMPL from ``(seed, ix, iy, k, attempt)`` (plus
the roll index for the top grasp's rolls after the first), and a
query's budget is a number of RRT-Connect iterations (``planning_iterations``; the wall-clock
``planning_time`` is only a safety net), so the map depends neither on the number of workers, nor on
the order of evaluation, nor on how loaded the machine is.

The package, bottom up:

* :mod:`~ease_of_reach.exact.records`: the options, the five statuses, one (cell, direction)'s record
  (NumPy only);
* :mod:`~ease_of_reach.exact.cache`: the empty-map key, its ``.npz`` format and folders (no OMPL);
* :mod:`~ease_of_reach.exact.executor`: one way to run work in this process, on local processes or
  on Dask (the map, the dataset, the checks of a few bases);
* :mod:`~ease_of_reach.exact.evaluator`: :class:`CellEvaluator`, the four checks at one base;
* :mod:`~ease_of_reach.exact.engine`: the map (:func:`compute_exact`) and the empty scene's records;
* :mod:`~ease_of_reach.exact.checks`: the engine at a few bases (:func:`verify_bases`, :func:`check_bases`).

Every public name is importable from ``ease_of_reach.exact``; a submodule is loaded when one of its
names is first used, so that ``ExactOptions`` or the cache format do not load OMPL, coal or the arm.

Lengths are metres, angles radians.
"""

from __future__ import annotations

import importlib

#: Public name -> the submodule that defines it.
_EXPORTS = {
    **dict.fromkeys(("STATUSES", "OK", "UNREACHABLE", "IN_COLLISION", "APPROACH_BLOCKED", "NO_PATH",
                     "ENGINE_VERSION", "ExactOptions", "GraspRecord"), "records"),
    **dict.fromkeys(("default_cache_dir", "packaged_empty_dir", "empty_key", "empty_file_name", "save_empty", "library_versions",
                     "load_empty", "find_empty"), "cache"),
    **dict.fromkeys(("Executor", "Work", "Progress", "WorkerLost", "open_executor", "run_task",
                     "die_with_parent", "worker_start", "shutdown_workers", "SCHEDULER_TIMEOUT"), "executor"),
    **dict.fromkeys(("CellEvaluator", "CellTask", "cell_tasks", "reach_bound", "shared_arm", "task_seed"),
                    "evaluator"),
    **dict.fromkeys(("ExactResult", "compute_exact", "empty_records", "scene_records", "run_cells", "cell_work",
                     "evaluator_for", "own_executor"), "engine"),
    **dict.fromkeys(("BaseCheck", "check_bases", "verify_bases", "verify"), "checks"),
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
