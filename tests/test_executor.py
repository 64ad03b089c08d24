"""The executor's worker state: kept across tasks, and across a nested work run inside a task."""

from __future__ import annotations

import executor_works as W
from ease_of_reach.exact.executor import Executor, Work


def test_a_nested_work_does_not_evict_the_outer_state():
    """A task that runs another work in the same process (a dataset sample and its cells) finds its own
    state again at the next task: the outer setup runs once for all the tasks."""
    W.SETUPS.clear()
    out = Executor().map(Work(W.outer_setup, ("ctx",), W.outer_step), [1, 2, 3, 4])
    assert out == [("ctx", (1, 2)), ("ctx", (2, 4)), ("ctx", (3, 6)), ("ctx", (4, 8))]
    assert W.SETUPS.count("ctx") == 1
    assert [s for s in W.SETUPS if s != "ctx"] == ["inner1", "inner2", "inner3", "inner4"]


def test_worker_processes_use_one_blas_thread():
    """Local worker processes limit BLAS to one thread each (the main process is left alone)."""
    with Executor(2) as ex:
        threads = ex.map(Work(W.no_state, (), W.blas_threads), list(range(4)))
    assert threads == [1, 1, 1, 1]
