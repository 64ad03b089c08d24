"""Two experiments on a family's shipped per-direction estimate (issue 29; the second is now the code's own
denominator, ``estimate.grid_cdgt_max``, so its two columns agree but for rounding).

On the exact maps ``benchmarks/evaluate_heldout.py --accuracy-only`` wrote into ``--out``, the ARE and
Type 1/2/3 counts of the shipped model of the scenes' arm, per scene, and a new scene's estimate's CPU time:

* ``--slabs N``: a mesh read as its hull's towers cut into N slabs instead of
  :data:`ease_of_reach.shapes.TOWER_SLABS` (4): fewer grasps dropped where the mesh narrows upwards;
  ``--adaptive TOL``: each mesh in the fewest of 4, 8, 16 slabs whose towers' volume is within TOL of the
  16 slabs' (:func:`adaptive_slabs`: a narrowing mesh gains slabs, a prism keeps one tower);
* each scene also "grid-normalised": each target's estimated count divided by the largest count of the
  estimate of that target's empty scene over the scene's own grid, where the estimate divides by the largest
  of its empty map's cells (the two differ for a target whose bases lie between those cells: a second
  target), combined as the targets' weighted mean as the exact map is.

    ERS_CACHE_DIR=/tmp/ers-cache-x python benchmarks/ur5_heldout_levers.py --family benchmarks/scenes/heldout_ur5 \\
        --out runs/eval-heldout-ur5 [--slabs 16 | --adaptive 0.05] [--scenes heldout05 ...]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True, help="the folder evaluate_heldout.py wrote the exact maps in")
    ap.add_argument("--slabs", type=int, default=None, help="a mesh's towers in this many slabs (default: the code's)")
    ap.add_argument("--adaptive", type=float, default=None, metavar="TOL",
                    help="each mesh's slabs the fewest of 4, 8, 16 whose towers' volume is within TOL (e.g. 0.05) "
                         "of the 16 slabs' (adaptive_slabs)")
    ap.add_argument("--scenes", nargs="*", default=None, help="only these scene names")
    args = ap.parse_args(argv)
    import ease_of_reach.shapes as shapes

    if args.adaptive is not None:  # the towers found once per mesh file and scale, as the code's
        chosen = {}

        def towers(stamp, scale, _tol=float(args.adaptive)):
            hull = shapes._mesh_geometry(stamp, scale).hull
            n, _ = adaptive_slabs(shapes, hull, _tol)
            chosen[Path(stamp[0]).name] = n
            return tuple(shapes.hull_towers(hull, (0.0, 0.0), 0.0, slabs=n))

        shapes._mesh_towers = towers

    if args.slabs is not None:  # hull_towers' default, read when the estimate reads a mesh
        d = list(shapes.hull_towers.__defaults__)
        d[-1] = int(args.slabs)
        shapes.hull_towers.__defaults__ = tuple(d)
    from ease_of_reach.estimate import estimate, load_model
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.grid import ErsMap
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.scene import load_scene

    shipped, normed = [], []
    for p in sorted(args.family.glob("heldout*.yaml")):
        if args.scenes and p.stem not in args.scenes:
            continue
        whole = load_scene(p)
        model = load_model(arm=whole.arm.name)
        exact = np.asarray(ErsMap.load(args.out / p.stem / "exact.json").ers)
        weights = [t.weight for t in whole.targets] if len(whole.targets) > 1 else [1.0]
        as_is, by_grid = np.zeros_like(exact), np.zeros_like(exact)
        for i, w in enumerate(weights):
            sc = whole.for_target(i)
            est = estimate(sc, model)
            empty = estimate(sc.model_copy(update={"obstacles": ()}), model)
            count = np.asarray(est.ers) * est.cdgt_max_empty
            top = float(np.max(np.asarray(empty.ers) * empty.cdgt_max_empty))
            as_is += w * np.asarray(est.ers)
            by_grid += w * (count / top if top > 0 else 0.0 * count)
        as_is, by_grid = as_is / sum(weights), by_grid / sum(weights)
        t = time.process_time()
        estimate(shifted(whole), model)
        cpu = time.process_time() - t
        a, b = accuracy(as_is, exact), accuracy(by_grid, exact)
        shipped.append(a.are)
        normed.append(b.are)
        print(f"{p.stem}: ARE {a.are:.4f} ({a.type1}/{a.type2}/{a.type3}), grid-normalised {b.are:.4f} "
              f"({b.type1}/{b.type2}/{b.type3}); a new scene {1000 * cpu:.0f} ms CPU", flush=True)
    slabs = (f"adaptive (tol {args.adaptive}: {chosen})" if args.adaptive is not None else
             args.slabs if args.slabs is not None else shapes.TOWER_SLABS)
    print(f"{slabs} slabs: mean ARE {np.mean(shipped):.4f}, grid-normalised {np.mean(normed):.4f}")
    return 0


def reading_volume(towers: list[dict]) -> float:
    """The volume (m³) the towers' union holds at least: at each slab's heights the largest footprint of
    the towers that reach them (each tower stands from the table top to its slab's top)."""
    import math

    def area(t):
        return math.pi * t["radius"] ** 2 if t["shape"] == "cylinder" else t["size"][0] * t["size"][1]

    tops = [t["height"] if t["shape"] == "cylinder" else t["size"][2] for t in towers]
    order = np.argsort(tops)
    vol, below = 0.0, 0.0
    for k, j in enumerate(order):
        reach = max(area(towers[i]) for i in order[k:])
        vol += reach * (tops[j] - below)
        below = tops[j]
    return vol


def adaptive_slabs(shapes, hull: np.ndarray, tol: float) -> tuple[int, dict]:
    """The fewest slabs of 4, 8, 16 whose towers' :func:`reading_volume` is within ``tol`` (a fraction) of
    the 16 slabs' (a prism, whose towers are one tower at any count: 4), and each count's volume over the
    hull's (no unit)."""
    from scipy.spatial import ConvexHull

    hv = float(ConvexHull(hull).volume)
    vols = {n: reading_volume(shapes.hull_towers(hull, (0.0, 0.0), 0.0, slabs=n)) for n in (4, 8, 16)}
    n = next(n for n in (4, 8, 16) if vols[n] <= (1.0 + tol) * vols[16])
    return n, {k: round(v / hv, 3) for k, v in vols.items()}


if __name__ == "__main__":
    raise SystemExit(main())
