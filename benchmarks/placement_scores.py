"""Placement scores that prefer the bases the estimate is surer of, judged by the exact placement
quality on the validation families (issue 13; measured 2026-12-17, not adopted: docs/RESULTS.md,
"What changed").

    .venv/bin/python benchmarks/placement_scores.py RUNS validation,around,mixed OUT.json

``RUNS/<family>/<scene>/map.json``: each scene's exact map (``ers exact``). For every variant of the
robust score (the mean over the localisation samples; mean − λ·sd of the count, each direction's
survival an independent chance; a mix with the worst sample; a wider localisation σ), ``place()``
with that score, the chosen base checked exactly, and its quality (exact ERS / the best exact ERS of
a cell the wheelchair can reach). Prints a row per scene and each variant's minimum and mean per
family; writes every quality to OUT.json.
"""
import sys, glob, json, numpy as np
from pathlib import Path
from ease_of_reach import placement as P
from ease_of_reach.estimate import estimator
from ease_of_reach.evaluate import feasible_cells
from ease_of_reach.exact import verify_bases
from ease_of_reach.grid import ErsMap
from ease_of_reach.scene import load_scene
from ease_of_reach.planning import silence_leak_warnings
silence_leak_warnings()
orig = P.robust_ers
SCENES = Path(__file__).resolve().parent / "scenes"
NODES = np.array([-np.sqrt(3.0), 0.0, np.sqrt(3.0)]); W = np.array([1 / 6, 2 / 3, 1 / 6])

def variant(kind, lam, sigma_scale=1.0):
    def f(scene, base_xy, sigma, model=None, empty=None):
        est = scene.estimator
        p = np.asarray(base_xy, float).reshape(-1, 2)
        s = sigma * sigma_scale
        mean = np.zeros(len(p)); var = np.zeros(len(p)); worst = np.full(len(p), np.inf)
        for dx, wx in zip(NODES * s, W):
            for dy, wy in zip(NODES * s, W):
                q = p + [dx, dy]
                if kind == "mean":
                    mean += wx * wy * est.ers_at(scene, q)
                else:
                    S = est.direction_survival(scene, q)  # (n, 17)
                    c = S.sum(1) / est.cdgt_max_empty
                    mean += wx * wy * c
                    var += wx * wy * (S * (1 - S)).sum(1) / est.cdgt_max_empty ** 2
                    worst = np.minimum(worst, c)
        if kind == "mean":
            return mean
        if kind == "sd":
            return mean - lam * np.sqrt(var)
        if kind == "worst":
            return (1 - lam) * mean + lam * worst
    return f

def main():
    runs = Path(sys.argv[1])
    fams = sys.argv[2].split(",")
    variants = {"base": ("mean", 0, 1.0), "sig2": ("mean", 0, 2.0), "sig3": ("mean", 0, 3.0),
                "sd0.5": ("sd", 0.5, 1.0), "sd1": ("sd", 1.0, 1.0), "sd2": ("sd", 2.0, 1.0),
                "worst0.5": ("worst", 0.5, 1.0), "worst1": ("worst", 1.0, 1.0), "sd1sig2": ("sd", 1.0, 2.0)}
    res = {}
    for fam in fams:
        for mp in sorted((runs / fam).glob("*/map.json")):
            name = mp.parent.name
            scene = load_scene(SCENES / fam / f"{name}.yaml")
            ex = ErsMap.load(mp)
            feas = feasible_cells(scene, ex)
            best = float(np.max(np.where(feas, ex.ers, 0.0)))
            row = {}
            for vn, (k, lam, ss) in variants.items():
                P.robust_ers = variant(k, lam, ss)
                pl = P.place(scene)
                P.robust_ers = orig
                if pl.best is None:
                    row[vn] = None; continue
                v = verify_bases(scene, [pl.best.base_xy])[0]
                row[vn] = v["ers"] / best if best > 0 else None
            res[f"{fam}/{name}"] = row
            print(fam, name, " ".join(f"{k}={v:.2f}" if v is not None else f"{k}=None" for k, v in row.items()), flush=True)
    Path(sys.argv[3]).write_text(json.dumps(res, indent=1))
    for vn in variants:
        for fam in fams:
            q = [r[vn] for k, r in res.items() if k.startswith(fam + "/") and r[vn] is not None]
            print(vn, fam, "min %.3f mean %.3f n<0.95 %d" % (min(q), np.mean(q), sum(x < 0.95 for x in q)))

if __name__ == "__main__":
    main()
