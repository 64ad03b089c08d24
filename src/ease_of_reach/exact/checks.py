"""The exact engine at a few arm bases (the placement's check and re-rank, the viewer's exact check),
on an :class:`~ease_of_reach.exact.executor.Executor`. Lengths are metres, angles radians."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ..errors import ErsError
from .cache import empty_key
from .engine import empty_cdgt_max, evaluator_for
from .evaluator import CellEvaluator, under_table_records
from .executor import Executor, Work, kept_workers
from .records import OK, STATUSES, ExactOptions, GraspRecord


@dataclass
class BaseCheck:
    """The exact engine at one arm base (x, y) m: its home configuration (None if every branch
    collides) and the records of the 17 directions (``ix = iy = 0``)."""

    base_xy: tuple[float, float]
    home: np.ndarray | None
    records: list[GraspRecord]

    @property
    def cdgt(self) -> int:
        """How many directions are ``ok``."""
        return sum(r.status == OK for r in self.records)


def _check_base(ev: CellEvaluator, task: tuple[float, float, int]) -> BaseCheck:
    x, y, seed = task
    if ev.scene.base_under_table(np.array([x, y]))[0]:
        return BaseCheck((x, y), None, under_table_records(0, 0))
    p = ev.base_world(x, y)
    home = ev.home(p)
    return BaseCheck((x, y), home, ev.evaluate(0, 0, p, seed, home=home))


def check_bases(scene, bases: Iterable, seed: int = 0, options: ExactOptions | None = None,
                executor: Executor | None = None) -> list[BaseCheck]:
    """The exact engine at each arm base (x, y) of ``bases``, in order; on ``executor`` (default: this
    process, one evaluator for all the bases). Needs no empty-scene map."""
    if len(scene.targets) > 1:
        raise ErsError(f"check_bases: the scene has {len(scene.targets)} targets: check scene.for_target(i)")
    options = options or ExactOptions()
    work = Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _check_base,
                CellEvaluator.close)
    tasks = [(float(b[0]), float(b[1]), int(seed)) for b in bases]
    return (executor or Executor()).map(work, tasks)


#: CDGT_max of the empty scene of each empty-map key read in this process (the key holds everything the
#: map depends on, so the answer is the map's): a second check of the same scene reads no file.
_CMAX: dict[str, int] = {}


def verify_bases(scene, bases, seed: int = 0, options: ExactOptions | None = None,
                 executor: Executor | None = None) -> list[dict]:
    """Run the exact engine at each arm base of ``bases``: CDGT, ERS and each direction's status.

    One read of the empty-scene map (for the ERS's denominator) serves all the bases.
    """
    options = options or ExactOptions()
    key = empty_key(scene, options, seed)
    cmax = _CMAX.get(key)
    if cmax is None:
        # the cached map's, or found without the whole map (a scan's new cup: about a second in this
        # process, less than starting the worker processes would take; on those the estimate's own map
        # left running, where it did)
        workers = 1 if executor is not None else max(1, kept_workers())
        cmax = _CMAX[key] = empty_cdgt_max(scene, options, seed, workers=workers, executor=executor)
    return [{"base_xy": [c.base_xy[0], c.base_xy[1]], "cdgt": int(c.cdgt), "cdgt_max_empty": int(cmax),
             "ers": c.cdgt / cmax if cmax else 0.0, "statuses": [STATUSES[r.status] for r in c.records]}
            for c in check_bases(scene, bases, seed, options, executor)]


def verify(scene, base_xy: tuple[float, float], seed: int = 0, options: ExactOptions | None = None) -> dict:
    """Run the exact engine at one arm base: its CDGT and ERS, and each direction's status."""
    return verify_bases(scene, [base_xy], seed, options)[0]
