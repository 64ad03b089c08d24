"""The exact map: every cell of a scene's grid on an :class:`~ease_of_reach.exact.executor.Executor`,
starting from the cached empty-scene map (Eq. 1). The method: :mod:`ease_of_reach.exact`."""

from __future__ import annotations

import contextlib
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arm.catalog import describe_arm
from ..errors import ErsError
from .cache import library_versions
from ..grasps import N_DIRECTIONS, approach_directions
from ..grid import ErsMap, ers_from_cdgt
from .cache import default_cache_dir, empty_file_name, empty_key, find_empty, save_empty
from .evaluator import CellEvaluator, CellTask, cell_tasks, under_table_records
from .executor import Executor, Progress, Work
from .records import ENGINE_VERSION, OK, STATUSES, UNREACHABLE, ExactOptions, GraspRecord


@dataclass
class ExactResult:
    """An exact map, its per-(cell, direction) records and where its empty-scene reference came from."""

    map: ErsMap
    records: list[GraspRecord]
    empty_cdgt: np.ndarray
    empty_from_cache: bool
    base_z: float

    def grasps_jsonl(self) -> str:
        """The ``grasps.jsonl`` text: one line per evaluated (cell, direction)."""
        x, y = self.map.x, self.map.y
        lines = [json.dumps(r.to_json((x[r.ix], y[r.iy], self.base_z)), separators=(",", ":")) for r in self.records]
        return "\n".join(lines) + ("\n" if lines else "")


def evaluator_for(scene_dict: dict, options_dict: dict, files: dict | None = None) -> CellEvaluator:
    """A worker's evaluator of one scene (OMPL's log silenced): the ``setup`` of :func:`cell_work`.
    ``files`` (the scene's :meth:`~ease_of_reach.scene.Scene.file_hashes`) is not read here: it is in
    the work's identity, so that a worker holding an evaluator of an older version of a mesh or cloud
    file builds a new one."""
    from ..planning import set_ompl_log_level
    from ..scene import scene_from_dict

    import warnings

    set_ompl_log_level("none")
    with warnings.catch_warnings():  # the main process read the scene first and said it once
        warnings.simplefilter("ignore")
        return CellEvaluator(scene_from_dict(scene_dict), ExactOptions.from_dict(options_dict))


def _evaluate_cell(ev: CellEvaluator, task: CellTask) -> tuple[int, int, list[GraspRecord]]:
    return task.ix, task.iy, ev.evaluate_task(task)


def cell_work(scene, options: ExactOptions) -> Work:
    """The work of evaluating :class:`~ease_of_reach.exact.evaluator.CellTask` s of ``scene``."""
    return Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _evaluate_cell,
                CellEvaluator.close)


def run_cells(scene, options: ExactOptions, tasks: list[CellTask], executor: Executor, progress: bool = False,
              desc: str = "scene") -> dict:
    """Run ``tasks`` on ``executor``: {(ix, iy): records}."""
    bar = Progress(desc, unit="cell") if progress else None
    return {(ix, iy): recs for _, (ix, iy, recs) in executor.imap(cell_work(scene, options), tasks, bar)}


def _fill_unreachable(recs: dict, n: int, scene=None) -> dict:
    """``recs`` with every cell it lacks: ``in_collision`` under a table slab, else ``unreachable``."""
    under = np.zeros((n, n), dtype=bool)
    if scene is not None:
        x, y = scene.grid_xy()
        X, Y = np.meshgrid(x, y)
        under = scene.base_under_table(np.column_stack([X.ravel(), Y.ravel()])).reshape(n, n)
    for iy in range(n):
        for ix in range(n):
            if (ix, iy) not in recs:
                recs[(ix, iy)] = (under_table_records(ix, iy) if under[iy, ix]
                                  else [GraspRecord(ix, iy, k, UNREACHABLE) for k in range(N_DIRECTIONS)])
    return recs


def own_executor(executor: Executor | None, workers: int):
    """``executor`` as is, or a new one of ``workers`` local processes, closed after the ``with``; its
    processes are kept for the next map of this process (``keep_workers``: no second start-up, ~0.4 s;
    :func:`~ease_of_reach.exact.executor.shutdown_workers` stops them)."""
    return Executor(workers, keep_workers=True) if executor is None else contextlib.nullcontext(executor)


