"""Fit an arm's calibration (P(feasible | estimated count of directions)) on the validation scenes,
and check it on the other families.

    python benchmarks/calibrate.py ARM RUNS_ROOT [--write]

RUNS_ROOT holds `ers evaluate` runs as `benchmarks/arm_results.py` reads them: `eval-val` and
`eval-val-eq4` (fitted on), `eval-around[-eq4]`, `eval-mixed[-eq4]` and `eval[-eq4]` (Table 1; checked on, never fitted
on). `--write` writes `src/ease_of_reach/data/models/ARM-calibration.json`. Prints, per estimator and
family, each bin's predicted chance against the observed share of feasible cells, and the Brier score
of the calibrated chance against the Brier score of "feasible iff the estimate is above 0".
"""

from __future__ import annotations

import glob
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from ease_of_reach.blocking.calibration import EDGES, Calibration, calibration_path  # noqa: E402


def cells(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """Estimated counts of directions and exact feasibility of every cell of every scene of a run."""
    E, F = [], []
    for ex_path in sorted(glob.glob(str(run / "*" / "exact.json"))):
        ex = json.loads(Path(ex_path).read_text())
        es = json.loads(Path(ex_path).with_name("estimate.json").read_text())
        # the unrounded count (what placement reads); older runs have only the map (then unrounded too)
        E.append(np.asarray(es["cdgt_est"], dtype=float).ravel() if "cdgt_est" in es
                 else np.asarray(es["ers"], dtype=float).ravel() * es["cdgt_max_empty"])
        F.append(np.asarray(ex["cdgt"]).ravel() > 0)
    return np.concatenate(E), np.concatenate(F)


def report(cal: Calibration, e: np.ndarray, f: np.ndarray) -> str:
    p = cal.p_feasible(e)
    brier = float(np.mean((p - f) ** 2))
    brier0 = float(np.mean(((e > 1e-9).astype(float) - f) ** 2))
    k = np.clip(np.searchsorted(np.asarray(cal.edges), e, side="right") - 1, 0, len(cal.p) - 1)
    bins = []
    for b in range(len(cal.p)):
        m = (k == b) & (e > 1e-9)
        if m.any():
            bins.append(f"{cal.p[b]:.2f}/{f[m].mean():.2f} ({int(m.sum())})")
    zero = f[e <= 1e-9]
    return (f"estimate 0: {zero.mean() if len(zero) else 0:.3f} feasible ({len(zero)}); bins predicted/observed (cells): "
            + ", ".join(bins) + f"; Brier {brier:.4f} (estimate > 0 as the chance: {brier0:.4f})")


def main(argv: list[str]) -> None:
    arm, root = argv[0], Path(argv[1])
    out = {"arm": arm, "fitted_on": "validation scenes (benchmarks/scenes/validation)",
           "date": time.strftime("%Y-%m-%d"), "edges_are": "estimated count of directions (ERS_est x CDGT_max)"}
    for kind, suffix in (("recheck", ""), ("eq4", "-eq4")):
        e, f = cells(root / f"eval-val{suffix}")
        cal = Calibration.fit(e, f, EDGES)
        out[kind] = cal.to_dict()
        print(f"## {arm} {kind}")
        for fam, sub in (("validation (fitted on)", "eval-val"), ("around", "eval-around"), ("mixed", "eval-mixed"),
                         ("Table 1", "eval")):
            run = root / f"{sub}{suffix}"
            if run.is_dir():
                print(f"- {fam}: {report(cal, *cells(run))}")
    if "--write" in argv:
        path = calibration_path(arm)
        path.write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv[1:])
