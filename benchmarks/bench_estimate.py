"""Benchmark of the real-time estimate (Eq. 4) and of the placement search, against the paper's 0.82 s.

    .venv/bin/python benchmarks/bench_estimate.py [--scene benchmarks/scenes/scene7.yaml] [--repeat R]
                                                  [--place-repeat P] [--out FILE.json]

Measures, after one warm-up call each (loading the model and the empty map, NumPy's first calls),
with the shipped per-direction model:
  1. ``estimate()`` of an 8-obstacle scene on its 20 x 20 grid (the paper's case, "0.82 s"), and its
     very first call in the process (after loading the model file);
  2. ``estimate()`` of the same scene on a 200 x 200 grid (cells 200, spacing 0.01 m);
  3. ``place()`` of the default scene with the default search options;
  4. the robust score of ``place()``'s candidates (9 estimates each, ``placement.robust_ers``), the
     scene read per estimate and prepared once (``estimator.prepare``);
and 1–2 again with the paper's Eq. 4 model.
Each repetition is timed on its own; the table gives the median and the minimum. Prints a Markdown
table (for docs/BENCHMARKS.md) with the machine and the date; ``--out`` also writes the raw times as
JSON. Runs in well under a minute.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from datetime import date
from pathlib import Path

#: The paper's time of one ERS_est map ("Performance considerations").
PAPER_SECONDS = 0.82
DEFAULT_SCENE = Path(__file__).resolve().parent / "scenes" / "scene7.yaml"


def timed(fn, repeat: int) -> list[float]:
    """Seconds of ``repeat`` calls of ``fn`` (after one warm-up call), each timed on its own."""
    fn()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def fmt(seconds: float) -> str:
    if seconds >= 1.0:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.0f} µs"


def ratio(r: float) -> str:
    """The paper's time over ours: "1,298x faster" or "0.61x (slower)"."""
    if r >= 10:
        return f"{r:,.0f}x faster"
    if r >= 1:
        return f"{r:.1f}x faster"
    return f"{r:.2f}x (slower)"


def main(argv=None) -> int:
    import numpy as np

    from ease_of_reach.estimate import estimate, load_model
    from ease_of_reach.placement import PlacementOptions, place, robust_ers
    from ease_of_reach.scene import load_default_scene, load_scene, scene_from_dict

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", type=Path, default=DEFAULT_SCENE, help="scene for the estimate (default: scene7, 8 obstacles)")
    ap.add_argument("--repeat", type=int, default=200, help="repetitions of the 20 x 20 estimate (default 200)")
    ap.add_argument("--fine-repeat", type=int, default=30, help="repetitions of the 200 x 200 estimate (default 30)")
    ap.add_argument("--place-repeat", type=int, default=5, help="repetitions of place() (default 5)")
    ap.add_argument("--out", type=Path, default=None, metavar="FILE.json", help="also write the raw times here")
    args = ap.parse_args(argv)

    from ease_of_reach.estimate import shipped_model_path

    model = load_model()
    eq4 = load_model(shipped_model_path(None, "eq4"))
    scene = load_scene(args.scene)
    scene20 = scene_from_dict({**scene.to_dict(), "grid": {"cells": 20, "spacing": 0.1}})
    scene200 = scene_from_dict({**scene.to_dict(), "grid": {"cells": 200, "spacing": 0.01}})
    default = load_default_scene()
    n_obs = len(scene.obstacles)
    opts = PlacementOptions()
    c = np.asarray(default.target.position, dtype=float)
    off = np.arange(-50, 51) * opts.xy_step  # place()'s candidate arm bases: 1 m around the cup
    bases = np.stack(np.meshgrid(c[0] + off, c[1] + off), -1).reshape(-1, 2)
    bases = bases[np.hypot(*(bases - c).T) <= opts.search_radius]
    prepared = model.prepare(default)

    # Scenes whose obstacles the model has not seen (its per-obstacle terms are computed afresh): every
    # obstacle moved by a millimetre or so each call; and one obstacle moved each call (the viewer's drag).
    rng = np.random.default_rng(0)
    d20 = scene20.to_dict()

    def moved(which) -> list:
        out = []
        for k in range(args.repeat + 1):
            obs = [dict(o) for o in d20["obstacles"]]
            for i in which(k):
                x, y = obs[i]["position"]
                obs[i]["position"] = [float(x + rng.uniform(-1e-3, 1e-3)), float(y + rng.uniform(-1e-3, 1e-3))]
            out.append(scene_from_dict({**d20, "obstacles": obs}))
        return out

    all_new = iter(moved(lambda k: range(n_obs)))
    one_new = iter(moved(lambda k: [k % n_obs]))

    t = time.perf_counter()
    estimate(scene20, model)  # the first call: tables to arrays, NumPy warm-up
    first = time.perf_counter() - t
    cases = {
        f"estimate, 20 x 20 cells, {n_obs} obstacles, first call in the process": [first],
        f"estimate, 20 x 20 cells, {n_obs} obstacles": timed(lambda: estimate(scene20, model), args.repeat),
        f"estimate, 20 x 20 cells, {n_obs} obstacles, all of them new each call":
            timed(lambda: estimate(next(all_new), model), args.repeat),
        f"estimate, 20 x 20 cells, {n_obs} obstacles, one of them moved each call":
            timed(lambda: estimate(next(one_new), model), args.repeat),
        f"estimate, 200 x 200 cells, {n_obs} obstacles": timed(lambda: estimate(scene200, model),
                                                              args.fine_repeat),
        f"place(), default scene ({len(default.obstacles)} obstacles, default options)":
            timed(lambda: place(default, opts, model), args.place_repeat),
        f"robust score of place()'s {len(bases)} candidates, default scene, scene read per estimate":
            timed(lambda: robust_ers(default, bases, opts.localisation_sigma, model), args.place_repeat),
        f"robust score of place()'s {len(bases)} candidates, default scene, scene prepared once":
            timed(lambda: robust_ers(prepared, bases, opts.localisation_sigma, model), args.place_repeat),
        f"Eq. 4 estimate, 20 x 20 cells, {n_obs} obstacles": timed(lambda: estimate(scene20, eq4), args.repeat),
        f"Eq. 4 estimate, 200 x 200 cells, {n_obs} obstacles": timed(lambda: estimate(scene200, eq4),
                                                                    args.fine_repeat),
    }

    machine = {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
               "cores": os.cpu_count(), "python": platform.python_version()}
    try:
        load = os.getloadavg()[0]
    except OSError:  # pragma: no cover - not on every platform
        load = None
    print(f"ERS_est benchmark; scene {args.scene.name}; {machine['platform']}, {machine['processor']}, "
          f"{machine['cores']} cores, Python {machine['python']}; {date.today()}"
          + (f"; load average {load:.2f}" if load is not None else ""))
    print()
    print("| case | repetitions | median | min | vs the paper's 0.82 s |")
    print("|---|---|---|---|---|")
    rows = {}
    for name, ts in cases.items():
        med, mn = statistics.median(ts), min(ts)
        rows[name] = {"seconds": ts, "median": med, "min": mn, "speedup_vs_paper": PAPER_SECONDS / med}
        print(f"| {name} | {len(ts)} | {fmt(med)} | {fmt(mn)} | {ratio(PAPER_SECONDS / med)} |")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"date": str(date.today()), "machine": machine, "load_average": load,
                                        "scene": str(args.scene), "paper_seconds": PAPER_SECONDS,
                                        "cases": rows}, indent=1) + "\n")
        print(f"\nraw times: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
