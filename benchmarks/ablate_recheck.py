"""What each part of the shipped default estimate (the grasp re-check) is worth, on whole scenes.

    nice -n 10 .venv/bin/python benchmarks/ablate_recheck.py SCENE_DIR EXACT_DIR [--out FILE.json] [--workers N]

SCENE_DIR: a family's scene files (``*.yaml``, e.g. benchmarks/scenes/validation); EXACT_DIR: one
folder per scene holding its exact map as ``<scene>/exact.json`` (``ers evaluate``'s layout; a scene
without one, or with one of other settings, is computed there first, resumably). Each variant is the
shipped JACO model (``data/models/jaco.json``) loaded afresh (no memo shared between variants) with
one part of its geometry left out (it has nothing learned left to remove: the learned plateau and
chances of the model-file version 1 were removed after this script showed they changed no cell):

* ``no other IK branches``: only the cached grasp and the top grasp's rolls count, not the other IK
  branches of the arm (``alternatives`` False);
* ``no hand sweep``: the hand's swept volume not checked.

Prints and writes (``--out``) each variant's ARE and Type 1/2/3 per scene and their mean / sums, how
many cells of its maps differ from the full model's (``changed_cells``, of ``cells``), the largest
change of the unrounded count of directions at any cell of any target (``max_count_change``: what
placement and the calibration read), and the scenes whose chosen base (``ers place``) moved
(``moved_placements``; their exact ERS is not checked here).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

VARIANTS = (("full", {}),
            ("no other IK branches", {"alternatives": False}),
            ("no hand sweep", {"hand": False}))


def exact_map(scene, d: Path, workers):
    """The exact map of ``scene`` in ``d/exact.json`` (computed there first where missing or stale)."""
    from evaluate_heldout import exact_map_of

    return exact_map_of(scene, d / "exact.json", workers)


def variant_model(alternatives: bool = True):
    """The shipped default model, a fresh object; without the other IK branches where ``alternatives`` is False."""
    from ease_of_reach.blocking.directional import DirectionalModel
    from ease_of_reach.estimate import shipped_model_path

    m = DirectionalModel.load(shipped_model_path())
    m.alternatives = m.alternatives and alternatives
    return m


def unrounded(scene, model) -> list:
    """Each target's unrounded estimated count of directions on the scene's grid (ny, nx)."""
    from ease_of_reach.estimate import estimator

    x, y = scene.grid_xy()
    P = np.column_stack([a.ravel() for a in np.meshgrid(x, y)])
    out = []
    for i in range(len(scene.targets)):
        sc = scene.for_target(i)
        est = estimator(model, scene=sc)
        out.append(est.ers_at(est.prepare(sc), P).reshape(len(y), len(x)) * est.cdgt_max_empty)
    return out


def main(argv=None) -> int:
    from ease_of_reach.blocking import directional as D
    from ease_of_reach.blocking.hand import TOP, TOP_BINS
    from ease_of_reach.estimate import estimate
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.placement import place
    from ease_of_reach.scene import load_scene

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scenes", type=Path)
    ap.add_argument("exact", type=Path)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    names = sorted(p.stem for p in args.scenes.glob("*.yaml"))
    scenes = {n: load_scene(args.scenes / f"{n}.yaml") for n in names}
    exact = {n: exact_map(scenes[n], args.exact / n, args.workers) for n in names}
    real_hand = D.hand_blocked

    def no_hand(scene, *a, obstacles=None, **kw):
        return np.zeros((len(scene.obstacles if obstacles is None else obstacles), TOP + TOP_BINS), dtype=bool)

    out, full, full_counts, full_bases = {}, {}, {}, {}
    for name, v in VARIANTS:
        D.hand_blocked = real_hand if v.get("hand", True) else no_hand
        try:
            m = variant_model(v.get("alternatives", True))
            maps = {n: estimate(scenes[n], m).ers for n in names}
            counts = {n: unrounded(scenes[n], m) for n in names}
            bases = {n: (None if (b := place(scenes[n], model=m).best) is None else [round(float(c), 9) for c in b.base_xy])
                     for n in names}
        finally:
            D.hand_blocked = real_hand
        rows = {n: accuracy(maps[n], exact[n].ers).to_dict() for n in names}
        full = full or maps
        full_counts = full_counts or counts
        full_bases = full_bases or bases
        moved_at = [n for n in names if bases[n] != full_bases[n]]
        moved = max(float(np.max(np.abs(a - b))) for n in names for a, b in zip(counts[n], full_counts[n]))
        changed = sum(int((np.abs(maps[n] - full[n]) > 1e-9).sum()) for n in names)
        cells = sum(int(maps[n].size) for n in names)
        mean = float(np.mean([r["are"] for r in rows.values()]))
        t = [sum(r[k] for r in rows.values()) for k in ("type1", "type2", "type3")]
        out[name] = {"mean_are": mean, "type1": t[0], "type2": t[1], "type3": t[2], "changed_cells": changed, "max_count_change": moved,
                     "moved_placements": moved_at,
                     "cells": cells, "scenes": rows}
        print(f"{name:22s} mean ARE {mean:.4f}  Type 1/2/3 {t[0]}/{t[1]}/{t[2]}  changed {changed}/{cells}  count ±{moved:.3f}  "
              f"placements moved {len(moved_at)} {' '.join(moved_at)}  "
              + " ".join(f"{r['are']:.3f}" for r in rows.values()), flush=True)
    if args.out is not None:
        from ease_of_reach.fileio import atomic_write_text

        atomic_write_text(args.out, json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
