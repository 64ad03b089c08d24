"""Dump the answers of benchmark scenes (exact map and estimate) to compare two versions array for array.

    PYTHONPATH=CHECKOUT/src .venv/bin/python benchmarks/dump_answers.py OUT.npz SCENE.yaml ... [--no-exact]
        [--no-estimate] [--workers N]
    .venv/bin/python benchmarks/dump_answers.py --compare A.npz B.npz

Per scene: the exact map's ERS and each (direction, cell)'s status (17, ny, nx), and the estimate's ERS_est
and ``direction_survival`` at the grid's bases. ``--compare`` prints every array that differs (and how
many cells) and exits 1 if any does. A change of answer between two versions is a finding to explain
(docs/BENCHMARKS.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def dump(out: str, scenes: list[str], exact: bool, est: bool, workers: int) -> None:
    import numpy as np

    from ease_of_reach.estimate import estimate, estimator
    from ease_of_reach.exact import ExactOptions, compute_exact
    from ease_of_reach.exact.records import STATUSES
    from ease_of_reach.planning import silence_leak_warnings
    from ease_of_reach.scene import load_scene

    silence_leak_warnings()
    arrays = {}
    for path in scenes:
        name = Path(path).parent.name + "/" + Path(path).stem
        scene = load_scene(path)
        if exact:
            t = time.perf_counter()
            r = compute_exact(scene, ExactOptions(), seed=0, workers=workers)
            st = np.full((17, len(r.map.y), len(r.map.x)), -1, dtype=np.int8)
            for rec in r.records:
                st[rec.direction, rec.iy, rec.ix] = STATUSES.index(rec.status) if isinstance(rec.status, str) \
                    else int(rec.status)
            arrays[f"{name}:ers"] = r.map.ers
            arrays[f"{name}:status"] = st
            print(f"{name}: exact {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
        if est:
            t = time.perf_counter()
            m = estimate(scene)
            arrays[f"{name}:ers_est"] = m.ers
            e = estimator(None, None, scene)
            x, y = scene.grid_xy()
            X, Y = np.meshgrid(x, y)
            s = e.direction_survival(e.prepare(scene), np.column_stack([X.ravel(), Y.ravel()]))
            if s is not None:
                arrays[f"{name}:survival"] = np.asarray(s)
            print(f"{name}: estimate {time.perf_counter() - t:.1f} s", file=sys.stderr, flush=True)
    np.savez(out, **arrays)


def compare(a: str, b: str) -> int:
    import numpy as np

    A, B = np.load(a), np.load(b)
    bad = 0
    only = sorted(set(A.files) ^ set(B.files))
    if only:
        print(f"{len(only)} arrays in one file only (not compared): {', '.join(only[:6])}{' ...' if len(only) > 6 else ''}")
    for k in sorted(set(A.files) & set(B.files)):
        x, y = A[k], B[k]
        if x.shape != y.shape or not np.array_equal(x, y):
            n = int((x != y).sum()) if x.shape == y.shape else -1
            print(f"{k}: differs ({n} entries; max |diff| "
                  f"{float(np.abs(x.astype(float) - y.astype(float)).max()) if n > 0 else 'shape'})")
            bad += 1
    print(f"{len(set(A.files) & set(B.files))} arrays compared, {bad} differ")
    return 1 if bad else 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out")
    ap.add_argument("scenes", nargs="*")
    ap.add_argument("--compare", action="store_true")
    ap.add_argument("--no-exact", action="store_true")
    ap.add_argument("--no-estimate", action="store_true")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    if args.compare:
        return compare(args.out, args.scenes[0])
    dump(args.out, args.scenes, not args.no_exact, not args.no_estimate, args.workers)
    return 0


if __name__ == "__main__":
    sys.exit(main())
