"""Evaluate the held-out family (benchmarks/scenes/heldout/) with both shipped estimators.

    nice -n 10 .venv/bin/python benchmarks/evaluate_heldout.py [--family DIR] [--out runs/eval-heldout] [--workers 2]

The same as ``ers evaluate benchmarks/scenes/heldout/*.yaml --out OUT/per-direction`` and, on the same
exact maps (copied, then reused), ``... --out OUT/eq4 --model eq4``, through
:func:`ease_of_reach.evaluate.evaluate`, which also scores the family's scenes of two targets (on their
combined maps) that ``ers evaluate`` refuses. Then
``benchmarks/write_results.py ... --heldout OUT/per-direction OUT/eq4`` puts the table in
docs/RESULTS.md. Resumes: an exact map already in OUT for the same scene and settings is reused.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

FAMILY = Path(__file__).resolve().parent / "scenes" / "heldout"


def main(argv=None) -> int:
    from ease_of_reach.estimate import load_model, shipped_model_path
    from ease_of_reach.evaluate import evaluate

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", type=Path, default=FAMILY,
                    help="the family's folder (default benchmarks/scenes/heldout; the second: .../heldout2)")
    ap.add_argument("--out", type=Path, default=Path("runs/eval-heldout"))
    ap.add_argument("--workers", type=int, default=None, help="exact-engine processes (default: all cores)")
    args = ap.parse_args(argv)
    scenes = sorted(str(p) for p in args.family.glob("heldout*.yaml"))
    if not scenes:
        ap.error(f"{args.family}: no heldout*.yaml scene in it")
    first, eq4 = args.out / "per-direction", args.out / "eq4"
    rows = evaluate(scenes, first, workers=args.workers, progress=True)
    for r in rows:
        (eq4 / r["scene"]).mkdir(parents=True, exist_ok=True)
        shutil.copy(first / r["scene"] / "exact.json", eq4 / r["scene"] / "exact.json")
    rows4 = evaluate(scenes, eq4, workers=args.workers, model=load_model(shipped_model_path(kind="eq4")))
    for r, r4 in zip(rows, rows4):
        print(f"{r['scene']}: ARE {r['are']:.3f} ({r['type1']}/{r['type2']}/{r['type3']}), "
              f"Eq. 4 {r4['are']:.3f} ({r4['type1']}/{r4['type2']}/{r4['type3']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
