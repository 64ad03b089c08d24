"""Benchmark of the single-obstacle dataset (the paper: 1300 samples in 5 days) and of `ers train`
(the paper: 2 min 5 s).

    .venv/bin/python benchmarks/bench_dataset.py [--samples 40] [--workers 2] [--dataset DIR]

Computes ``--samples`` samples of the default dataset (20 x 20 cells, default engine settings) into a
temporary folder on ``--workers`` local processes, reports seconds per sample and the extrapolation
to 1300 samples, then times ``train`` on them. With ``--dataset DIR`` it instead reads an existing
dataset's per-sample compute times and times ``train`` on it.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from datetime import date
from pathlib import Path


def main() -> int:
    from ease_of_reach.blocking.model import DEFAULT_SPAN
    from ease_of_reach.training import train
    from ease_of_reach.blocking.dataset import DatasetConfig, load_dataset, run_dataset
    from ease_of_reach.planning import silence_leak_warnings

    silence_leak_warnings()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count())
    ap.add_argument("--dataset", type=Path, default=None)
    args = ap.parse_args()
    machine = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    with tempfile.TemporaryDirectory() as tmp:
        if args.dataset is None:
            out = Path(tmp) / "single"
            t = time.perf_counter()
            run_dataset(out, DatasetConfig(samples=args.samples), workers=args.workers, progress=False)
            wall = time.perf_counter() - t
            dataset = out
            per = wall / args.samples
            print(f"dataset: {args.samples} samples in {wall:.1f} s on {args.workers} workers "
                  f"= {per:.2f} s a sample; 1300 samples -> {1300 * per / 60:.0f} min (paper: 5 days)")
        else:
            dataset = args.dataset
            _, samples = load_dataset(dataset)
            secs = [s["seconds"] for s in samples]
            print(f"dataset {dataset}: {len(samples)} samples, compute {statistics.median(secs):.2f} s median, "
                  f"{sum(secs) / 3600:.2f} CPU-hours in all -> {sum(secs) / args.workers / 60:.0f} min "
                  f"on {args.workers} workers")
        n = len(load_dataset(dataset)[1])
        span = max(DEFAULT_SPAN, 10.0 / n)  # LOESS needs about 10 samples a local fit: a small run widens it
        t = time.perf_counter()
        r = train(dataset, Path(tmp) / "model.json", span=min(span, 1.0))
        print(f"train: {r['samples']} samples in {time.perf_counter() - t:.1f} s (paper: 2 min 5 s)")
    print(f"machine: {machine}; {date.today()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
