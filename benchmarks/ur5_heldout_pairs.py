"""Why a scene's per-direction estimate is off, pair by pair (issue 29: the UR5's held-out family).

For one single-target scene: the exact map's records (default engine settings, seed 0) and the shipped
per-direction model's body check (the empty map per direction without the pairs whose every cached grasp
the arm's body meets, ``DirectionalScene.body_grasps``, on the model's own 20 x 20 empty map, whose
central cells are the scene's 12 x 12 ones), then per (cell, direction):

* over: the body check counts the pair, the exact engine does not find it ``ok``: its exact status;
* under: the exact engine finds it ``ok``, the body check does not count it.

Prints the counts by exact status, the cells where the estimate's count differs from the exact CDGT and
their pairs, and which obstacle's body check drops each "under" pair (each obstacle alone; a mesh is read
as its hull's towers, ``Scene.for_estimate``, which hold the hull with some to spare). A scene of several
targets: each target's single-target scene (``Scene.for_target``) in turn. The exact map is computed anew
(with its records).

    ERS_CACHE_DIR=/tmp/ers-cache-x python benchmarks/ur5_heldout_pairs.py benchmarks/scenes/heldout_ur5/heldout05.yaml \\
        [--workers 2] [--out FILE.json]
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np


def main(argv=None) -> int:
    from ease_of_reach.estimate import load_model
    from ease_of_reach.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the summary here (JSON; no maps)")
    args = ap.parse_args(argv)
    whole = load_scene(args.scene)
    model = load_model(arm=whole.arm.name)
    summary = []
    for i in range(len(whole.targets)):
        if i == 0:
            summary.append(one_target(whole.for_target(i), f"{args.scene} target {i}", model, args.workers))
            continue
        # another target: off the empty map's lattice on the scene's grid (read between its cells), so its ARE
        # there, then its pairs on a grid of the same size centred on it
        summary.append(cells_only(whole.for_target(i), f"{args.scene} target {i}", model, args.workers))
        summary.append(one_target(whole.for_target(i, shared_grid=False), f"{args.scene} target {i}, its own grid",
                                  model, args.workers))
    if args.out:
        from ease_of_reach.fileio import atomic_write_text

        atomic_write_text(args.out, json.dumps(summary, indent=1) + "\n")
    return 0


def cells_only(scene, label: str, model, workers: int) -> dict:
    """The ARE and Type 1/2/3 of one single-target scene's estimate (printed), as a dict."""
    from ease_of_reach.estimate import estimate
    from ease_of_reach.exact import ExactOptions, compute_exact
    from ease_of_reach.metrics import accuracy

    res = compute_exact(scene, ExactOptions(), seed=0, workers=workers, progress=False)
    est = estimate(scene, model)
    a = accuracy(est.ers, res.map.ers)
    over = int((est.ers > res.map.ers + 1e-9).sum())
    under = int((est.ers < res.map.ers - 1e-9).sum())
    print(f"{label}: ARE {a.are:.4f} ({a.type1}/{a.type2}/{a.type3}), {over} cells over, {under} under")
    return {"scene": label, **a.to_dict(), "cells_over": over, "cells_under": under}


