"""One way to run work in parallel, for the map, the dataset and the checks of a few bases: in this
process, on local processes, or on a Dask cluster.

A :class:`Work` is what a worker does: ``state = setup(*args)`` once (e.g. a
:class:`~ease_of_reach.exact.evaluator.CellEvaluator` for one scene), then ``step(state, task)`` for
each task. An :class:`Executor` runs it over a list of tasks and yields ``(index, result)`` as the
tasks finish:

* one worker, or a single task: in this process, one state for all the tasks, released at the end;
* ``workers`` > 1: that many ``spawn`` processes that die with their parent (a ``kill -9`` of the
  main process takes them along), at most 2 x ``workers`` tasks in flight (what an interruption
  loses), kept for the executor's lifetime so that consecutive runs start them once; with
  ``keep_workers`` (what :func:`~ease_of_reach.exact.compute_exact` asks for) kept after it too, for
  the next executor of this process (see :func:`shutdown_workers`);
* a Dask client: every task submitted at once (the scheduler hands them to whichever workers there
  are); a worker keeps the state of the last work it ran.

Which one never changes an answer: a task's result depends on its arguments only. A lost worker is a
:class:`WorkerLost`; Ctrl-C, or a caller that stops reading, stops the local processes at once
instead of waiting for their tasks.
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import itertools
import json
import os
import sys
import threading
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from ..errors import ErsError

#: Seconds to wait for a Dask scheduler before giving up on it.
SCHEDULER_TIMEOUT = 10


class WorkerLost(ErsError):
    """A local worker process died, or a Dask task killed its workers, or the Dask scheduler was lost."""


@dataclass(frozen=True)
class Work:
    """What a worker does: ``state = setup(*args)`` once, then ``step(state, task)`` for each task.

    ``setup`` and ``step`` are module-level functions and ``args`` JSON-able values (they travel to
    worker processes); ``close(state)``, if given, releases a state (OMPL objects) when it is dropped.
    """

    setup: Callable[..., Any]
    args: tuple
    step: Callable[[Any, Any], Any]
    close: Callable[[Any], None] | None = None

    def token(self) -> str:
        """Identity of the state ``setup(*args)`` builds: a worker builds a new one when it changes."""
        ident = [self.setup.__module__, self.setup.__qualname__, list(self.args)]
        return hashlib.sha256(json.dumps(ident, sort_keys=True).encode()).hexdigest()[:20]


#: Whether :meth:`Progress.bar` draws (``--no-progress`` of ``ers place`` and ``ers estimate`` turns it
#: off for the command: :func:`bars_drawn`); the lines saying what runs stay.
_BARS = [True]


@contextlib.contextmanager
def bars_drawn(on: bool) -> Iterator[None]:
    """Within the block, every :class:`Progress` bar of this process is drawn (``on``) or not."""
    before, _BARS[0] = _BARS[0], bool(on)
    try:
        yield
    finally:
        _BARS[0] = before


@dataclass(frozen=True)
class Progress:
    """A progress bar on stderr: label, unit, total (default: the number of tasks) and first count."""

    desc: str
    unit: str = "task"
    total: int | None = None
    initial: int = 0
    leave: bool = False
    smoothing: float = 0.3  # tqdm's: weight of the latest rate in the ETA

    def bar(self, n_tasks: int):
        """The tqdm bar (80 x 24 on a terminal that reports no size, where tqdm would draw nothing: some
        pseudo-terminals do)."""
        import os

        from tqdm import tqdm

        try:
            size = os.get_terminal_size(sys.stderr.fileno())
            sized = size.columns > 0 and size.lines > 0
        except (OSError, ValueError, AttributeError):
            sized = False
        return tqdm(total=n_tasks if self.total is None else self.total, initial=self.initial, desc=self.desc,
                    unit=self.unit, file=sys.stderr, dynamic_ncols=sized, ncols=None if sized else 80,
                    nrows=None if sized else 24, leave=self.leave, smoothing=self.smoothing, disable=not _BARS[0])


#: In a worker (per thread): {token: (state, close)} of the works it ran last, oldest first.
_HELD = threading.local()
#: How many works' states a worker keeps. More than one: a work's step may itself run another work in
#: the same process (a dataset sample's context, then that sample's cell evaluator), and the outer
#: state (the empty map's records, with the swept boxes computed on them) must survive the inner one.
MAX_HELD = 3


#: In a worker process: the BLAS thread limit (kept alive: it holds the limit).
_BLAS_LIMIT: list = []


def single_threaded_blas() -> None:
    """In a worker process (a local one, or a Dask worker), once: one BLAS thread. Every worker is one
    core's worth of work; OpenBLAS's own threads on top of it (two per process on a 2-core machine)
    fight over the cores for the small matrix products of the sphere tests: measured, a dataset on 2
    workers 13.1 -> 11.0 s for 16 samples, the default exact map 2.9 -> 2.6 s. The main process is
    left as it is (a user's own process)."""
    import multiprocessing as mp

    if _BLAS_LIMIT or mp.parent_process() is None:
        return
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency
        return
    _BLAS_LIMIT.append(threadpool_limits(limits=1, user_api="blas"))


def _unguarded_main_hint() -> str:
    """A hint for a lost worker when the main module is a script without ``if __name__ == "__main__":``:
    a ``spawn`` worker imports the script again, runs its top-level code, and dies when that code starts
    workers of its own (Python refuses to start a process while one is bootstrapping). Empty otherwise."""
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path or os.path.basename(path) == "__main__.py":
        return ""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError:
        return ""
    if "__name__" in text and "__main__" in text:
        return ""
    return (f"; {path} runs its code at the top level: worker processes start with spawn and run it again "
            f"when they import it, so put it under `if __name__ == \"__main__\":`")


def _close_oldest(held: dict) -> None:
    """Close and drop the least recently used state of ``held`` (:func:`run_task`)."""
    state, close = held.pop(next(iter(held)))
    if close is not None:
        close(state)


def run_task(work: Work, token: str, task, generation: int | None = None) -> Any:
    """One task in a worker process: build the work's state unless it holds it already, then step.
    The least recently used state beyond :data:`MAX_HELD` is closed. ``generation``: the local
    executor that sent the task; a worker kept alive for a new executor first drops the states of the
    last one (states live as long as their executor, as in a worker started for it)."""
    held = getattr(_HELD, "states", None)
    if held is None:
        single_threaded_blas()
        held = _HELD.states = {}
    if generation is not None and getattr(_HELD, "generation", None) != generation:
        while held:
            _close_oldest(held)
        _HELD.generation = generation
    entry = held.pop(token, None)
    if entry is None:
        entry = (work.setup(*work.args), work.close)
    held[token] = entry  # most recent last
    while len(held) > MAX_HELD:
        _close_oldest(held)
    return work.step(entry[0], task)


def die_with_parent() -> None:
    """In a worker process: ask Linux to end it when its parent dies (a ``kill -9`` of the main
    process would otherwise leave the workers running, orphaned). A no-op elsewhere."""
    import signal

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        libc.prctl(1, int(signal.SIGKILL), 0, 0, 0)  # PR_SET_PDEATHSIG
    except OSError:
        return
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def worker_start() -> None:
    """A local worker process's initializer: it dies with its parent (:func:`die_with_parent`) and
    ignores SIGINT. Ctrl-C in a terminal signals the whole process group; the main process alone
    decides (it stops its workers at once, :meth:`Executor.close`), so a worker that the signal kills
    first is never taken for a worker lost (killed, or out of memory), and no worker's traceback is
    printed."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()


#: Local worker pools kept alive between executors (``keep_workers``), by :func:`_kept_key`; the keys
#: of those an executor is using now (a pool serves one executor at a time).
_KEPT: dict[tuple, Any] = {}
_KEPT_BUSY: set[tuple] = set()
_KEPT_LOCK = threading.Lock()
#: Numbers of the local executors (a worker's states belong to one, see :func:`run_task`).
_GENERATIONS = itertools.count(1)


def _kept_key(workers: int) -> tuple:
    """What a kept pool must match to be reused: its size, and what a ``spawn`` worker takes from this
    process when it starts (the ``ERS_*`` environment, e.g. ``ERS_NO_KERNELS`` or ``ERS_CACHE_DIR``,
    and ``sys.path``): a pool started under other settings is not reused."""
    env = tuple(sorted((k, v) for k, v in os.environ.items() if k.startswith("ERS_")))
    return workers, env, tuple(sys.path)


def kept_workers() -> int:
    """How many local worker processes an executor started now with ``keep_workers`` would find running
    idle (a pool kept under this process's settings, :func:`_kept_key`), 0 if none: work too small to pay
    for starting workers (about 2 CPU-s) may still use those."""
    here = _kept_key(0)[1:]
    with _KEPT_LOCK:
        return max((k[0] for k in _KEPT if k not in _KEPT_BUSY and k[1:] == here), default=0)


def shutdown_workers() -> None:
    """Stop the local worker processes kept alive between maps (``keep_workers``; each holds the arm's
    model and the states of its last map, ~135 MB after the default map). They stop by themselves when
    this process exits; a pool in use is left to its executor."""
    with _KEPT_LOCK:
        idle = [k for k in _KEPT if k not in _KEPT_BUSY]
        pools = [_KEPT.pop(k) for k in idle]
    for pool in pools:
        pool.shutdown(wait=True)


def _forget_kept() -> None:
    """In a forked child: the parent's pools are not this process's (their manager threads are not
    here); forget them, so that an executor starts its own instead of waiting on them for ever."""
    _KEPT.clear()
    _KEPT_BUSY.clear()


atexit.register(shutdown_workers)  # before the interpreter tears its modules down (else a pool's
# weak-reference callback fails noisily at exit)
if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_kept)


class Executor:
    """Runs a :class:`Work` over tasks: in this process (1 worker), on ``workers`` local processes, or
    on the Dask ``client`` (``scheduler``: its address, for messages). Use it in a ``with`` block.

    ``keep_workers``: the local processes outlive the executor, for the next one of the same size in
    this process (no second start-up, ~0.4 s: Python and the robotics libraries imported in each);
    the states they built for it are dropped when a new executor first uses them, so no result of
    one executor depends on another's. A pool is shared by one executor at a time (another one meanwhile
    starts its own, not kept), a pool that was stopped (Ctrl-C, a lost worker) is not kept, only the
    main thread keeps pools (a worker dies with the thread that started it), one idle pool is kept at a
    time (starting one under other settings stops the others), and a forked child forgets its
    parent's."""

    def __init__(self, workers: int = 1, client=None, scheduler: str | None = None, keep_workers: bool = False):
        self.workers = max(1, int(workers))
        self.client = client
        self.scheduler = scheduler
        self.keep_workers = keep_workers
        self._pool = None
        self._kept_key: tuple | None = None  # the key of the kept pool this executor holds
        self._generation = next(_GENERATIONS)

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(wait=exc_type is None)

    def close(self, wait: bool = True) -> None:
        """Shut the local processes down: after their tasks (``wait``) or at once. A kept pool
        (``keep_workers``) is handed back for the next executor instead (``wait``), or stopped and
        forgotten (not ``wait``: an interruption, a lost worker)."""
        pool, self._pool = self._pool, None
        key, self._kept_key = self._kept_key, None
        if key is not None:
            with _KEPT_LOCK:
                _KEPT_BUSY.discard(key)
                if not wait and _KEPT.get(key) is pool:
                    del _KEPT[key]
            if wait:
                return
        if pool is None:
            return
        if wait:
            pool.shutdown(wait=True)
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            with contextlib.suppress(Exception):  # already gone
                p.terminate()
        for p in procs:
            with contextlib.suppress(Exception):
                p.join(timeout=5)

    def map(self, work: Work, tasks: Sequence, progress: Progress | None = None) -> list:
        """The results of ``tasks``, in their order."""
        out: list = [None] * len(tasks)
        for i, r in self.imap(work, tasks, progress):
            out[i] = r
        return out

    def imap(self, work: Work, tasks: Sequence, progress: Progress | None = None,
             keys: Sequence[str] | None = None) -> Iterator[tuple[int, Any]]:
        """``(index in tasks, result)`` of every task, as they finish (``keys``: Dask task names)."""
        tasks = list(tasks)
        if not tasks:
            return
        if self.client is not None:
            source = self._dask(work, tasks, keys)
        elif self.workers <= 1 or len(tasks) <= 1:
            source = self._here(work, tasks)
        else:
            source = self._local(work, tasks)
        bar = progress.bar(len(tasks)) if progress is not None else None
        try:
            with contextlib.closing(source) as results:
                for i, r in results:
                    yield i, r
                    if bar is not None:
                        bar.update()
        finally:
            if bar is not None:
                bar.close()

    def _here(self, work: Work, tasks: list) -> Iterator[tuple[int, Any]]:
        # As a worker does (:func:`run_task`): the work's state is kept for the next call of the same
        # work (the viewer's exact check, a placement's verify: no second evaluator to build), and closed
        # when another work takes its place.
        token = work.token()
        for i, t in enumerate(tasks):
            yield i, run_task(work, token, t)

    def _local(self, work: Work, tasks: list) -> Iterator[tuple[int, Any]]:
        import multiprocessing as mp
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
        from concurrent.futures.process import BrokenProcessPool

        def start():
            return ProcessPoolExecutor(max_workers=self.workers, mp_context=mp.get_context("spawn"),
                                       initializer=worker_start)

        # Kept only from the main thread: a worker dies with the *thread* that started it
        # (PR_SET_PDEATHSIG), so a pool started by a thread that ends would be lost with it.
        if self._pool is None and self.keep_workers and threading.current_thread() is threading.main_thread():
            key = _kept_key(self.workers)
            stale = []
            with _KEPT_LOCK:
                if key not in _KEPT_BUSY:
                    if getattr(_KEPT.get(key), "_broken", False):  # a worker died while it waited
                        stale.append(_KEPT.pop(key))
                    if key not in _KEPT:
                        # one idle pool at a time: those of other settings (ERS_*, sizes) are stopped
                        stale += [_KEPT.pop(k) for k in list(_KEPT) if k not in _KEPT_BUSY]
                        _KEPT[key] = start()
                    self._pool, self._kept_key = _KEPT[key], key
                    _KEPT_BUSY.add(key)
            for old in stale:
                old.shutdown(wait=False, cancel_futures=True)
        if self._pool is None:
            self._pool = start()
        pool, token, index = self._pool, work.token(), {}
        generation = self._generation if self._kept_key is not None else None

        def lost(e: Exception) -> WorkerLost:
            return WorkerLost(f"a worker process died ({e} Killed, or out of memory?){_unguarded_main_hint()}")

        def submit(i: int) -> None:
            # a worker found dead while submitting is the same error as one found dead on a result
            try:
                f = pool.submit(run_task, work, token, tasks[i], generation)
            except BrokenProcessPool as e:
                raise lost(e) from None
            index[f] = i

        try:
            n = min(len(tasks), 2 * self.workers)  # a bounded number in flight: at most what a kill loses
            for i in range(n):
                submit(i)
            while index:
                done, _ = wait(list(index), return_when=FIRST_COMPLETED)
                for f in done:
                    try:
                        r = f.result()
                    except BrokenProcessPool as e:
                        raise lost(e) from None
                    yield index.pop(f), r
                    if n < len(tasks):
                        submit(n)
                        n += 1
        except BaseException:
            # Ctrl-C, a dead worker, or the caller stopped reading: drop the queued tasks and stop the
            # running ones instead of waiting for them.
            self.close(wait=False)
            raise

    def _dask(self, work: Work, tasks: list, keys: Sequence[str] | None) -> Iterator[tuple[int, Any]]:
        from concurrent.futures import CancelledError

        from distributed import KilledWorker, as_completed
        from distributed.comm.core import CommClosedError

        n, token = len(tasks), work.token()
        named = {"key": list(keys)} if keys is not None else {}
        futures = self.client.map(run_task, [work] * n, [token] * n, tasks, pure=False, **named)
        index = {f.key: i for i, f in enumerate(futures)}
        for fut in as_completed(futures):
            try:
                r = fut.result()
            except KilledWorker as e:
                raise WorkerLost(f"task {fut.key} killed its Dask workers ({e})") from None
            except (CommClosedError, CancelledError) as e:  # a lost scheduler
                raise WorkerLost(f"lost the Dask scheduler {self.scheduler} ({type(e).__name__}: {e})") from None
            yield index[fut.key], r


@contextlib.contextmanager
def open_executor(scheduler: str | None, workers: int) -> Iterator[Executor]:
    """An executor of ``workers`` local processes (``scheduler`` None), of a new Dask ``LocalCluster``
    of ``workers`` single-threaded processes (``"local"``) or of the Dask scheduler at ``scheduler``
    (``tcp://host:8786``), closed on exit. An unreachable scheduler is an :class:`ErsError` naming
    ``--scheduler`` (the option that chooses it)."""
    if scheduler is None:
        with Executor(workers) as ex:
            yield ex
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise ErsError("--scheduler needs Dask: pip install 'ease_of_reach[cluster]' (in a checkout: make extras)") from None
    cluster = None
    try:
        if scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None, host="127.0.0.1")
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
            except (OSError, TimeoutError, ValueError, TypeError) as e:
                msg = str(e).splitlines()[0] if str(e) else type(e).__name__
                raise ErsError(f"--scheduler: cannot reach {scheduler}: {msg}") from None
        with client:
            yield Executor(workers, client=client, scheduler=scheduler)
    finally:
        if cluster is not None:
            cluster.close()
