"""The estimate between the map's cells, against the exact engine at the same bases (issue 28).

    .venv/bin/python benchmarks/between_cells.py SCENES... [--bases 24] [--seed 0] [--out FILE.json]

The ARE of Table 1 is measured at the map's cells; placement chooses bases between them (every 2 cm).
For each scene, ``--bases`` random arm bases 0.25–0.65 m from the (primary) target, uniform over that
ring (seed ``--seed`` and the scene's index), are estimated (``ers_estimate_at``: the default
per-direction model, read between its cells from its fine map) and checked by the exact engine
(``verify_bases``). Prints, per scene and in all, the mean |ERS_est − ERS_act|, the bases the estimate
calls feasible (ERS_est ≥ 0.3) that the engine finds infeasible (ERS_act = 0), and those the estimate
calls infeasible (0) that are feasible; ``--out`` writes every base's numbers as JSON. A scene of
several targets is scored on its primary target. Minutes for a family (the engine plans at every base).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import date
from pathlib import Path

import numpy as np

#: An estimate at or above this calls a base feasible (the issue's threshold).
FEASIBLE = 0.3
RING = (0.25, 0.65)  # m from the target


def ring_bases(centre, n: int, rng) -> np.ndarray:
    """``n`` bases (n, 2), m, uniform over the ring ``RING`` about ``centre``."""
    r = np.sqrt(rng.uniform(RING[0] ** 2, RING[1] ** 2, n))
    a = rng.uniform(0.0, 2 * np.pi, n)
    return np.asarray(centre, dtype=float) + np.column_stack([r * np.cos(a), r * np.sin(a)])


def main(argv=None) -> int:
    from ease_of_reach.estimate import ers_estimate_at
    from ease_of_reach.exact.checks import verify_bases
    from ease_of_reach.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", nargs="+", type=Path)
    ap.add_argument("--bases", type=int, default=24, help="random bases a scene (default 24)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, metavar="FILE.json")
    args = ap.parse_args(argv)

    rows, t0 = [], time.perf_counter()
    print(f"between cells; {platform.platform()}, {os.cpu_count()} cores; {date.today()}; "
          f"load average {os.getloadavg()[0]:.2f}")
    print("| scene | mean abs error | est >= 0.3, infeasible | est 0, feasible |")
    print("|---|---|---|---|")
    for i, path in enumerate(args.scenes):
        scene = load_scene(path)
        if len(scene.targets) > 1:
            scene = scene.for_target(0)
        bases = ring_bases(scene.target.position, args.bases, np.random.default_rng([args.seed, i]))
        est = np.asarray(ers_estimate_at(scene, bases), dtype=float)
        act = np.array([c["ers"] for c in verify_bases(scene, [tuple(b) for b in bases])], dtype=float)
        err = np.abs(est - act)
        bad = int(((est >= FEASIBLE) & (act == 0)).sum())
        missed = int(((est == 0) & (act > 0)).sum())
        print(f"| {path.stem} | {err.mean():.3f} | {bad} | {missed} |", flush=True)
        rows.append({"scene": str(path), "bases": bases.tolist(), "est": est.tolist(), "act": act.tolist(),
                     "mean_abs_error": float(err.mean()), "feasible_but_infeasible": bad, "missed": missed})
    err = np.concatenate([np.abs(np.array(r["est"]) - np.array(r["act"])) for r in rows])
    print(f"| all {len(rows)} scenes, {len(err)} bases | {err.mean():.3f} | {sum(r['feasible_but_infeasible'] for r in rows)} "
          f"| {sum(r['missed'] for r in rows)} |")
    print(f"\n{time.perf_counter() - t0:.0f} s")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({"date": str(date.today()), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