def one_target(scene, label: str, model, workers: int) -> dict:
    """The pair-by-pair comparison of one single-target scene (printed), as a dict."""
    from ease_of_reach.blocking.estimator import for_scene
    from ease_of_reach.estimate import estimate
    from ease_of_reach.exact import ExactOptions, compute_exact
    from ease_of_reach.exact.records import OK, STATUSES
    from ease_of_reach.scene import MeshObstacle

    res = compute_exact(scene, ExactOptions(), seed=0, workers=workers, progress=False)
    n = scene.grid.cells
    status = np.full((17, n, n), -1)
    for r in res.records:
        status[r.direction, r.iy, r.ix] = r.status
    est = estimate(scene, model)
    own = for_scene(model, scene)
    prep = own.prepare(scene)
    bg = prep.body_grasps if prep.body_grasps is not None else own.empty.ok
    N = np.asarray(bg).shape[1]
    # the scene's cells among the empty map's (the same spacing; the grid centred on the target or not)
    dx = np.asarray(own.empty.dx)
    x, y = scene.grid_xy()
    tx, ty = map(float, scene.target.position)
    jx = np.array([int(np.argmin(np.abs(dx - (v - tx)))) for v in x])
    jy = np.array([int(np.argmin(np.abs(dx - (v - ty)))) for v in y])
    assert N == len(dx) and np.allclose(dx[jx], x - tx) and np.allclose(dx[jy], y - ty)
    counted = np.asarray(bg)[:, jy][:, :, jx] > 0.5
    ok = status == OK
    over, under = counted & ~ok, ok & ~counted
    # which obstacle (its towers, for a mesh) alone drops each "under" pair in the body check
    seen = scene.for_estimate()
    owner = [k for k, o in enumerate(scene.obstacles)
             for _ in range(len(o.towers()) if isinstance(o, MeshObstacle) else 1)]
    bodies = own.bodies()
    by = Counter()
    if bodies is not None and under.any() and len(owner) == len(seen.obstacles):
        drops = np.zeros((len(scene.obstacles),) + under.shape, dtype=bool)
        for t, o in enumerate(seen.obstacles):
            _, every = bodies.masks([o], (tx, ty))
            drops[owner[t]] |= np.asarray(every, dtype=bool)[:, jy][:, :, jx]
        for d, iy, ix in np.argwhere(under):
            who = [k for k in range(len(scene.obstacles)) if drops[k, d, iy, ix]]
            by[", ".join(f"{k}:{scene.obstacles[k].shape}" for k in who) or "none alone"] += 1
    from ease_of_reach.metrics import accuracy

    a = accuracy(est.ers, res.map.ers)
    print(f"{label}: ARE {a.are:.4f} ({a.type1}/{a.type2}/{a.type3}); "
          f"exact CDGT sum {int(ok.sum())}, counted by the body check {int(counted.sum())}; "
          f"over {int(over.sum())}, under {int(under.sum())}")
    over_by = dict(Counter(STATUSES[s] if s >= 0 else "not computed" for s in status[over]))
    print("  over, by exact status:", over_by)
    print("  under, by direction:", dict(Counter(int(d) for d in np.argwhere(under)[:, 0])))
    print("  under, by the obstacle whose body check drops it:", dict(by))
    cells = []
    for iy, ix in np.argwhere(np.abs(est.ers - res.map.ers) > 1e-9):
        o = [(int(d), STATUSES[status[d, iy, ix]]) for d in np.flatnonzero(over[:, iy, ix])]
        u = [int(d) for d in np.flatnonzero(under[:, iy, ix])]
        cells.append({"x": round(float(x[ix]), 3), "y": round(float(y[iy]), 3), "exact_cdgt": int(ok[:, iy, ix].sum()),
                      "est_ers": round(float(est.ers[iy, ix]), 4), "exact_ers": round(float(res.map.ers[iy, ix]), 4),
                      "over": o, "under": u})
    for c in sorted(cells, key=lambda c: -abs(c["est_ers"] - c["exact_ers"]))[:6]:
        print(f"  ({c['x']:+.2f}, {c['y']:+.2f}) m: ERS est {c['est_ers']:.3f} exact {c['exact_ers']:.3f} "
              f"(CDGT {c['exact_cdgt']}); over {c['over']}; under {c['under']}")
    return {"scene": label, **a.to_dict(), "exact_cdgt_sum": int(ok.sum()), "counted": int(counted.sum()), "over": int(over.sum()),
            "under": int(under.sum()), "over_by_status": over_by,
            "under_by_direction": dict(Counter(str(int(d)) for d in np.argwhere(under)[:, 0])),
            "under_by_obstacle": dict(by), "cells_off": len(cells)}


if __name__ == "__main__":
    raise SystemExit(main())
