"""The CPU time a benchmark's user pays: this process's and its live worker processes' (Linux ``/proc``).

``time.process_time`` sees the main process alone; the exact engine's workers (kept alive between
calls, so ``RUSAGE_CHILDREN`` does not count them either) do the re-plan, the empty maps and the fine
map. Imported by the benchmarks that time those.
"""

from __future__ import annotations


def cpu_with_workers() -> float:
    """CPU seconds (user + system) of this process and of its live child processes (the engine's
    workers, read from ``/proc``: Linux), s."""
    import os
    import time

    total = time.process_time()  # ns resolution for this process; /proc counts the workers in ticks (10 ms)
    tick, kids = os.sysconf("SC_CLK_TCK"), []
    for task in os.listdir("/proc/self/task"):  # the children of every thread (a pool's workers)
        try:
            with open(f"/proc/self/task/{task}/children") as f:
                kids += f.read().split()
        except OSError:
            continue
    for pid in kids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        total += (int(fields[11]) + int(fields[12])) / tick  # utime, stime: fields 14 and 15 of proc(5)
    return total
