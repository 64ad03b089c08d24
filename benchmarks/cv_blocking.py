"""Cross-validate the blocking models on the single-obstacle dataset: Eq. 4 (Gaussians) vs per-direction.

    .venv/bin/python benchmarks/cv_blocking.py DATASET [--folds 5] [--bandwidth 0.025,0.025,0.12 ...]
                                               [--prior 1.0 ...] [--body]

For each fold, both models are trained on the other folds' samples and predict the held-out samples'
exact maps; printed: the mean single-obstacle ARE (Eq. 11) and RMSE of each. Folds are by sample
index (i mod folds), so the split is the same on every run.

``--body`` adds the grasp re-check (`ers train`'s default, docs/BLOCKING.md): the arm's body at the
empty scene's cached grasps and the hand's sweep, nothing learned, so the same model in every fold.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from ease_of_reach.blocking.dataset import load_dataset  # noqa: E402
from ease_of_reach.blocking.directional import DirectionalModel, sample_terms  # noqa: E402
from ease_of_reach.blocking.fit import fit_dataset  # noqa: E402
from ease_of_reach.blocking.model import DEFAULT_SPAN, BlockingModel  # noqa: E402
from ease_of_reach.blocking.training_scene import training_scene_dict  # noqa: E402
from ease_of_reach.metrics import are  # noqa: E402
from ease_of_reach.scene import scene_from_dict  # noqa: E402


def cube_scene(s):
    return scene_from_dict(training_scene_dict([{"shape": "box", "position": [float(v) for v in s["position"]],
                                                 "size": [float(s["size"])] * 3, "yaw": float(s["bearing"])}]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--span", type=float, default=DEFAULT_SPAN)
    ap.add_argument("--prior", type=float, action="append", default=None,
                    help="prior weight of h = 0, in typical samples; repeat to compare (default: the model's)")
    ap.add_argument("--bandwidth", action="append", default=None,
                    help="distance,size,angle kernel widths (m, m, rad); repeat to compare")
    ap.add_argument("--body", action="store_true", help="also the model with the arm's body checked")
    args = ap.parse_args(argv)
    config, samples = load_dataset(args.dataset)
    opts = config.options.to_dict()
    t0 = time.perf_counter()
    from ease_of_reach.training import arm_base_ring

    ring = arm_base_ring(config.arm)  # as `ers train`: the footprint left out of the fits
    terms = [sample_terms(s, opts, arm=config.arm, ring=ring) for s in samples]
    print(f"{len(samples)} samples; per-sample terms in {time.perf_counter() - t0:.1f} s")
    table, _ = fit_dataset(samples)
    X = np.column_stack([table["distance"], table["size"]])
    sig = table["sigma"].copy()
    sig[table["A"] <= 0] = np.nan
    Y = np.column_stack([table["A"], sig])
    idx = np.array([s["index"] for s in samples])
    from ease_of_reach.blocking.directional import DEFAULT_BANDWIDTH, DEFAULT_PRIOR_SAMPLES

    bws = [tuple(float(v) for v in b.split(",")) for b in args.bandwidth] if args.bandwidth else [DEFAULT_BANDWIDTH]
    priors = args.prior or [DEFAULT_PRIOR_SAMPLES]
    variants = [(b, p) for b in bws for p in priors]
    res = {"eq4": []} | {f"directional {b} prior {p}": [] for b, p in variants}
    if args.body:
        recheck = DirectionalModel().fit(samples, opts, arm=config.arm, body=True)
        if not recheck.body_check:
            raise SystemExit("the dataset's grid is not the default scene's: no cached grasps to re-check")
        res["the grasp re-check (nothing learned)"] = []
    for f in range(args.folds):
        tr, te = idx % args.folds != f, idx % args.folds == f
        eq4 = BlockingModel(span=args.span).fit(X[tr], Y[tr])
        dirs = {(b, p): DirectionalModel(span=args.span, bandwidth=b, prior_samples=p).fit(
            [s for s, k in zip(samples, tr) if k], opts, [t for t, k in zip(terms, tr) if k]) for b, p in variants}
        for s in (s for s, k in zip(samples, te) if k):
            act = s["cdgt"] / s["cdgt_max_empty"]
            empty = s["empty_cdgt"] / s["cdgt_max_empty"]
            Xg, Yg = np.meshgrid(s["x"], s["y"])
            P = np.column_stack([Xg.ravel(), Yg.ravel()])
            b = eq4.blocking(P, (0.0, 0.0), [(tuple(s["position"]), s["distance"], s["size"])]).reshape(act.shape)
            est = np.maximum(empty - b, 0.0)
            res["eq4"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
            sc = cube_scene(s)
            for (bw, pr), m in dirs.items():
                est = m.ers_at(sc, P).reshape(act.shape)
                res[f"directional {bw} prior {pr}"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
            if args.body:
                est = recheck.ers_at(sc, P).reshape(act.shape)
                res["the grasp re-check (nothing learned)"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
    for k, v in res.items():
        v = np.array(v)
        print(f"{k:40s} ARE {v[:, 0].mean():.4f}  RMSE {v[:, 1].mean():.4f}  (n={len(v)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
