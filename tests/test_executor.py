"""The executor's worker state: kept across tasks, and across a nested work run inside a task."""

from __future__ import annotations

import pytest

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


def _runs(ex, n=6) -> dict:
    """{pid: the counts its tasks saw}."""
    out: dict = {}
    for pid, k in ex.map(Work(W.counter, (), W.count), list(range(n))):
        out.setdefault(pid, []).append(k)
    return out


def test_kept_workers_serve_the_next_executor_with_fresh_states(monkeypatch):
    """``keep_workers``: the next executor of the same size gets the same processes, not the states
    they built for the last one (the same work's state rebuilt: every count starts at 1 again); a
    pool in use is not shared; other ``ERS_*`` settings get other processes; shutdown_workers stops
    them; ``kept_workers`` says how many idle ones an executor started now would find."""
    import os

    from ease_of_reach.exact import executor, shutdown_workers

    shutdown_workers()
    assert executor.kept_workers() == 0
    with Executor(2, keep_workers=True) as ex:
        first = _runs(ex)
        pids = set(ex._pool._processes)
        assert executor.kept_workers() == 0  # in use
        with Executor(2, keep_workers=True) as other:  # the kept pool is busy: a pool of its own
            _runs(other)
            assert not set(other._pool._processes) & pids
    assert executor.kept_workers() == 2
    # the pool's workers took the tasks (both, unless a loaded machine started one late: which worker takes
    # a task is the scheduler's, not what this test checks)
    assert len(pids) == 2 and set(first) <= pids
    assert all(sorted(k) == list(range(1, len(k) + 1)) for k in first.values())
    with Executor(2, keep_workers=True) as ex:
        second = _runs(ex)
        assert set(ex._pool._processes) == pids  # no new process
    assert set(second) <= pids
    assert all(min(k) == 1 for k in second.values())  # no state from the first executor
    with Executor(2) as ex:  # not kept: its own processes, gone after it
        _runs(ex)
        assert not set(ex._pool._processes) & pids
    monkeypatch.setenv("ERS_KEPT_TEST", "1")  # a spawned worker reads ERS_* settings when it starts
    assert executor.kept_workers() == 0  # the pool kept was started under other settings
    with Executor(2, keep_workers=True) as ex:
        _runs(ex)
        new = set(ex._pool._processes)
        assert not new & pids
    assert len(executor._KEPT) == 1  # one idle pool at a time: the first one was stopped
    assert executor.kept_workers() == 2
    for pid in pids:
        _gone(pid)
    shutdown_workers()
    assert not executor._KEPT and executor.kept_workers() == 0
    for pid in new:
        _gone(pid)


def _gone(pid: int, wait: float = 10.0) -> None:
    """Wait until process ``pid`` has exited (a stopped pool's workers exit within moments)."""
    import os
    import time

    end = time.monotonic() + wait
    while time.monotonic() < end:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        try:  # reap it if it is our child
            os.waitpid(pid, os.WNOHANG)
        except ChildProcessError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"process {pid} still runs")


def test_only_the_main_thread_keeps_workers():
    """A worker dies with the thread that started it (PR_SET_PDEATHSIG), so an executor in another
    thread starts a pool of its own and stops it, and the next executor still works."""
    import threading

    from ease_of_reach.exact import executor, shutdown_workers

    shutdown_workers()
    out = {}

    def run():
        with Executor(2, keep_workers=True) as ex:
            out["runs"] = _runs(ex)
            out["kept"] = ex._kept_key is not None

    t = threading.Thread(target=run)
    t.start()
    t.join()
    assert out["runs"] and out["kept"] is False and not executor._KEPT
    with Executor(2, keep_workers=True) as ex:
        assert _runs(ex)
    shutdown_workers()


