"""The grid of arm base positions and :class:`ErsMap`: ERS values, their coordinates and provenance.

A map's ``x`` and ``y`` are the cell centres in the world frame (metres) and ``ers[iy, ix]``,
``cdgt[iy, ix]`` are indexed by them. It is written as ``map.json`` (see :meth:`ErsMap.save`).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ErsError
from .fileio import atomic_write_text


@dataclass
class ErsMap:
    """An ERS map over a grid of base positions: ``ers[iy, ix]`` at world (``x[ix]``, ``y[iy]``) metres."""

    kind: str  # "exact" | "estimate"
    x: np.ndarray
    y: np.ndarray
    ers: np.ndarray
    cdgt: np.ndarray | None = None
    cdgt_max_empty: int | None = None
    directions: np.ndarray | None = None
    seconds: float = 0.0
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx)."""
        return self.ers.shape

    def argmax_xy(self) -> tuple[float, float]:
        """World (x, y) of the cell with the largest ERS (first in row-major order on ties)."""
        iy, ix = np.unravel_index(int(np.argmax(self.ers)), self.ers.shape)
        return float(self.x[ix]), float(self.y[iy])

    def to_dict(self) -> dict[str, Any]:
        """The ``map.json`` content."""
        out: dict[str, Any] = {
            "kind": self.kind,
            "x": [round(float(v), 9) for v in self.x],
            "y": [round(float(v), 9) for v in self.y],
            "ers": [[float(v) for v in row] for row in self.ers],
        }
        if self.cdgt is not None:
            out["cdgt"] = [[int(v) for v in row] for row in self.cdgt]
        else:
            out["cdgt"] = None  # an estimate counts no grasps
        if self.cdgt_max_empty is not None:
            out["cdgt_max_empty"] = int(self.cdgt_max_empty)
        if self.directions is not None:
            out["directions"] = [[round(float(v), 12) for v in d] for d in self.directions]
        out["seconds"] = float(self.seconds)
        out.update(self.meta)
        return out

    def save(self, path: str | os.PathLike) -> None:
        """Write ``map.json`` atomically."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike) -> "ErsMap":
        """Read a ``map.json``; a file that is not one gets an :class:`ErsError` naming the field."""
        path = Path(path)
        try:
            d = json.loads(path.read_text())
        except FileNotFoundError:
            raise ErsError(f"{path}: cannot read file: No such file") from None
        except (OSError, ValueError) as e:
            raise ErsError(f"{path}: not a JSON map: {str(e).splitlines()[0]}") from None
        if not isinstance(d, dict):
            raise ErsError(f"{path}: <top level>: must be a mapping")
        for key in ("kind", "x", "y", "ers"):
            if key not in d:
                raise ErsError(f"{path}: {key}: field required")
        try:
            x = np.asarray(d.pop("x"), dtype=float)
            y = np.asarray(d.pop("y"), dtype=float)
            ers = np.asarray(d.pop("ers"), dtype=float)
            cdgt = d.pop("cdgt", None)
            cdgt = np.asarray(cdgt, dtype=int) if cdgt is not None else None
            directions = np.asarray(d.pop("directions"), dtype=float) if "directions" in d else None
        except (TypeError, ValueError) as e:
            raise ErsError(f"{path}: map arrays: {e}") from None
        if ers.shape != (len(y), len(x)):
            raise ErsError(f"{path}: ers: shape {ers.shape} does not match (len(y), len(x)) = {(len(y), len(x))}")
        kind = d.pop("kind")
        cmax = d.pop("cdgt_max_empty", None)
        seconds = float(d.pop("seconds", 0.0))
        return cls(kind, x, y, ers, cdgt, cmax, directions, seconds, d)


def ers_from_cdgt(cdgt: np.ndarray, cdgt_max_empty: int) -> np.ndarray:
    """Eq. 2: ERS = CDGT / max CDGT of the empty scene (0 where the empty maximum is 0)."""
    if cdgt_max_empty <= 0:
        return np.zeros_like(cdgt, dtype=float)
    return np.asarray(cdgt, dtype=float) / float(cdgt_max_empty)


def cells_within(x: np.ndarray, y: np.ndarray, centre: tuple[float, float], radius: float) -> list[tuple[int, int]]:
    """(ix, iy) of the cells whose centres lie within ``radius`` m of ``centre``, row-major."""
    out = []
    for iy, yy in enumerate(y):
        for ix, xx in enumerate(x):
            if math.hypot(xx - centre[0], yy - centre[1]) <= radius:
                out.append((ix, iy))
    return out
