"""How good can a placement be? The placement search run on the exact map itself (issue 13).

    .venv/bin/python benchmarks/placement_oracle.py RUNS [--families validation,around,mixed] [--arm NAME]
                                                    [--out OUT.json]

Issue 13 asks for a placement quality (the exact ERS at the chosen arm base over the best exact ERS of
a grid cell the wheelchair can reach) of at least 0.95 in every scene, from the estimate alone. This
script separates what the estimate's errors cost from what the search itself costs: for every scene
of the families it runs ``place()`` three ways and checks each chosen base with the exact engine
(``verify_bases``, at the chosen position itself, which lies between the grid's cells):

* ``estimate``: the shipped estimate (what docs/RESULTS.md reports);
* ``oracle``: an "estimate" that is the scene's exact map, read between cells by the same bilinear
  interpolation (:class:`ExactMapEstimator`), with the default search (localisation σ 3 cm);
* ``oracle σ=0``: the same without the localisation robustness.

An oracle quality below 0.95 is what the search gives away with a perfect estimate: the chosen base
is a point between cells, where the exact count is not the interpolation of the cells'. Exact maps
are read from ``RUNS/<family>/<scene>/map.json`` (``ers exact``'s output) or computed and written
there (family ``table1``: the seven scenes of ``benchmarks/scenes/`` itself; ``--arm``: every scene
with that arm instead of its own). Prints a row per scene and per family the minimum, the mean and the scenes below 0.95; writes
every figure to OUT.json (default ``RUNS/oracle.json``). A few minutes on 2 cores.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

SCENES = Path(__file__).resolve().parent / "scenes"


class ExactMapEstimator:
    """An estimator (the protocol of :mod:`ease_of_reach.blocking.estimator`) whose ERS is the scene's
    exact map, read between cells bilinearly (:class:`~ease_of_reach.blocking.estimator.CupGrid`, 0
    one cell beyond the grid). ``provenance``: the shipped model's, so that the arm checks pass; it has
    no calibration (every base counts as sure)."""

    kind = "exact-map"
    centre = "none"
    n_samples_ = 0

    def __init__(self, exact_map, cup_xy, provenance: dict):
        from ease_of_reach.blocking.estimator import CupGrid

        self.cup = np.asarray(cup_xy, dtype=float)[:2]
        self.grid = CupGrid(np.asarray(exact_map.x) - self.cup[0], np.asarray(exact_map.y) - self.cup[1],
                            exact_map.ers)
        self.cdgt_max_empty = int(exact_map.cdgt_max_empty)
        self.provenance_ = provenance

    def prepare(self, scene):
        from ease_of_reach.blocking.estimator import PreparedScene

        return PreparedScene(self, scene, self.cup)

    def ers_at(self, scene, p_xy):
        return self.grid.at(np.asarray(p_xy, dtype=float).reshape(-1, 2) - self.cup)

    def direction_survival(self, scene, p_xy):
        return None


def robust_exact(scene, base_xy, verify_bases, sigma: float = 0.03) -> float:
    """The exact ERS expected at ``base_xy`` (m) under a localisation error N(0, σ² I): the placement's
    3 x 3 Gauss–Hermite rule (``placement.robust_ers``) with every node checked by the exact engine."""
    nodes = np.array([-np.sqrt(3.0), 0.0, np.sqrt(3.0)]) * sigma
    w = np.array([1 / 6, 2 / 3, 1 / 6])
    bases = [[base_xy[0] + dx, base_xy[1] + dy] for dx in nodes for dy in nodes]
    ers = np.array([c["ers"] for c in verify_bases(scene, bases)])
    return float((np.outer(w, w).ravel() * ers).sum())


def exact_map_of(scene, path: Path):
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.grid import ErsMap

    if path.is_file():
        return ErsMap.load(path)
    m = compute_exact(scene).map
    path.parent.mkdir(parents=True, exist_ok=True)
    m.save(path)
    return m


def main() -> int:
    from ease_of_reach.errors import ErsError
    from ease_of_reach.estimate import estimator, load_model, shipped_model_path
    from ease_of_reach.evaluate import feasible_cells
    from ease_of_reach.exact import verify_bases
    from ease_of_reach.placement import PlacementOptions, place
    from ease_of_reach.planning import silence_leak_warnings
    from ease_of_reach.scene import load_scene

    import argparse

    silence_leak_warnings()
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", type=Path)
    ap.add_argument("--families", default="validation,around,mixed")
    ap.add_argument("--arm", default=None)
    ap.add_argument("--model", default=None, help="the estimate's model: 'eq4' for the arm's shipped Eq. 4 model "
                    "(default: its per-direction model)")
    ap.add_argument("--ways", default="estimate,oracle,oracle σ=0", help="which of the three to run")
    ap.add_argument("--robust", action="store_true",
                    help="also the exact ERS expected under the localisation error at each chosen base (the "
                         "search's own criterion: the same 3 x 3 Gauss-Hermite nodes, each base checked exactly)")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args()
    runs, fams = args.runs, args.families.split(",")
    out = args.out or runs / "oracle.json"
    ways = tuple(args.ways.split(","))
    res: dict = {}
    for fam in fams:
        for f in sorted((SCENES if fam == "table1" else SCENES / fam).glob("*.yaml")):  # e.g. targets/bottle
            scene = load_scene(f)
            if args.arm:
                scene = scene.with_arm(args.arm)
            try:
                model = (load_model(shipped_model_path(scene.arm.name, "eq4")) if args.model == "eq4" else None)
                estimator(model, None, scene)
            except ErsError as e:  # e.g. a target wider than this arm's open hand
                print(fam, f.stem, f"skipped: {e}", flush=True)
                continue
            ex = exact_map_of(scene, runs / fam / f.stem / "map.json")
            feas = feasible_cells(scene, ex)
            best = float(np.max(np.where(feas, ex.ers, 0.0)))
            shipped = estimator(None, None, scene)
            oracle = ExactMapEstimator(ex, scene.target.position, shipped.provenance_)
            row = {}
            for way in ways:
                if way == "estimate":
                    pl = place(scene, model=model)
                else:
                    opts = PlacementOptions() if way == "oracle" else replace(PlacementOptions(), localisation_sigma=0.0)
                    pl = place(scene, opts, model=oracle)
                if pl.best is None or best <= 0:
                    row[way] = None
                    continue
                v = verify_bases(scene, [pl.best.base_xy])[0]
                row[way] = {"quality": v["ers"] / best, "base": list(pl.best.base_xy), "cdgt": v["cdgt"],
                            "best_cdgt": int(round(best * ex.cdgt_max_empty))}
                if args.robust:
                    row[way]["robust_exact"] = robust_exact(scene, pl.best.base_xy, verify_bases)
            res[f"{fam}/{f.stem}"] = row
            cells = " ".join(f"{w}={r['quality']:.2f} ({r['cdgt']}/{r['best_cdgt']})" if r else f"{w}=none"
                             for w, r in row.items())
            print(fam, f.stem, cells, flush=True)
    out.write_text(json.dumps(res, indent=1, ensure_ascii=False) + "\n")
    print()
    print("| family | way | lowest quality | mean | scenes below 0.95 |")
    print("|---|---|---|---|---|")
    for fam in fams:
        for way in ways:
            q = [r[way]["quality"] for k, r in res.items() if k.startswith(fam + "/") and r[way] is not None]
            print(f"| {fam} | {way} | {min(q):.2f} | {np.mean(q):.3f} | {sum(x < 0.95 for x in q)} of {len(q)} |")
    if args.robust and "oracle" in ways:
        print()
        print("The expected exact ERS at the chosen base over that at the search-on-the-exact-map's choice (σ 3 cm):")
        print("| family | way | lowest | mean | scenes below 0.95 |")
        print("|---|---|---|---|---|")
        for fam in fams:
            for way in ways:
                q = [r[way]["robust_exact"] / r["oracle"]["robust_exact"] for k, r in res.items()
                     if k.startswith(fam + "/") and r[way] is not None and r.get("oracle") and r["oracle"]["robust_exact"] > 0]
                if q:
                    print(f"| {fam} | {way} | {min(q):.2f} | {np.mean(q):.3f} | {sum(x < 0.95 for x in q)} of {len(q)} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
