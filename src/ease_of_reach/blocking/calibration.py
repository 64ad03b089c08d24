"""How sure an estimate is: the calibrated chance that a base is feasible (exact CDGT > 0), per arm.

An estimate gives each base an estimated count of directions (``ERS_est × CDGT_max``). How often a base
with that count is really feasible is measured on exact maps: the chance rises with the count, and by
how much depends on the arm and the estimator (the JACO's per-direction estimate: about 0.8 at 0.5–1
directions, 0.99 from 3 up; the UR5's: 0.4 and 0.7). A :class:`Calibration` is that table, fitted on
the validation scenes' exact maps (never on Table 1's), monotone (pool-adjacent-violators), and checked
on the other families (docs/RESULTS.md). An estimate of 0 is 0: it is 0 only where the geometry or
every direction's survival says so, and no exact map had a feasible base there. Every bin's chance
is measured: a bin of :data:`EDGES` that no fitted cell fell in is merged into the bin below it (the
lowest such bins into the first bin with cells), so a table never carries a value no case gave.

Files: ``data/models/<arm>-calibration.json``, one table per estimator kind (``recheck``, ``eq4``),
written by ``benchmarks/calibrate.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ..memo import cached

#: Bin edges on the estimated count of directions (the last bin is open).
EDGES = (0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 5.0, 8.0)
#: What ``ers place`` asks of the chosen base, when some candidate has it.
MIN_FEASIBLE = 0.9


def _pav(p: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The non-decreasing sequence nearest ``p`` in weighted least squares (pool adjacent violators)."""
    blocks = [[float(pi), float(wi), 1] for pi, wi in zip(p, w)]
    out: list[list[float]] = []
    for b in blocks:
        out.append(b)
        while len(out) > 1 and out[-2][0] > out[-1][0]:
            v2, w2, n2 = out.pop()
            v1, w1, n1 = out.pop()
            wt = w1 + w2
            out.append([(v1 * w1 + v2 * w2) / wt if wt > 0 else (v1 + v2) / 2, wt, n1 + n2])
    return np.concatenate([np.full(int(n), v) for v, _, n in out])


@dataclass(frozen=True)
class Calibration:
    """P(feasible | estimated count of directions) as a step function over :data:`EDGES`."""

    edges: tuple[float, ...]
    p: tuple[float, ...]  # one per bin (len(edges)), non-decreasing
    n: tuple[int, ...]  # the cells each bin was fitted on, each at least 1 (:meth:`merged`)
    p0: float = 0.0  # the chance at an estimate of 0 (the per-direction estimate: 0; Eq. 4 misses a few)

    @classmethod
    def fit(cls, est_cdgt: np.ndarray, feasible: np.ndarray, edges=EDGES) -> "Calibration":
        """From estimated counts and exact feasibility (bools) of many cells; the cells estimated 0
        give :attr:`p0` (at most the first bin's chance). The bins of ``edges`` no cell falls in are
        merged (:meth:`merged`); a ValueError where no cell is estimated above 0."""
        e = np.asarray(est_cdgt, dtype=float).ravel()
        f = np.asarray(feasible, dtype=bool).ravel()
        keep = e > 1e-9
        if not keep.any():
            raise ValueError("no cell is estimated above 0: nothing to calibrate")
        p0 = float(f[~keep].mean()) if (~keep).any() else 0.0
        e, f = e[keep], f[keep]
        edges = np.asarray(edges, dtype=float)
        k = np.clip(np.searchsorted(edges, e, side="right") - 1, 0, len(edges) - 1)
        n = np.bincount(k, minlength=len(edges))
        hits = np.bincount(k, weights=f.astype(float), minlength=len(edges))
        live = np.flatnonzero(n > 0)
        p = _pav(hits[live] / n[live], n[live].astype(float))
        return cls(tuple(float(v) for v in edges), tuple(float(v) for v in np.zeros(len(edges))),
                   tuple(int(v) for v in n))._with(live, p, min(p0, float(p[0])))

    def _with(self, live: np.ndarray, p: np.ndarray, p0: float) -> "Calibration":
        """This table's bins ``live`` alone with chances ``p``: each other bin's range joins the live bin
        below it (those below the first live bin join it)."""
        edges = [self.edges[0]] + [self.edges[int(i)] for i in live[1:]]
        return Calibration(tuple(float(v) for v in edges), tuple(float(v) for v in p),
                           tuple(int(self.n[int(i)]) for i in live), float(p0))

    def merged(self) -> "Calibration":
        """The same table with every bin of no cells (``n`` 0) merged into the bin below it (the lowest
        ones into the first bin with cells), so that no chance is one no case gave; itself if none is
        empty or every one is."""
        live = np.flatnonzero(np.asarray(self.n) > 0)
        if len(live) in (0, len(self.n)):
            return self
        return self._with(live, np.asarray(self.p)[live], self.p0)

    def p_feasible(self, est_cdgt: np.ndarray) -> np.ndarray:
        """The chance (same shape as ``est_cdgt``) that a base with that estimated count is feasible."""
        e = np.asarray(est_cdgt, dtype=float)
        k = np.clip(np.searchsorted(np.asarray(self.edges), e, side="right") - 1, 0, len(self.p) - 1)
        return np.where(e > 1e-9, np.asarray(self.p)[k], self.p0)

    def to_dict(self) -> dict:
        return {"edges": list(self.edges), "p": list(self.p), "n": list(self.n), "p0": self.p0}

    @classmethod
    def from_dict(cls, d: dict, source: str = "<calibration>") -> "Calibration":
        from ..errors import ErsError

        try:
            edges, p, n = (tuple(d[k]) for k in ("edges", "p", "n"))
            p0 = float(d.get("p0", 0.0))
            ok = (len(edges) == len(p) == len(n) >= 1 and all(0.0 <= float(v) <= 1.0 for v in p)
                  and 0.0 <= p0 <= float(p[0]) + 1e-12
                  and all(float(a) < float(b) for a, b in zip(edges, edges[1:]))
                  and all(float(a) <= float(b) + 1e-12 for a, b in zip(p, p[1:])))
        except (KeyError, TypeError, ValueError):
            ok = False
        if not ok:
            raise ErsError(f"{source}: not a calibration table (edges increasing, p in [0, 1] non-decreasing, n)")
        # a table written with bins of no cells (their chance a placeholder): those bins merged
        return cls(tuple(float(v) for v in edges), tuple(float(v) for v in p), tuple(int(v) for v in n), p0).merged()


def calibration_path(arm_name: str) -> Path:
    """Where the shipped calibration of arm ``arm_name`` is (whether or not it exists)."""
    from importlib.resources import files

    return Path(str(files("ease_of_reach") / "data" / "models" / f"{arm_name}-calibration.json"))


@cached("blocking.calibration._load", 16, "a calibration file's JSON per path")
def _load(path: str) -> dict:
    from ..fileio import read_json

    return read_json(path)


def calibration_for(estimator) -> Calibration | None:
    """The shipped calibration of ``estimator``'s arm and kind, or None (no file, or not that kind)."""
    from ..arm.catalog import describe_arm

    arm = ((estimator.provenance_ or {}).get("arm") or {}).get("name") or describe_arm(None).name
    path = calibration_path(arm)
    if not path.is_file():
        return None
    tables = _load(str(path))
    kind = estimator.kind
    d = tables.get(kind, tables.get("directional") if kind == "recheck" else None)  # the re-check's former name
    return Calibration.from_dict(d, str(path)) if isinstance(d, dict) else None
