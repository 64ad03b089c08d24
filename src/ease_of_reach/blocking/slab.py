"""Where no arm base can stand beside a table slab: under it, and where the arm's home meets its edge.

With the arm base below the table top the table is a slab (:attr:`~ease_of_reach.scene.Scene.table_is_slab`),
and the exact map is 0 at two kinds of base geometry alone decides: under the slab's footprint (the
wheelchair stays outside the table: :meth:`~ease_of_reach.scene.Scene.base_under_table`), and within a
few centimetres of its edge, where every IK branch of the arm's home configuration collides with the
slab (the engine then has nowhere to start a path from). The estimate reads the exact empty map between
its cells; across that boundary a bilinear reading mixes the 0 of a cell on the dead side into the
bases beside it, which the engine finds as good as their live neighbour (measured on the JACO's below20
scenes, base 0.20 m below the table top: at 9.8 cm from the edge the engine reached 13–14 directions
where the reading gave 6–7; docs/BLOCKING.md, "Beside a table slab"). So the estimate reads those cells
as their nearest live neighbour (:func:`~ease_of_reach.blocking.estimator.fill_from_nearest`) and is 0
on the dead side of a boundary found with the engine's own home test (:class:`SlabVoid`).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: How far from the slab's footprint a cell that reaches nothing is taken for one where the home meets
#: the slab (m): the home test decides; beyond this distance the cell is left as it is.
NEAR_SLAB = 0.3
#: Halvings of each live-dead cell segment in the search for the boundary (0.1 m cells: 0.2 mm).
BISECTIONS = 9


@dataclass(frozen=True)
class SlabVoid:
    """The bases no arm base can take beside a slab: inside its footprint (``center``, ``size``, ``yaw``;
    world, m, rad), or nearer to it than ``clearance`` (m; 0: only under it)."""

    center: tuple[float, float]
    size: tuple[float, float]
    yaw: float
    clearance: float

    def distance(self, p_xy: np.ndarray) -> np.ndarray:
        """(n,) distance (m) from world positions ``p_xy`` (n, 2) to the footprint rectangle (0 inside)."""
        p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        d = p - np.asarray(self.center, dtype=float)
        u, v = np.abs(c * d[:, 0] + s * d[:, 1]), np.abs(-s * d[:, 0] + c * d[:, 1])
        return np.hypot(np.maximum(u - self.size[0] / 2, 0.0), np.maximum(v - self.size[1] / 2, 0.0))

    def near(self, p_xy: np.ndarray) -> np.ndarray:
        """(n,) bool: within :attr:`clearance` of the footprint (the home meets the slab's edge)."""
        return self.distance(p_xy) < self.clearance


def no_base(scene, void: SlabVoid | None, p_xy: np.ndarray) -> np.ndarray | None:
    """(n,) bool: the world positions ``p_xy`` (n, 2) at which no arm base can stand beside ``scene``'s
    slab: under it, or within ``void``'s clearance (None: under it only); None without a slab (every
    base can stand). What both estimators zero, as the exact map does."""
    if not scene.table_is_slab:
        return None
    out = scene.base_under_table(p_xy)
    return out | void.near(p_xy) if void is not None else out


def slab_void(scene, ok: np.ndarray, x: np.ndarray, y: np.ndarray, options: dict) -> tuple[SlabVoid | None, np.ndarray]:
    """``(void, cells)`` of an empty ``scene`` whose exact map is ``ok`` (17, ny, nx) on the world cells
    ``x`` (nx,), ``y`` (ny,) (m): ``cells`` (ny, nx) the cells under the slab or, within the clearance,
    where the arm's home meets it; ``void`` their :class:`SlabVoid` (None without a slab). The boundary is searched with the
    exact engine's home test (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.home`, ``options``: the
    engine's, as a dict) on each segment from a live cell to a neighbouring dead one, by bisection; the
    clearance is the largest distance from the footprint of a segment's live end after the search (the
    void holds every dead end, to 0.2 mm), short of every live cell (so no cell the engine reaches is
    ever made 0)."""
    X, Y = np.meshgrid(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
    P = np.column_stack([X.ravel(), Y.ravel()])
    if not scene.table_is_slab:
        return None, np.zeros(X.shape, dtype=bool)
    fp = scene.table.footprint
    void = SlabVoid((float(fp.center[0]), float(fp.center[1])), (float(fp.size[0]), float(fp.size[1])),
                    float(fp.yaw), 0.0)
    under = scene.base_under_table(P).reshape(X.shape)
    live = np.asarray(ok).sum(axis=0) > 0
    dist = void.distance(P).reshape(X.shape)
    dead = ~live & ~under & (dist < NEAR_SLAB)
    pairs = []
    ny, nx = X.shape
    for iy, ix in zip(*np.nonzero(dead)):
        for jy, jx in ((iy - 1, ix), (iy + 1, ix), (iy, ix - 1), (iy, ix + 1)):
            if 0 <= jy < ny and 0 <= jx < nx and live[jy, jx] and dist[jy, jx] > dist[iy, ix]:
                pairs.append(((jy, jx), (iy, ix)))
    if not pairs:
        return void, under
    from ..exact.evaluator import CellEvaluator
    from ..exact.records import ExactOptions

    ev = CellEvaluator(scene, ExactOptions(**options))
    z = scene.base_height
    homeless = np.zeros(X.shape, dtype=bool)
    found = 0.0
    try:
        for (jy, jx), (iy, ix) in pairs:
            if not homeless[iy, ix]:
                if ev.home(np.array([X[iy, ix], Y[iy, ix], z])) is not None:
                    continue  # nothing reached there for another reason: left as it is
                homeless[iy, ix] = True
            lo = np.array([X[jy, jx], Y[jy, jx], z])  # its home is free (the cell reaches something)
            hi = np.array([X[iy, ix], Y[iy, ix], z])
            for _ in range(BISECTIONS):
                mid = (lo + hi) / 2
                if ev.home(mid) is None:
                    hi = mid
                else:
                    lo = mid
            found = max(found, float(void.distance(lo[:2])[0]))  # the live end: the void holds the dead one
    finally:
        ev.close()
    if not homeless.any():
        return void, under
    clearance = min(found, float(dist[live].min()) if live.any() else found)
    # a homeless cell beyond the clearance (where the boundary is nearer the slab elsewhere along the edge,
    # or the cap on the live cells binds) keeps its own 0 rather than its live neighbour's values
    return SlabVoid(void.center, void.size, void.yaw, clearance), under | (homeless & (dist < clearance))
