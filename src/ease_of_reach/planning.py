"""The OMPL seam: RRT-Connect in joint space, told validity by one checker.

The planner knows nothing of scenes, robots or collisions: it is given joint bounds and a callable
``is_valid(q) -> bool`` taking a joint vector ``q`` (radians, numpy float array of shape ``(dof,)``).

Determinism.  OMPL draws every random number from ``ompl::RNG`` instances, and each instance takes its
seed, when it is constructed, from one process-wide seed generator.  ``ou.RNG.setSeed(s)`` re-seeds that
generator; after the first RNG was made it logs "Random number generation already started. Changing seed
now will not lead to deterministic sampling." but it *does* re-seed it (checked empirically with OMPL
2.0.1: a query seeded with ``s`` gives bit-identical paths whether it runs first in a fresh process or
after any number of other queries).  So a query is reproducible if, after ``setSeed(seed)``, the same RNG
instances are constructed in the same order and nothing else carries state over from earlier queries.
``Planner.plan`` therefore builds a fresh ``RRTConnect`` per query (its nearest-neighbour trees and its
state sampler, and with ``simplify`` a fresh ``PathSimplifier``), all after seeding.  A reused
``RRTConnect`` is *not* reproducible even after ``clear()``: its ``startTree_`` flag (which tree grows
next) toggles every iteration and survives ``clear()``.  With ``seed=None`` nothing is re-seeded and the
result depends on what ran before in the process.

Termination.  RRT-Connect stops at its first exact solution, so a solvable query's path depends only on
the seed, as long as the time budget does not run out first.  Unsolvable (or barely solvable) queries end
on the wall-clock budget, which depends on machine load; ``PlannerOptions.max_iterations`` adds a
deterministic cap on the number of evaluations of the termination condition (about one per
RRT-Connect iteration: sample, extend, connect), so a capped failure is machine-independent.

Console output.  Importing this module sets OMPL's log level to ``LOG_NONE`` (RRT-Connect logs "Info:" /
"Debug:" lines per query, and every seeding after the first logs the "Error:" line above); see
``set_ompl_log_level``.  The bindings are nanobind; nanobind prints "nanobind: leaked N instances!" (and
a list of types and functions) at interpreter exit when OMPL objects caught in a reference cycle through
C++ are still alive then, e.g. a ``SpaceInformation`` or a ``PlannerTerminationCondition`` wrapping a
Python callable kept in a module global.  ``ompl`` does not expose nanobind's ``set_leak_warnings``.  This
module keeps no OMPL object at module level and creates its termination condition per query; ``plan``,
and ``Planner`` objects (closed or not, even held in ``__main__`` globals), exit silently in our tests.
``silence_leak_warnings()`` is an opt-in last resort for scripts that hold OMPL objects themselves.
"""

from __future__ import annotations

import atexit
import operator
import os
import sys
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

__all__ = ["PlannerOptions", "Planner", "plan", "set_ompl_log_level", "silence_leak_warnings"]

ou.setLogLevel(ou.LogLevel.LOG_NONE)


def set_ompl_log_level(level: str = "none") -> None:
    """Set OMPL's console log level: one of "none", "error", "warn", "info", "debug"."""
    ou.setLogLevel(getattr(ou.LogLevel, "LOG_" + level.upper()))


@dataclass(frozen=True)
class PlannerOptions:
    """RRT-Connect settings."""

    planning_time: float = 1.0  # seconds, the budget of one query
    max_joint_step: float = 0.01  # radians: the longest joint-space (Euclidean norm) step between two validity checks along an edge
    range: float = 0.0  # radians, RRT-Connect's extension range; 0 = OMPL's default
    simplify: bool = False  # run OMPL's path simplifier on success
    max_iterations: int = 0  # deterministic cap on planner iterations (termination checks); 0 = none

    def __post_init__(self) -> None:
        if not self.planning_time > 0.0:
            raise ValueError(f"planning_time must be > 0, got {self.planning_time}")
        if not self.max_joint_step > 0.0:
            raise ValueError(f"max_joint_step must be > 0, got {self.max_joint_step}")
        if self.range < 0.0:
            raise ValueError(f"range must be >= 0, got {self.range}")
        if self.max_iterations < 0:
            raise ValueError(f"max_iterations must be >= 0, got {self.max_iterations}")


def _ompl_seed(seed: int) -> int:
    """Map any int to OMPL's seed range (OMPL replaces 0 by 1, so avoid 0)."""
    return int(seed) % 0x7FFFFFFF + 1


