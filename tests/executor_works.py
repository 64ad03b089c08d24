"""Module-level works for tests/test_executor.py (a worker process imports them by name)."""

from __future__ import annotations

import os

SETUPS: list[str] = []


def outer_setup(name: str) -> dict:
    SETUPS.append(name)
    return {"name": name, "pid": os.getpid()}


def inner_setup(k: int) -> int:
    SETUPS.append(f"inner{k}")
    return k


def inner_step(state: int, task: int) -> int:
    return state * task


def outer_step(state: dict, task: int) -> tuple:
    """Runs another work in this process, as a dataset sample runs its cells."""
    from ease_of_reach.exact.executor import Executor, Work

    inner = Executor().map(Work(inner_setup, (task,), inner_step), [1, 2])
    return state["name"], tuple(inner)


def blas_threads(state, task) -> int:
    from threadpoolctl import threadpool_info

    return max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"), default=1)


def no_state() -> None:
    return None