def test_a_forked_child_forgets_the_parents_pools():
    """A child forked while a pool is kept starts its own instead of waiting on the parent's (whose
    manager thread is not in the child)."""
    import os

    from ease_of_reach.exact import executor, shutdown_workers

    shutdown_workers()
    with Executor(2, keep_workers=True) as ex:
        _runs(ex, 2)
    assert executor._KEPT
    pid = os.fork()
    if pid == 0:  # the child: report whether it forgot, without running anything else
        os._exit(0 if not executor._KEPT and not executor._KEPT_BUSY else 3)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    shutdown_workers()


def test_workers_leave_ctrl_c_to_the_main_process():
    """A worker ignores SIGINT: Ctrl-C signals the whole process group, and a worker killed by it before
    the main process's own KeyboardInterrupt was taken for a lost worker ("killed, or out of memory?",
    exit 2 instead of 130). The main process stops its workers itself."""
    with Executor(2) as ex:
        pids = ex.map(Work(W.no_state, (), W.ctrl_c_self), list(range(4)))
    assert len(pids) == 4 and all(isinstance(p, int) for p in pids)


def test_a_kept_pool_that_lost_a_worker_is_not_kept():
    from ease_of_reach.exact import WorkerLost, executor, shutdown_workers

    shutdown_workers()
    with Executor(2, keep_workers=True) as ex:
        _runs(ex)
        before = set(ex._pool._processes)
        with pytest.raises(WorkerLost, match="worker process died"):
            ex.map(Work(W.no_state, (), W.die), [0, 1, 2])
    assert not executor._KEPT
    with Executor(2, keep_workers=True) as ex:
        _runs(ex)
        assert not set(ex._pool._processes) & before
    shutdown_workers()


def test_a_script_without_a_main_guard_is_told_why_its_workers_died(tmp_path):
    """A script that starts workers from its top level loses them (a spawn worker runs the script again
    and may not start processes of its own): the error says so, and the same code under the guard runs."""
    import subprocess
    import sys
    from pathlib import Path

    tests = Path(__file__).parent
    body = ("import sys\nsys.path.insert(0, {tests!r})\nfrom ease_of_reach.exact.executor import Executor, Work\n"
            "import executor_works as W\n").format(tests=str(tests))
    call = "print(sorted(k for _, k in Executor(2).map(Work(W.counter, (), W.count), list(range(4)))) != [])\n"
    bare, guarded = tmp_path / "bare.py", tmp_path / "guarded.py"
    bare.write_text(body + call)
    guarded.write_text(body + 'if __name__ == "__main__":\n    ' + call)
    r = subprocess.run([sys.executable, str(bare)], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "WorkerLost" in r.stderr and f"{bare} runs its code at the top level" in r.stderr
    assert 'if __name__ == "__main__":' in r.stderr
    r = subprocess.run([sys.executable, str(guarded)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "True", r.stderr


def test_no_progress_turns_every_bar_off_for_the_command(monkeypatch, tmp_path):
    """``--no-progress`` of ``ers place`` and ``ers estimate`` (and of every command that has it): no
    :class:`Progress` bar of the process is drawn while the command runs (a first use's training, a new
    target's maps, the fine map's rounds), and the switch is back on after it."""
    from ease_of_reach import cli
    from ease_of_reach.exact import executor
    from ease_of_reach.exact.executor import Progress, bars_drawn

    with bars_drawn(False):
        bar = Progress("x").bar(3)
        assert bar.disable
        bar.close()
    bar = Progress("x").bar(3)
    assert not bar.disable
    bar.close()
    seen = []
    for name in ("_cmd_place", "_cmd_estimate"):
        monkeypatch.setattr(cli, name, lambda args: seen.append(executor._BARS[0]) or 0)
    for cmd in ("place", "estimate"):
        assert cli.main([cmd, "default", "--out", str(tmp_path / cmd), "--no-progress"]) == 0
        assert cli.main([cmd, "default", "--out", str(tmp_path / cmd)]) == 0
    assert seen == [False, True, False, True] and executor._BARS[0] is True
