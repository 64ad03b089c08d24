"""Cross-validate the blocking models on the single-obstacle dataset: Eq. 4 (Gaussians) vs per-direction.

    .venv/bin/python benchmarks/cv_blocking.py DATASET [--folds 5] [--bandwidth 0.025,0.025,0.12 ...]
                                               [--prior 1.0 ...] [--body]

For each fold, both models are trained on the other folds' samples and predict the held-out samples'
exact maps; printed: the mean single-obstacle ARE (Eq. 11) and RMSE of each. Folds are by sample
index (i mod folds), so the split is the same on every run.

``--body`` adds the per-direction model with the arm's body checked at the empty scene's cached grasps
(`ers train`'s default since 2026-12-18, docs/BLOCKING.md): its 17 rescue chances are learned once on
all the samples (a small leak, 17 numbers of 1300 samples), its plateau and Gaussians per fold; and the
same without the Gaussian part (`ers train`'s default since 2026-12-21: its plateau alone per fold); and
that with the other IK branches checked where the first-tier grasps are blocked (`ers train`'s default
since the evening of 2026-12-21: two chances per direction, learned like the rescue chances).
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
        from ease_of_reach.blocking.body import rescue_rates
        from ease_of_reach.blocking.directional import DirectionalEmpty, body_of

        probe = DirectionalModel()  # the dataset's grid, options and arm: what body_of reads
        probe.options = {k: float(opts[k]) for k in ("padding", "standoff", "approach_step")}
        s0 = samples[0]
        probe.empty = DirectionalEmpty(s0["x"], s0["y"], np.moveaxis(s0["empty_status"] == 0, -1, 0),
                                       int(s0["cdgt_max_empty"]))
        probe.provenance_ = {"arm": {"name": config.arm}}
        bodies = body_of(probe)
        first = [sample_terms(s, opts, arm=config.arm, ring=ring, bodies=bodies) for s in samples]
        rescue = rescue_rates(np.sum([t["body"][0] for t in first], axis=0), np.sum([t["body"][1] for t in first], axis=0))
        body_terms = [sample_terms(s, opts, arm=config.arm, ring=ring, bodies=bodies, rescue=rescue) for s in samples]
        nog_terms = [sample_terms(s, opts, arm=config.arm, ring=ring, bodies=bodies, rescue=rescue, gaussian=False)
                     for s in samples]
        res["directional, the arm's body checked"] = []
        res["... and no Gaussian"] = []
        alt_bodies = body_of(probe, True)
        first = [sample_terms(s, opts, arm=config.arm, ring=ring, bodies=alt_bodies) for s in samples]
        c = [np.sum([t["body"][i] for t in first], axis=0) for i in range(4)]
        rescue2, alternative = rescue_rates(c[0], c[1]), rescue_rates(c[2], c[3])
        alt_terms = [sample_terms(s, opts, arm=config.arm, ring=ring, bodies=alt_bodies, rescue=rescue2,
                                  alternative=alternative, gaussian=False) for s in samples]
        res["... and the other IK branches (the default)"] = []
        print(f"the arm's body: {len(bodies)} cached grasps; rescue {np.round(rescue, 3).tolist()}")
        print(f"with {len(alt_bodies.alternatives.group)} other branches: rescue {np.round(rescue2, 3).tolist()}, "
              f"alternative {np.round(alternative, 3).tolist()}")
    for f in range(args.folds):
        tr, te = idx % args.folds != f, idx % args.folds == f
        eq4 = BlockingModel(span=args.span).fit(X[tr], Y[tr])
        dirs = {(b, p): DirectionalModel(span=args.span, bandwidth=b, prior_samples=p).fit(
            [s for s, k in zip(samples, tr) if k], opts, [t for t, k in zip(terms, tr) if k]) for b, p in variants}
        if args.body:
            mb = DirectionalModel(span=args.span).fit([s for s, k in zip(samples, tr) if k], opts,
                                                      [t for t, k in zip(body_terms, tr) if k], arm=config.arm,
                                                      gaussian=True)
            mn = DirectionalModel(span=args.span).fit([s for s, k in zip(samples, tr) if k], opts,
                                                      [t for t, k in zip(nog_terms, tr) if k], arm=config.arm,
                                                      gaussian=False)
            for m in (mb, mn):
                m.rescue_ = rescue
                m.__dict__["_bodies"] = bodies
            ma = DirectionalModel(span=args.span).fit([s for s, k in zip(samples, tr) if k], opts,
                                                      [t for t, k in zip(alt_terms, tr) if k], arm=config.arm,
                                                      gaussian=False)
            ma.rescue_, ma.alternative_ = rescue2, alternative
            ma.__dict__["_bodies"] = alt_bodies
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
                est = mb.ers_at(sc, P).reshape(act.shape)
                res["directional, the arm's body checked"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
                est = mn.ers_at(sc, P).reshape(act.shape)
                res["... and no Gaussian"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
                est = ma.ers_at(sc, P).reshape(act.shape)
                res["... and the other IK branches (the default)"].append((are(est, act), float(np.sqrt(np.mean((est - act) ** 2)))))
    for k, v in res.items():
        v = np.array(v)
        print(f"{k:40s} ARE {v[:, 0].mean():.4f}  RMSE {v[:, 1].mean():.4f}  (n={len(v)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