class _Budget:
    """Termination test evaluated by RRT-Connect once per iteration: wall time or iteration count."""

    __slots__ = ("deadline", "remaining")

    def __init__(self, seconds: float, max_iterations: int) -> None:
        self.deadline = time.perf_counter() + seconds
        self.remaining = max_iterations if max_iterations > 0 else -1

    def __call__(self) -> bool:
        if self.remaining >= 0:
            if self.remaining == 0:
                return True
            self.remaining -= 1
        return time.perf_counter() >= self.deadline


def _weakly(f: Callable) -> Callable:
    """``f``, holding its object weakly if it is a bound method."""
    if getattr(f, "__self__", None) is not None and hasattr(f, "__func__"):
        ref = weakref.WeakMethod(f)
        return lambda *args: ref()(*args)
    return f


class _BatchMotionValidator(ob.MotionValidator):
    """OMPL's ``DiscreteMotionValidator::checkMotion(s1, s2)``, with its interior states checked in one
    batch: the end state ``s2`` first (one call of ``is_valid``), then every state
    ``s1 + (s2 - s1)·j/nd``, j = 1..nd-1 (``nd``: the space's ``validSegmentCount``, computed by OMPL
    itself), by ``check_states`` (an (n, dof) array -> all valid?). Those are the states OMPL checks,
    computed with OMPL's own formula, so the motion is valid exactly when OMPL's validator says so:
    only the order of the checks (OMPL bisects) and their cost change. RRT-Connect calls only this
    two-state form; the ``lastValid`` form raises."""

    def __init__(self, si, space, dof: int, is_valid, check_states):
        super().__init__(si)
        # Weakly: OMPL (C++) keeps this object alive, so a strong reference back to the caller (a bound
        # method of the object that owns the planner) would be a cycle no collector sees through, and
        # nanobind would report it leaked at exit.
        self._space, self._valid, self._batch = space, _weakly(is_valid), _weakly(check_states)
        self._get = operator.itemgetter(*range(dof))
        self._dof = dof

    def checkMotion(self, s1, s2, *last_valid):  # noqa: N802 (OMPL's name)
        if last_valid:
            raise NotImplementedError("checkMotion with lastValid")
        get = self._get
        b = np.array(get(s2), dtype=float).reshape(self._dof)
        if not self._valid(b):
            return False
        nd = int(self._space.validSegmentCount(s1, s2))
        if nd < 2:
            return True
        a = np.array(get(s1), dtype=float).reshape(self._dof)
        t = np.arange(1, nd, dtype=float) / float(nd)
        return bool(self._batch(a + (b - a) * t[:, None]))


