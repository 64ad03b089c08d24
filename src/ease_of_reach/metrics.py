"""The paper's accuracy measures of an estimated ERS map against the exact one (Eqs. 10–11).

* P = {p | ERS_est(p) > 0 ∨ ERS_act(p) > 0}, the relevant cells (Eq. 10);
* ARE = Σ_{p∈P} |ERS_est(p) − ERS_act(p)| / #P, the average relevant error (Eq. 11);
* Type 1: both > 0 and different (a suboptimal choice, minor); Type 2: ERS_act > 0 and ERS_est = 0
  (a feasible position overlooked); Type 3: ERS_act = 0 and ERS_est > 0 (an infeasible position
  believed feasible).

"Different" and "= 0" are taken with a tolerance ``tol`` (default 1e-9) so that floating-point noise in
the estimate does not count as an error.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: Codes of :func:`error_types`'s map.
AGREE_ZERO, AGREE, TYPE1, TYPE2, TYPE3 = 0, 1, 2, 3, 4


def _pair(est, act) -> tuple[np.ndarray, np.ndarray]:
    est, act = np.asarray(est, dtype=float), np.asarray(act, dtype=float)
    if est.shape != act.shape:
        raise ValueError(f"maps differ in shape: {est.shape} vs {act.shape}")
    return est, act


def relevant(est: np.ndarray, act: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Eq. 10: the boolean mask of cells where either map is positive."""
    est, act = _pair(est, act)
    return (est > tol) | (act > tol)


def are(est: np.ndarray, act: np.ndarray, tol: float = 1e-9) -> float:
    """Eq. 11: the average relevant error (0 when no cell is relevant)."""
    est, act = _pair(est, act)
    P = relevant(est, act, tol)
    return float(np.abs(est - act)[P].mean()) if P.any() else 0.0


def error_types(est: np.ndarray, act: np.ndarray, tol: float = 1e-9) -> np.ndarray:
    """Per-cell code: 0 both zero, 1 both positive and equal, 2 Type 1, 3 Type 2, 4 Type 3."""
    est, act = _pair(est, act)
    e, a = est > tol, act > tol
    out = np.full(est.shape, AGREE_ZERO, dtype=int)
    out[e & a] = AGREE
    out[e & a & (np.abs(est - act) > tol)] = TYPE1
    out[a & ~e] = TYPE2
    out[e & ~a] = TYPE3
    return out


@dataclass(frozen=True)
class Accuracy:
    """ARE and error counts of one estimate against its exact map."""

    are: float
    relevant: int
    type1: int
    type2: int
    type3: int
    cells: int

    def to_dict(self) -> dict:
        """Plain dict."""
        return asdict(self)


def accuracy(est: np.ndarray, act: np.ndarray, tol: float = 1e-9) -> Accuracy:
    """All of the paper's measures at once."""
    t = error_types(est, act, tol)
    return Accuracy(are=are(est, act, tol), relevant=int(relevant(est, act, tol).sum()),
                    type1=int((t == TYPE1).sum()), type2=int((t == TYPE2).sum()), type3=int((t == TYPE3).sum()),
                    cells=int(t.size))
