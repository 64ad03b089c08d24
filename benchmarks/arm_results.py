"""One table of every arm's accuracy and placement quality, from `ers evaluate` runs.

    python benchmarks/arm_results.py ARM=RUNS_ROOT [ARM=RUNS_ROOT ...]

Each RUNS_ROOT holds `eval`, `eval-eq4` (the Table 1 scenes with the arm's per-direction model and its
Eq. 4 model, on the same exact maps), `eval-val`, `eval-val-eq4` (the validation scenes) and, where
run, `eval-around`, `eval-around-eq4` (the second validation family), as made by

    ers evaluate benchmarks/scenes/scene*.yaml --arm ur5 --out ROOT/eval
    (copy ROOT/eval/*/exact.json to ROOT/eval-eq4/*/)  ers evaluate ... --model eq4 --out ROOT/eval-eq4

Prints, per arm and family and estimator: mean and largest ARE, the Type 1/2/3 totals, and the
smallest and mean placement quality (exact ERS at the base chosen from the estimate over the best
exact ERS the wheelchair can reach; "infeasible" scenes left out and counted).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def summary(run: Path) -> list[dict]:
    return json.loads((run / "summary.json").read_text())["scenes"]


def row(arm: str, family: str, kind: str, rows: list[dict]) -> str:
    are = np.array([r["are"] for r in rows])
    q = [r["placement_quality"] for r in rows if r.get("placement_quality") is not None]
    t = [sum(r[k] for r in rows) for k in ("type1", "type2", "type3")]
    infeasible = len(rows) - len(q)
    qs = f"{min(q):.2f} / {np.mean(q):.2f}" if q else "-"
    return (f"| {arm} | {family} ({len(rows)}) | {kind} | {are.mean():.3f} | {are.max():.3f} | {t[0]}/{t[1]}/{t[2]} | "
            f"{qs} | {sum(x >= 0.95 for x in q)}/{len(q)}{f' ({infeasible} infeasible)' if infeasible else ''} |")


def main(argv: list[str]) -> None:
    print("| arm | family (scenes) | estimator | mean ARE | largest ARE | Type 1/2/3 | placement quality min / mean | scenes ≥ 0.95 |")
    print("|---|---|---|---|---|---|---|---|")
    for spec in argv:
        arm, root = spec.split("=", 1)
        root = Path(root)
        for family, sub in (("Table 1", "eval"), ("validation", "eval-val"), ("around", "eval-around"),
                            ("mixed", "eval-mixed")):
            for kind, suffix in (("per-direction", ""), ("Eq. 4", "-eq4")):
                run = root / f"{sub}{suffix}"
                if (run / "summary.json").exists():
                    print(row(arm, family, kind, summary(run)))


if __name__ == "__main__":
    main(sys.argv[1:])