class Planner:
    """A reusable RRT-Connect setup for one validity checker and one set of joint bounds.

    Building it costs ~0.05 ms (a query costs ~1.5 ms even in free space, nearly all in the Python
    validity checks), so the module-level ``plan`` is as fast; this class just saves re-validating the
    bounds.  ``plan`` runs one query, reproducibly per seed.
    ``Planner(...).plan(start, goal, seed=s)`` and the module-level ``plan(..., seed=s)`` return the same
    path.  Not thread-safe (OMPL's seed generator is process-wide): use one planner per process/worker.
    """

    def __init__(
        self,
        is_valid: Callable[[np.ndarray], bool],
        lower: np.ndarray,
        upper: np.ndarray,
        options: PlannerOptions = PlannerOptions(),
        check_states: Callable[[np.ndarray], bool] | None = None,
    ) -> None:
        """``check_states``: optional, whether every configuration of an (n, dof) array is valid (the
        same test as ``is_valid``, batched): the edges are then checked through it
        (:class:`_BatchMotionValidator`: the same states as OMPL's own validator, the same paths)."""
        lower = np.asarray(lower, dtype=float).reshape(-1)
        upper = np.asarray(upper, dtype=float).reshape(-1)
        if lower.shape != upper.shape or lower.size == 0:
            raise ValueError(f"lower and upper must be equal-length vectors, got {lower.shape} and {upper.shape}")
        if not np.all(lower < upper):
            raise ValueError("every lower bound must be below its upper bound")
        self.dof = dof = lower.size
        self.lower, self.upper, self.options = lower, upper, options
        self._is_valid = is_valid

        space = ob.RealVectorStateSpace(dof)
        bounds = ob.RealVectorBounds(dof)
        for i in range(dof):
            bounds.setLow(i, float(lower[i]))
            bounds.setHigh(i, float(upper[i]))
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        si = ss.getSpaceInformation()

        getter = operator.itemgetter(*range(dof))
        if dof == 1:
            def checker(state, _get=getter, _valid=is_valid, _array=np.array):
                return bool(_valid(_array((_get(state),))))
        else:
            def checker(state, _get=getter, _valid=is_valid, _array=np.array):
                return bool(_valid(_array(_get(state))))
        ss.setStateValidityChecker(checker)
        # consecutive checks along an edge are at most max_joint_step apart (Euclidean, joint space)
        si.setStateValidityCheckingResolution(min(1.0, options.max_joint_step / space.getMaximumExtent()))
        self._motion_validator = None
        if check_states is not None:
            self._motion_validator = _BatchMotionValidator(si, space, dof, is_valid, check_states)
            si.setMotionValidator(self._motion_validator)

        si.setup()
        self._space, self._ss, self._si = space, ss, si
        self._start, self._goal = si.allocState(), si.allocState()

    def plan(self, start: np.ndarray, goal: np.ndarray, seed: int | None = None) -> np.ndarray | None:
        """RRT-Connect from start to goal (radians): the path as an (n, dof) array (first row start, last
        goal), or None if start or goal is invalid or out of bounds, or no exact path within the budget."""
        if self._ss is None:
            raise RuntimeError("planner is closed")
        start = np.asarray(start, dtype=float).reshape(-1)
        goal = np.asarray(goal, dtype=float).reshape(-1)
        if start.shape != (self.dof,) or goal.shape != (self.dof,):
            raise ValueError(f"start and goal must have shape ({self.dof},)")
        for q in (start, goal):
            if np.any(q < self.lower) or np.any(q > self.upper) or not np.all(np.isfinite(q)):
                return None
            if not self._is_valid(q.copy()):
                return None

        ss, si, opts = self._ss, self._si, self.options
        ss.clear()  # drops the previous planner's trees and the previous solution
        if seed is not None:
            ou.RNG.setSeed(_ompl_seed(seed))  # re-seeds the generator of every RNG made from now on
        # A fresh RRT-Connect per query: RRTConnect::clear() does not reset its startTree_ flag, which
        # toggles every iteration, so a reused planner's next query depends on the previous ones.
        rrt = og.RRTConnect(si)
        if opts.range > 0.0:
            rrt.setRange(opts.range)
        ss.setPlanner(rrt)
        s, g = self._start, self._goal
        for i in range(self.dof):
            s[i] = float(start[i])
            g[i] = float(goal[i])
        ss.setStartAndGoalStates(s, g)
        ss.solve(ob.PlannerTerminationCondition(_Budget(opts.planning_time, opts.max_iterations)))
        if not ss.haveExactSolutionPath():
            return None
        path = ss.getSolutionPath()
        if opts.simplify:
            og.PathSimplifier(si).simplifyMax(path)  # fresh simplifier: its RNG is seeded above
        get = operator.itemgetter(*range(self.dof))
        rows = [get(st) for st in path.getStates()]
        return np.array(rows, dtype=float).reshape(len(rows), self.dof)  # rows 0 and -1 are start, goal

    def close(self) -> None:
        """Release the OMPL objects now (see the module docstring on leak warnings)."""
        if self._ss is not None:
            self._ss.clear()
        self._space = self._ss = self._si = self._start = self._goal = None
        self._is_valid = None
        if self._motion_validator is not None:  # its callables reach the evaluator: let it go now
            self._motion_validator._valid = self._motion_validator._batch = None
            self._motion_validator = None


    def __enter__(self) -> Planner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def plan(
    start: np.ndarray,
    goal: np.ndarray,
    is_valid: Callable[[np.ndarray], bool],
    lower: np.ndarray,
    upper: np.ndarray,
    options: PlannerOptions = PlannerOptions(),
    seed: int | None = None,
) -> np.ndarray | None:
    """RRT-Connect from start to goal (radians); returns the path as an (n, dof) array whose first row is
    start and last is goal, or None if no path within the budget."""
    planner = Planner(is_valid, lower, upper, options)
    try:
        return planner.plan(start, goal, seed=seed)
    finally:
        planner.close()


def silence_leak_warnings() -> None:
    """Last resort: at interpreter exit, point stderr (fd 2) at /dev/null so nanobind's "leaked N
    instances" report (printed after Python's atexit handlers) is not shown.  Also hides anything else
    written to stderr during interpreter shutdown, so it is opt-in."""

    def _mute() -> None:
        try:
            sys.stderr.flush()
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
        except OSError:
            pass

    atexit.register(_mute)