def empty_records(scene, options: ExactOptions, seed: int, workers: int = 1, progress: bool = False,
                  cache_dir=None, use_cache: bool = True, packaged: bool = True,
                  executor: Executor | None = None) -> tuple[dict, bool]:
    """The empty scene's records per cell and whether they came from a cache: from the shipped
    (``packaged``) or user cache, or computed on ``executor`` (default: ``workers`` local processes)
    and then cached."""
    if use_cache:
        recs = find_empty(scene, options, seed, cache_dir, packaged)
        if recs is not None:
            return recs, True
    empty = scene.empty()
    x, y = empty.grid_xy()
    tasks = cell_tasks(empty, options, x, y, seed, None)
    with own_executor(executor, workers) as ex:
        recs = _fill_unreachable(run_cells(empty, options, tasks, ex, progress, "empty scene"), scene.grid.cells, empty)
    if use_cache:
        key = empty_key(scene, options, seed)
        save_empty(Path(cache_dir or default_cache_dir()) / empty_file_name(key), scene.grid.cells, recs, key,
                   describe_arm(scene.arm.name).dof)
    return recs, False


def _reach_count(ev: CellEvaluator, task: CellTask) -> tuple[int, int, int]:
    return task.ix, task.iy, ev.reach_count(ev.base_world(task.x, task.y))


def reach_grid(scene):
    """``scene`` with its grid widened to every base within the arm's reach of each target: the same
    spacing, centre and parity of cells (so every cell of ``scene``'s grid is one of the new grid's), as
    many cells as the arm's horizontal reach at each target's grasp height (m,
    :meth:`~ease_of_reach.arm.model.Arm.horizontal_reach`) needs about that target, at most
    :data:`~ease_of_reach.scene.MAX_GRID_CELLS`; ``scene`` itself when its grid already covers it.
    Why: a placement searches bases within ``search_radius`` of a target whatever the grid, so the CDGT
    of a base it picks off a small grid must be divided by the empty scene's largest over every base the
    arm reaches from (:func:`~ease_of_reach.placement.place_report`'s check), not the grid's few."""
    from ..arm.model import get_arm
    from ..grasps import grasp_point
    from ..scene import MAX_GRID_CELLS

    arm = get_arm(scene.arm.name)
    n, sp = scene.grid.cells, scene.grid.spacing
    centre = np.asarray(scene.grid_center, dtype=float)
    half = 0.0  # m: how far from the grid's centre, along x or y, a base within reach of some target lies
    for i in range(len(scene.targets)):
        one = scene.for_target(i) if len(scene.targets) > 1 else scene
        reach = arm.horizontal_reach(float(grasp_point(one)[2]) - scene.base_height)
        half = max(half, reach + float(np.abs(centre - np.asarray(one.target.position[:2], dtype=float)).max()))
    # the lattice's points within ``half`` of the centre along each axis: (m - 1) / 2 spacings each way,
    # m of the grid's parity (the old cells stay cells; a point beyond ``half`` is beyond every reach)
    need = int(np.floor(2 * half / sp + 1 + 1e-9))
    need -= (need - n) % 2
    cap = MAX_GRID_CELLS - (MAX_GRID_CELLS - n) % 2
    if need <= n or n >= cap:
        return scene
    return scene.model_copy(update={"grid": scene.grid.model_copy(update={"cells": min(need, cap)})})


def empty_cdgt_max(scene, options: ExactOptions, seed: int, workers: int = 1, cache_dir=None,
                   packaged: bool = True, executor: Executor | None = None) -> int:
    """CDGT_max of ``scene``'s empty scene (Eq. 2's denominator) over its grid's cells (for every base
    within the arm's reach, pass :func:`reach_grid` of it): from its cached empty map, else found
    without computing the whole map. Each cell's CDGT is at most the directions whose target fits the
    open hand and whose pre-grasp an IK branch reaches collision-free
    (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.reach_count`: a tenth of a cell's IK and a
    collision test a reached pre-grasp); the cells are evaluated, as the map evaluates them, in the
    order of that bound until no cell left could beat the best: the map's maximum (for the JACO and
    three new cups, 4-20 of the 344 cells the map evaluates, under 1 s of one core). Kept beside the
    maps (``cmax-<key>-v2.npz``). ``workers``, ``executor``: as :func:`empty_records`'s."""
    from ..fileio import load_checked_npz
    from .cache import write_cache_npz

    recs = find_empty(scene, options, seed, cache_dir, packaged)
    if recs is not None:
        return max((sum(r.status == OK for r in rows) for rows in recs.values()), default=0)
    key = empty_key(scene, options, seed)
    path = Path(cache_dir or default_cache_dir()) / f"cmax-{key}-v2.npz"  # found before, kept beside the maps
    z = load_checked_npz(path)
    try:
        if z is not None and str(z["key"]) == key:
            return int(z["cmax"])
    except (KeyError, ValueError, TypeError):
        pass  # a foreign or damaged file: found again
    empty = scene.empty()
    x, y = empty.grid_xy()
    tasks = cell_tasks(empty, options, x, y, seed, None)
    best = 0
    with own_executor(executor, workers) as ex:
        work = Work(evaluator_for, (empty.to_dict(), options.to_dict(), empty.file_hashes()), _reach_count,
                    CellEvaluator.close)
        bound = {(ix, iy): n for _, (ix, iy, n) in ex.imap(work, tasks)}
        todo = sorted(tasks, key=lambda t: (-bound[(t.ix, t.iy)], t.iy, t.ix))
        chunk = 4 * max(1, ex.workers)
        while todo and bound[(todo[0].ix, todo[0].iy)] > best:
            batch, todo = todo[:chunk], todo[chunk:]
            for recs in run_cells(empty, options, batch, ex).values():
                best = max(best, sum(r.status == OK for r in recs))
            todo = [t for t in todo if bound[(t.ix, t.iy)] > best]
    write_cache_npz(path, key=np.array(key), cmax=np.array(best, dtype=np.int64))
    return best


