"""What each part of the per-direction estimate is worth: ablations on the dataset and validation scenes.

    .venv/bin/python benchmarks/ablate_directional.py DATASET [VALIDATION_EXACT_DIR]

Variants: the full model; without the learned plateau (h = 0; A and σ refitted); without the hand's
sweep (the plateau learns everything base-independent); without both (the empty map times the
Gaussians' product). Prints, for each, the 5-fold cross-validated single-obstacle ARE and, given the
folder of the validation scenes' exact maps (runs/val, see compare_estimators.py), the mean ARE over
them of the variant trained on every sample.

The variants are of the model without the arm's body check (h, and the Gaussian part g): `ers train`'s
default since 2026-12-18 checks the body at the cached grasps and, since 2026-12-21, has no Gaussian
part; `cv_blocking.py DATASET --body` cross-validates that model against these.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from cv_blocking import cube_scene  # noqa: E402
from ease_of_reach.blocking import directional as D  # noqa: E402
from ease_of_reach.blocking.dataset import load_dataset  # noqa: E402
from ease_of_reach.estimate import estimate  # noqa: E402
from ease_of_reach.grid import ErsMap  # noqa: E402
from ease_of_reach.metrics import are  # noqa: E402
from ease_of_reach.scene import scene_from_dict  # noqa: E402


def no_hand(scene, *args, **kw):
    from ease_of_reach.blocking.hand import TOP, TOP_BINS

    return np.zeros((len(scene.obstacles), TOP + TOP_BINS), dtype=bool)


def main() -> int:
    config, samples = load_dataset(sys.argv[1])
    val = sorted(Path(sys.argv[2]).glob("*/map.json")) if len(sys.argv) > 2 else []
    exact = [ErsMap.load(p) for p in val]
    opts = config.options.to_dict()
    idx = np.array([s["index"] for s in samples])
    real_hand = D.hand_blocked
    from ease_of_reach.training import arm_base_ring

    ring = arm_base_ring(config.arm)  # as `ers train`: the footprint left out of the fits
    for name, plateau, hand in (("full", True, True), ("no plateau", False, True), ("no hand sweep", True, False),
                                ("neither", False, False)):
        D.hand_blocked = real_hand if hand else no_hand
        terms = [D.sample_terms(s, opts, plateau=plateau, arm=config.arm, ring=ring) for s in samples]

        def fit(mask):
            m = D.DirectionalModel().fit([s for s, k in zip(samples, mask) if k], opts,
                                         [t for t, k in zip(terms, mask) if k])
            if not plateau:
                m.ring_, m.top_ = np.zeros_like(m.ring_), np.zeros_like(m.top_)
            return m

        cv = []
        for f in range(5):
            m = fit(idx % 5 != f)
            for s in (s for s, k in zip(samples, idx % 5 == f) if k):
                X, Y = np.meshgrid(s["x"], s["y"])
                est = m.ers_at(cube_scene(s), np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
                cv.append(are(est, s["cdgt"] / s["cdgt_max_empty"]))
        line = f"{name:14s} single-obstacle CV ARE {np.mean(cv):.4f}"
        if exact:
            m = fit(np.ones(len(samples), dtype=bool))
            v = [are(estimate(scene_from_dict(e.meta["scene"]), m).ers, e.ers) for e in exact]
            line += f"   validation scenes mean ARE {np.mean(v):.4f}"
        print(line, flush=True)
    D.hand_blocked = real_hand
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
