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


def counter() -> dict:
    return {"n": 0}


def count(state: dict, task) -> tuple:
    """(this process, how many tasks its state has seen): a count that starts above 1 is a state
    kept from before. Each takes 50 ms, so that both workers of a pool take some."""
    import os
    import time

    time.sleep(0.05)
    state["n"] += 1
    return os.getpid(), state["n"]


def die(state, task):
    import os

    os._exit(1)  # what the kernel's OOM killer does to a worker


def ctrl_c_self(state, task) -> int:
    """Sends SIGINT to its own process (what Ctrl-C in a terminal does to every process of the group),
    then works on: the worker's pid."""
    import os
    import signal
    import time

    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # a handler would have run by now
    return os.getpid()