def scene_records(scene, options: ExactOptions, seed: int, empty: dict, executor: Executor,
                  progress: bool = False) -> dict:
    """Every cell's records in ``scene`` given the empty scene's (Eq. 1): the cells where something
    was ``ok`` are re-checked on ``executor``, the others keep their empty-scene records."""
    x, y = scene.grid_xy()
    recs = dict(empty)
    recs.update(run_cells(scene, options, cell_tasks(scene, options, x, y, seed, empty), executor, progress))
    return recs


def compute_exact(scene, options: ExactOptions = ExactOptions(), seed: int = 0, workers: int | None = None,
                  progress: bool = False, cache_dir=None, use_cache: bool = True,
                  packaged: bool = True, executor: Executor | None = None) -> ExactResult:
    """CDGT and ERS_act (Eq. 2) of ``scene`` over its grid; see :mod:`ease_of_reach.exact` for the method.

    ``workers``: local processes (default: all cores) unless ``executor`` (e.g. one on Dask) is given;
    ``progress``: a bar on stderr; ``cache_dir``: where empty-scene maps are cached (default
    :func:`~ease_of_reach.exact.cache.default_cache_dir`); ``use_cache=False`` neither reads nor writes
    a cache; ``packaged=False`` ignores the empty maps shipped with the package.
    """
    if len(scene.targets) > 1:
        raise ErsError(f"compute_exact: the scene has {len(scene.targets)} targets: use "
                       "ease_of_reach.targets.compute_exact_targets (or scene.for_target(i))")
    t0 = time.perf_counter()
    workers = executor.workers if executor is not None else (workers or os.cpu_count() or 1)
    n = scene.grid.cells
    x, y = scene.grid_xy()
    with own_executor(executor, workers) as ex:  # one pool for the empty scene and the scene
        empty, from_cache = empty_records(scene, options, seed, workers, progress, cache_dir, use_cache, packaged,
                                          executor=ex)
        recs = scene_records(scene, options, seed, empty, ex, progress) if scene.obstacles else empty
    records = []
    cdgt = np.zeros((n, n), dtype=int)
    empty_cdgt = np.zeros((n, n), dtype=int)
    for iy in range(n):
        for ix in range(n):
            for r in recs[(ix, iy)]:
                records.append(r)
                cdgt[iy, ix] += r.status == OK
            empty_cdgt[iy, ix] = sum(r.status == OK for r in empty[(ix, iy)])
    cmax = int(empty_cdgt.max())
    m = ErsMap(
        kind="exact", x=x, y=y, ers=ers_from_cdgt(cdgt, cmax), cdgt=cdgt, cdgt_max_empty=cmax,
        directions=approach_directions(), seconds=time.perf_counter() - t0,
        meta={"seed": int(seed), "options": options.to_dict(), "scene": scene.to_dict(),
              **({"obstacle_files": files} if (files := scene.file_hashes()) else {}),
              "statuses": list(STATUSES), "empty_from_cache": from_cache, "workers": workers,
              "engine_version": ENGINE_VERSION, "arm": describe_arm(scene.arm.name).identity(),
              "versions": library_versions()},
    )
    return ExactResult(m, records, empty_cdgt, from_cache, scene.base_height)
