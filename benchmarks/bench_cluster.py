"""Scaling of the single-obstacle dataset on a Dask cluster: 1 and 2 workers, and what 64 would take.

    .venv/bin/python benchmarks/bench_cluster.py [--samples 24] [--stride 50] [--workers 1,2]

Computes the same ``--samples`` samples of the default 1300-sample dataset (indices 0, stride,
2 x stride, ...: spread over the whole dataset, which draws each sample from its index alone) on a
Dask ``LocalCluster`` of 1, then 2, single-threaded worker processes (the cluster started before
the clock starts, as a running cluster would be), and reports for each:

* the wall time and the speed-up over 1 worker;
* the compute time the samples report themselves (their ``seconds``), summed;
* the overhead: workers x wall - compute, per sample (scheduling, transfer, the workers' one-off
  start: imports, the empty map read from the cache).

The 64-core figure is the measured per-sample compute (mean over these samples) x 1300 / 64, plus
the measured per-sample overhead at 2 workers x 1300 / 64, plus the 2-worker run's first-task
latency (a worker's start-up), on the assumption that the scheduler's per-task cost does not grow
with the worker count at this task rate (about one task a second per worker; Dask's scheduler handles
thousands a second).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from datetime import date


def run(workers: int, indices: list[int]) -> dict:
    from distributed import Client, LocalCluster

    from ease_of_reach.blocking.dataset import DatasetConfig, sample_work
    from ease_of_reach.exact import Executor

    config = DatasetConfig(samples=1300)
    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      host="127.0.0.1") as cluster, Client(cluster) as client:
        client.wait_for_workers(workers)
        ex = Executor(workers, client=client, scheduler="local")
        t0 = time.perf_counter()
        first = None
        secs = []
        for _, s in ex.imap(sample_work(config), indices, keys=[f"bench-{workers}-{i}" for i in indices]):
            if first is None:
                first = time.perf_counter() - t0
            secs.append(s["seconds"])
        wall = time.perf_counter() - t0
    compute = sum(secs)
    return {"workers": workers, "wall": wall, "compute": compute, "first": first,
            "per_sample": statistics.mean(secs), "overhead_per_sample": (workers * wall - compute) / len(indices)}


def main() -> int:
    from ease_of_reach.planning import silence_leak_warnings

    silence_leak_warnings()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=24)
    ap.add_argument("--stride", type=int, default=50)
    ap.add_argument("--workers", default="1,2")
    args = ap.parse_args()
    indices = [(k * args.stride) % 1300 for k in range(args.samples)]
    rows = [run(int(w), indices) for w in args.workers.split(",")]
    base = rows[0]["wall"]
    print(f"dataset on a Dask LocalCluster, {args.samples} samples (indices 0, {args.stride}, ...); "
          f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; {date.today()}")
    print("| workers | wall s | speed-up | compute s (sum) | s a sample | overhead s a sample | first result s |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['workers']} | {r['wall']:.1f} | {base / r['wall']:.2f}x | {r['compute']:.1f} | "
              f"{r['per_sample']:.2f} | {r['overhead_per_sample']:.3f} | {r['first']:.1f} |")
    last = rows[-1]
    n64 = 1300 * (last["per_sample"] + max(0.0, last["overhead_per_sample"])) / 64 + last["first"]
    print(f"64 workers, 1300 samples: {n64:.0f} s ({n64 / 60:.1f} min) = 1300 x ({last['per_sample']:.2f} s compute + "
          f"{max(0.0, last['overhead_per_sample']):.3f} s overhead) / 64 + {last['first']:.1f} s to the first result")
    return 0


if __name__ == "__main__":
    sys.exit(main())
