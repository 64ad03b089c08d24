"""Score the shipped per-direction estimate of a family's arm on exact maps already computed.

    PYTHONPATH=src python benchmarks/score_family.py --family benchmarks/scenes/heldout_ur5b \\
        --out runs/eval-heldout-ur5b [--scenes heldout03 heldout06] [--json FILE]

Reads ``OUT/<scene>/exact.json`` (as ``benchmarks/evaluate_heldout.py`` writes them; a scene without
one is skipped and named) and prints, per scene, the ARE and Type 1/2/3 counts of the estimate of the
code on ``PYTHONPATH`` (the scenes of two targets on their combined maps, each target's own ARE and
denominator beside), then the mean. Run it with two codes on the same maps to compare them (main's and
a branch's: an answer that changes is a finding). ``--json``: the rows written there.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", type=Path, required=True)
    ap.add_argument("--out", type=Path, required=True, help="the folder holding <scene>/exact.json")
    ap.add_argument("--scenes", nargs="*", default=None, help="only these scene names (default: every heldout*.yaml)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    from ease_of_reach.estimate import estimate_targets, load_model
    from ease_of_reach.fileio import atomic_write_text
    from ease_of_reach.grid import ErsMap
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.scene import load_scene

    rows = []
    for p in sorted(args.family.glob("heldout*.yaml")):
        if args.scenes and p.stem not in args.scenes:
            continue
        f = args.out / p.stem / "exact.json"
        if not f.is_file():
            print(f"{p.stem}: no exact map at {f}: skipped", flush=True)
            continue
        scene = load_scene(p)
        exact = ErsMap.load(f)
        t0 = time.process_time()
        tm = estimate_targets(scene, load_model(arm=scene.arm.name))
        cpu = time.process_time() - t0
        a = accuracy(tm.combined.ers, exact.ers)
        row = {"scene": p.stem, "targets": len(scene.targets), **a.to_dict(), "cpu_seconds_first": round(cpu, 3),
               "denominators": [int(m.cdgt_max_empty) for m in tm.maps]}
        if len(scene.targets) > 1:
            row["exact_denominators"] = (exact.meta.get("combined") or {}).get("cdgt_max_empty")
        rows.append(row)
        extra = (f", denominators {row['denominators']} (exact {row.get('exact_denominators')})"
                 if len(scene.targets) > 1 else f", denominator {row['denominators'][0]} (exact {exact.cdgt_max_empty})")
        print(f"{p.stem}: ARE {a.are:.4f} ({a.type1}/{a.type2}/{a.type3}){extra}", flush=True)
    if rows:
        print(f"mean ARE {np.mean([r['are'] for r in rows]):.4f} over {len(rows)} scenes, "
              f"{sum(r['are'] > 0.01 for r in rows)} above 0.01", flush=True)
    if args.json is not None:
        atomic_write_text(args.json, json.dumps({"family": str(args.family), "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
