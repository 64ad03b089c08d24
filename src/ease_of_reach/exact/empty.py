"""The exact engine's map of a scene's empty scene: the scene every estimate starts from.

An estimate of a scene starts from the exact map of the same table, target and mount with no obstacle
(Eq. 2's denominator, and the cached grasps the per-direction estimate re-checks against the obstacles).
:func:`empty_scene_for` makes that scene, :func:`empty_scene_records` gives its records per cell: from
the empty-map cache (:mod:`.cache`) or computed once on all cores and cached. Lengths are metres.
"""

from __future__ import annotations

from ..memo import cached


def empty_scene_for(scene, cells: int, spacing: float, offset: tuple[float, float] = (0.0, 0.0)):
    """``scene`` with no obstacles on a ``cells`` x ``spacing`` m grid centred on its target, or, with
    ``offset`` (m), on the target plus ``offset`` (a target whose scene's cells lie off the cells of a
    grid centred on it: :func:`~ease_of_reach.blocking.estimator.grid_shift`): the scene whose exact map
    an estimate of ``scene`` starts from. ``spacing`` and ``offset`` are rounded to 12 and 9 decimals:
    they are often read back from a map's cells (0.09999999999999998), the empty-map cache is keyed by
    the scene's numbers, and the exact check of a base (:func:`~ease_of_reach.exact.checks.verify_bases`)
    reads the map of the scene's own grid (0.1): one map for both, not two."""
    from ..scene import scene_from_dict

    d = scene.to_dict()
    d["target"] = scene.target.model_dump(mode="json", exclude_defaults=True)  # the primary alone
    d["obstacles"] = []
    d["grid"] = {"cells": int(cells), "spacing": round(float(spacing), 12)}
    ox, oy = (round(float(v), 9) for v in offset)
    if ox or oy:
        tx, ty = scene.target.position
        d["grid"]["center"] = [round(tx + ox, 12), round(ty + oy, 12)]
    return scene_from_dict(d, source="<empty scene>")


def quarter_scene(scene):
    """The quadrant x > 0, y > 0 about its target of ``scene`` (an empty scene whose n x n grid, n even, is
    centred on its target) as a scene of its own: the same cells there, on an n/2 x n/2 grid."""
    from ..scene import scene_from_dict

    n, s = scene.grid.cells, scene.grid.spacing
    if n % 2:
        raise ValueError(f"a grid of {n} cells has no quadrant of whole cells")
    h = n // 2
    cx, cy = scene.target.position
    d = scene.to_dict()
    d["grid"] = {"cells": h, "spacing": s, "center": [cx + h * s / 2, cy + h * s / 2]}
    return scene_from_dict(d, source="<empty scene>")


@cached("exact.empty.empty_scene_records", 16, "an empty scene's exact records per cell, per scene and options (MBs)")
def empty_scene_records(scene_json: str, options_json: str, progress: bool) -> dict:
    """The exact engine's records per cell of an empty scene (a scene's JSON; the engine's options as JSON,
    e.g. ``{"padding": 0.01}``, the others default): from the cache, or computed once (on all cores) and
    cached. They hold the cached grasps the per-direction estimate checks the arm's body at
    (:mod:`~ease_of_reach.blocking.body`)."""
    return _empty_scene_records(scene_json, options_json, progress)


def _empty_scene_records(scene_json: str, options_json: str, progress: bool) -> dict:
    """:func:`empty_scene_records`, not kept in memory."""
    import json
    import os
    import sys

    from .cache import cache_writable, default_cache_dir, find_empty
    from .engine import empty_records
    from .records import ExactOptions
    from ..scene import scene_from_dict

    scene = scene_from_dict(json.loads(scene_json), source="<empty scene>")
    options = ExactOptions(**json.loads(options_json))
    recs = find_empty(scene, options, 0)
    if recs is None:
        if progress:
            kept = (f"then cached in {default_cache_dir()}" if cache_writable() else
                    f"not kept: {default_cache_dir()} cannot be written (set ERS_CACHE_DIR to a folder you can write)")
            from ..arm.model import get_arm

            numeric = get_arm(scene.arm.name).ik_choice[0] == "numerical"  # about 300 times EAIK's a pose
            took = ("a minute or two on two cores" if scene.grid.cells > 40 or numeric else "seconds")
            print(f"ers: the estimate starts from the exact empty-scene map of this target and mount "
                  f"({scene.grid.cells} x {scene.grid.cells} bases): computing it once ({took}), {kept}",
                  file=sys.stderr)
        recs, _ = empty_records(scene, options, 0, workers=os.cpu_count() or 1, progress=progress and sys.stderr.isatty())
    return recs


def direction_work(scene, options):
    """The work of evaluating some directions at some cells of ``scene`` (an empty scene) from scratch:
    tasks ``(ix, iy, x, y, seed, directions)`` (x, y the base, m), results ``(ix, iy, records)``. The same
    worker state as the engine's cells (:func:`~ease_of_reach.exact.engine.cell_work`), and each
    direction's record is the one the whole cell's evaluation gives (its planner seeds are per cell and
    direction, :func:`~ease_of_reach.exact.evaluator.task_seed`)."""
    from .engine import evaluator_for
    from .evaluator import CellEvaluator
    from .executor import Work

    return Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _evaluate_directions,
                CellEvaluator.close)


def _evaluate_directions(ev, task) -> tuple:
    ix, iy, x, y, seed, directions = task
    return ix, iy, ev.evaluate(ix, iy, ev.base_world(x, y), seed, list(directions))


def reach_work(scene, options):
    """The work of :meth:`~ease_of_reach.exact.evaluator.CellEvaluator.reach_directions` at some cells of
    ``scene`` (an empty scene): tasks ``(ix, iy, x, y)`` (x, y the base, m), results ``(ix, iy,
    directions)``. The same worker state as :func:`direction_work`'s (one evaluator a worker for both)."""
    from .engine import evaluator_for
    from .evaluator import CellEvaluator
    from .executor import Work

    return Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _reach_directions,
                CellEvaluator.close)


def _reach_directions(ev, task) -> tuple:
    ix, iy, x, y = task
    return ix, iy, ev.reach_directions(ev.base_world(x, y))
