"""Wheelchair placement: the pose (x, y, yaw) whose arm base has the best ERS, among poses it can take.

The wheelchair is a footprint rectangle in its own frame (x forward, y left, origin at its centre) with
the arm base at ``scene.wheelchair.arm_offset``; a pose puts that frame at world (x, y) turned by yaw,
so the arm base is at ``world_T_chair · arm_offset``. The arm's ERS does not depend on the yaw (joint 1
turns freely); whether the pose is *possible* does: the footprint, grown by ``clearance``, must not
overlap the table's footprint or any obstacle.

Search: arm-base positions on a fine square grid (``xy_step``) around the cup, laid through the map's
cell centres (:func:`lattice_shift`), each with ``yaws`` yaw angles; the score of a base position is
its **robust ERS**, the ERS_est expected under a Gaussian localisation error of
``localisation_sigma`` m (a 3 x 3 Gauss–Hermite rule per axis). This prefers the
interior of the feasible region, where the paper found no Type 2/3 errors, over its boundary. The best
pose is reported with ``runners_up`` more, each at least ``min_separation`` m from the ones before.

A scene of several targets (``target:`` a list, :mod:`ease_of_reach.targets`): each target's ERS_est
is that of its own scene (:meth:`~ease_of_reach.scene.Scene.for_target`, the other targets obstacles);
the score is their weighted mean (``objective="weighted"``, the default) or their minimum
(``objective="min"``: the base from which the hardest target is easiest), the robust score the same
combination of each target's robust ERS, and the candidate bases those within ``search_radius`` of
some target. Each reported pose gives every target's ERS_est (``Pose.per_target``).

A scene with ``wheelchair.start`` (and, usually, ``room.map``): a pose counts only when the wheelchair
can drive to it from the start (:mod:`ease_of_reach.room`: the drive search, once per placement, then
one exact join per chosen pose). By default the ranking is the one above, ties (equal robust scores)
broken by the drive's cost; with ``distance_weight`` w (ERS per metre) a base's rank is its robust
score less w times its drive cost (m, turns included at :data:`ease_of_reach.room.TURN_COST`). At the
chosen base the heading is the reachable one with the cheapest drive. :attr:`Placement.path` is the
path to the best pose; when no reachable pose scores, :attr:`Placement.best_without_drive` is the best
pose the search would have chosen without the drive.

Lengths are metres, angles radians.
"""

from __future__ import annotations

import contextlib
import functools
from dataclasses import asdict, dataclass, field
from typing import Callable

import numpy as np

from .errors import ErsError
from .memo import cached


@dataclass(frozen=True)
class PlacementOptions:
    """Search settings."""

    xy_step: float = 0.02  # m, spacing of candidate arm-base positions
    search_radius: float = 1.0  # m, candidates within this distance of the cup
    yaws: int = 24  # yaw angles tried per position (360°/yaws apart)
    localisation_sigma: float = 0.03  # m, std of the wheelchair's position error (robust score)
    clearance: float = 0.03  # m, the footprint is grown by this much before the overlap test
    runners_up: int = 3
    min_separation: float = 0.15  # m, between the arm bases of reported poses
    #: a base at one of the estimate's cell centres (:func:`at_cells`) is ranked as if its robust score
    #: were this fraction higher (no unit): the estimate is measured at its cells, between them it
    #: interpolates, and the exact count between two cells of 12 directions can be 11 (the default
    #: scene). Chosen on the validation families (docs/RESULTS.md, "Which scenes were used to choose
    #: what"), 0.03 of 0.01 / 0.03 / 0.05: 0.01 leaves the JACO's below10 val03 at 0.75, 0.03 and 0.05
    #: take it to 1.00 and move nothing else on those families, 0.05 takes the Panda's Table 1 scene1
    #: from 1.00 to 0.91; it gives away at most 3 % of the robust score
    cell_preference: float = 0.03
    #: with a start pose: ERS per metre of drive cost traded in the ranking (None: the best ERS among
    #: reachable poses, the cheapest drive among equals)
    distance_weight: float | None = None

    def yaw_grid(self) -> np.ndarray:
        """The ``yaws`` headings tried (rad), from -π, 2π/yaws apart."""
        return -np.pi + 2 * np.pi * np.arange(self.yaws) / self.yaws

    def to_dict(self) -> dict:
        """Plain dict (``place.json``'s ``options``; ``distance_weight`` only when set)."""
        d = asdict(self)
        if d["distance_weight"] is None:
            d.pop("distance_weight")
        return d


@dataclass(frozen=True)
class Pose:
    """A wheelchair pose and its arm base (world frame)."""

    x: float
    y: float
    yaw: float
    base_xy: tuple[float, float]
    ers: float  # ERS_est at the arm base
    robust_ers: float  # expected ERS_est under the localisation error
    #: the calibrated chance that the arm base is feasible (:mod:`~ease_of_reach.blocking.calibration`;
    #: None without a calibration for the estimator; several targets: the objective's combination of theirs)
    p_feasible: float | None = None
    #: several targets: ``{"objective", "ers_weighted", "ers_min", "targets": [{"index", "weight", "ers",
    #: "robust_ers", "p_feasible"}, ...]}`` at this base (``ers``/``robust_ers`` above are the objective's); None for one
    per_target: dict | None = field(default=None, compare=False)

    def to_dict(self) -> dict:
        """Plain dict (a scene of several targets: with ``per_target``'s entries)."""
        d = asdict(self)
        d["base_xy"] = list(self.base_xy)
        extra = d.pop("per_target")
        if extra is not None:
            d.update(extra)
        return d


@dataclass
class Placement:
    """The chosen pose, the runners-up, and the search's maps (for plots)."""

    best: Pose | None
    runners_up: list[Pose]
    base_x: np.ndarray
    base_y: np.ndarray
    #: (ny, nx) robust ERS of each candidate base; at the bases the search did not pick, an upper bound of it
    #: where the estimate's fine map is computed where it is read (a new target's, :func:`exact_picks`) or
    #: the home test between the cells was run at the picks' reading points alone (:func:`home_bounds_of`)
    robust: np.ndarray
    seconds: float
    _free_yaws: Callable[[np.ndarray], np.ndarray] = field(repr=False)  # flat base indices -> (n, yaws) free
    #: the drive search (:class:`ease_of_reach.room.DriveSpace`) of a scene with a start pose, else None
    drive: object | None = field(default=None, repr=False)
    path: np.ndarray | None = None  # (n, 3) world x, y, yaw from the start to ``best`` (m, rad)
    path_length: float | None = None  # m driven along ``path``
    path_turn: float | None = None  # rad turned along ``path``
    #: with a drive search: the pose the search chooses when it ignores the drive (the best reachable or
    #: not; :attr:`best` when that one is reachable)
    best_without_drive: Pose | None = None

    def set_path(self) -> None:
        """Compute :attr:`path` (and its length and turn) to :attr:`best` (a scene with a drive search)."""
        if self.drive is None or self.best is None:
            self.path = self.path_length = self.path_turn = None
            return
        self.path, self.path_length, self.path_turn = self.drive.path(self.best.x, self.best.y, self.best.yaw)

    @functools.cached_property
    def feasible(self) -> np.ndarray:
        """(ny, nx) whether some yaw is possible at each candidate base with a positive robust score
        (computed on first use: the search itself tests only the bases it needs)."""
        flat = self.robust.ravel()
        cand = np.nonzero(flat > 0)[0]
        out = np.zeros(flat.shape, dtype=bool)
        if len(cand):
            out[cand] = self._free_yaws(cand).any(axis=1)
        return out.reshape(self.robust.shape)


def rect_corners(cx, cy, yaw, hx, hy) -> np.ndarray:
    """Corners (n, 4, 2) of rectangles centred at (cx, cy) (n,) m, turned by yaw (n,) rad, of half sizes
    (hx, hy) m (numbers, or (n,) each); counter-clockwise from the (+hx, +hy) corner."""
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)  # (n, 2, 2)
    if np.ndim(hx) == 0 and np.ndim(hy) == 0:
        loc = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        return np.einsum("nij,kj->nki", R, loc) + np.stack([cx, cy], -1)[:, None, :]
    hx, hy = np.broadcast_arrays(np.asarray(hx, float), np.asarray(hy, float))
    loc = np.stack([np.stack([hx, hy], -1), np.stack([-hx, hy], -1), np.stack([-hx, -hy], -1),
                    np.stack([hx, -hy], -1)], -2)  # (n, 4, 2)
    return np.einsum("nij,nkj->nki", R, loc) + np.stack([cx, cy], -1)[:, None, :]


def _rects_overlap(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """SAT test of rectangles with corners A (n, 4, 2) against one rectangle B (4, 2): (n,) bool.

    Strict: rectangles that only touch do not overlap. The projections are laid out corner-major
    ((4, n) arrays) so that every reduction runs over the short axis in contiguous rows (an ``(n, 4)``
    ``max(axis=1)`` cost ten times more); the arithmetic per element is unchanged.
    """
    n = A.shape[0]
    X, Y = np.ascontiguousarray(A[:, :, 0].T), np.ascontiguousarray(A[:, :, 1].T)  # (4, n)
    hit = np.ones(n, dtype=bool)
    axes = [(X[1] - X[0], Y[1] - Y[0]), (X[3] - X[0], Y[3] - Y[0]),
            (np.full(n, B[1, 0] - B[0, 0]), np.full(n, B[1, 1] - B[0, 1])),
            (np.full(n, B[3, 0] - B[0, 0]), np.full(n, B[3, 1] - B[0, 1]))]
    for ux, uy in axes:
        pa = X * ux + Y * uy
        pb = B[:, 0, None] * ux + B[:, 1, None] * uy
        hit &= (pa.max(0) > pb.min(0)) & (pb.max(0) > pa.min(0))
    return hit


def _rect_circle_overlap(A: np.ndarray, yaw: np.ndarray, centre: np.ndarray, r: float) -> np.ndarray:
    """Rectangles (corners A, yaws) against a circle: (n,) bool."""
    ctr = A.mean(axis=1)
    c, s = np.cos(yaw), np.sin(yaw)
    d = centre[None, :] - ctr
    lx = c * d[:, 0] + s * d[:, 1]
    ly = -s * d[:, 0] + c * d[:, 1]
    hx = np.linalg.norm(A[:, 0] - A[:, 1], axis=1) / 2
    hy = np.linalg.norm(A[:, 0] - A[:, 3], axis=1) / 2
    qx = np.clip(lx, -hx, hx)
    qy = np.clip(ly, -hy, hy)
    return (lx - qx) ** 2 + (ly - qy) ** 2 < r * r


def footprint_corners(scene, x, y, yaw, grow=0.0) -> np.ndarray:
    """Corners (n, 4, 2) of the wheelchair footprint at poses (x, y, yaw), grown by ``grow`` m (a number,
    or one per pose)."""
    L, W = scene.wheelchair.size
    if np.ndim(grow) == 0:
        x, y, yaw = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float))
        return rect_corners(x.ravel(), y.ravel(), yaw.ravel(), L / 2 + grow, W / 2 + grow)
    x, y, yaw, g = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float), np.asarray(yaw, float),
                                       np.asarray(grow, float))
    return rect_corners(x.ravel(), y.ravel(), yaw.ravel(), L / 2 + g.ravel(), W / 2 + g.ravel())


def pose_is_free(scene, x, y, yaw, grow=0.0) -> np.ndarray:
    """Whether the footprint at poses (x, y, yaw), grown by ``grow`` m (a number, or one per pose),
    overlaps neither the table footprint nor an obstacle."""
    A = footprint_corners(scene, x, y, yaw, grow)
    yaw_flat = np.broadcast_to(np.asarray(yaw, float), np.broadcast(np.asarray(x), np.asarray(yaw)).shape).ravel()
    free = np.ones(A.shape[0], dtype=bool)
    fp = scene.table.footprint
    if fp is not None:
        B = rect_corners(np.array([fp.center[0]]), np.array([fp.center[1]]), np.array([fp.yaw]),
                          fp.size[0] / 2, fp.size[1] / 2)[0]
        free &= ~_rects_overlap(A, B)
    for o in scene.primitive_obstacles:  # a mesh's or a cloud's boxes
        if o.shape == "box":
            B = rect_corners(np.array([o.position[0]]), np.array([o.position[1]]), np.array([o.yaw]),
                              o.size[0] / 2, o.size[1] / 2)[0]
            free &= ~_rects_overlap(A, B)
        else:
            free &= ~_rect_circle_overlap(A, yaw_flat, np.asarray(o.position, float), o.radius)
    return free


def chair_from_base(scene, base_xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Wheelchair centres (n, 2) that put the arm base at ``base_xy`` with heading ``yaw``."""
    ox, oy = scene.wheelchair.arm_offset
    c, s = np.cos(yaw), np.sin(yaw)
    return np.stack([base_xy[..., 0] - (c * ox - s * oy), base_xy[..., 1] - (s * ox + c * oy)], -1)


def free_yaws(scene, base_xy: np.ndarray, options: "PlacementOptions") -> np.ndarray:
    """(n, options.yaws) whether the wheelchair's footprint, grown by ``options.clearance``, is free
    with its arm base at ``base_xy`` (n, 2), m, for each heading of :meth:`PlacementOptions.yaw_grid`."""
    base_xy = np.asarray(base_xy, dtype=float).reshape(-1, 2)
    yaws = options.yaw_grid()
    P = np.repeat(base_xy, options.yaws, axis=0)
    Y = np.tile(yaws, len(base_xy))
    chair = chair_from_base(scene, P, Y)
    return pose_is_free(scene, chair[:, 0], chair[:, 1], Y, options.clearance).reshape(len(base_xy), options.yaws)


def robust_ers(scene, base_xy: np.ndarray, sigma: float, model=None, empty=None) -> np.ndarray:
    """E[ERS_est(p + e)], e ~ N(0, σ² I), by a 3 x 3 Gauss–Hermite rule (exact for quadratics)."""
    from .estimate import ers_estimate_at

    p = np.asarray(base_xy, dtype=float).reshape(-1, 2)
    if sigma <= 0:
        return ers_estimate_at(scene, p, model, empty)
    nodes = np.array([-np.sqrt(3.0), 0.0, np.sqrt(3.0)]) * sigma
    w = np.array([1 / 6, 2 / 3, 1 / 6])
    out = np.zeros(p.shape[0])
    for dx, wx in zip(nodes, w):
        for dy, wy in zip(nodes, w):
            out += wx * wy * ers_estimate_at(scene, p + [dx, dy], model, empty)
    return out


def map_cells(scene, c: np.ndarray, estimator=None) -> tuple[np.ndarray, np.ndarray]:
    """The cell centres (dx (nx,), dy (ny,), m, relative to the cup ``c``) of the estimate's map: the
    ``estimator``'s own (:attr:`~ease_of_reach.blocking.estimator.Estimator.cell_centres`), else the
    scene's grid (:meth:`~ease_of_reach.scene.Scene.grid_xy`)."""
    cells = None if estimator is None else estimator.cell_centres
    if cells is not None and len(cells[0]) >= 2 and len(cells[1]) >= 2:
        return np.asarray(cells[0], dtype=float), np.asarray(cells[1], dtype=float)
    gx, gy = scene.grid_xy()
    return np.asarray(gx, dtype=float) - c[0], np.asarray(gy, dtype=float) - c[1]


def lattice_shift(scene, c: np.ndarray, step: float, estimator=None) -> tuple[float, float]:
    """(sx, sy), m, each in [-step/2, step/2]: the offset from the cup ``c`` at which the search's
    lattice of candidate bases (``step`` apart) passes through the cell centres of the estimate's map:
    the ``estimator``'s own cells (its empty map's ``dx``, ``dy`` about the cup), else the scene's grid
    (:meth:`~ease_of_reach.scene.Scene.grid_xy`); when ``step`` divides the cell spacing, through every
    one of them. The map knows the ERS at its cells; between them an estimate interpolates, and a
    direction's reach has its boundary somewhere in between. A lattice laid from the cup itself, with
    the default 10 cm cells centred on the cup and a 2 cm step, passes 1 cm from every cell centre
    (they sit at odd multiples of 5 cm), so the search could never return a cell: measured on the 36
    scenes of the three validation families, laying it through the cells raised the lowest placement
    quality from the estimate from 0.82 to 0.86 and the scenes at 0.95 or more from 29 to 32 (none went
    down; docs/RESULTS.md, "How good a placement can be"). Several targets: the first one's cells."""
    dx, dy = map_cells(scene, c, estimator)
    ox, oy = float(dx[0]), float(dy[0])  # cup-relative
    sx = ox - np.round(ox / step) * step
    sy = oy - np.round(oy / step) * step
    return float(np.round(sx, 12)), float(np.round(sy, 12))  # 0.01, not 0.010000000000000009


def at_cells(scene, c: np.ndarray, base: np.ndarray, estimator=None, tol: float = 1e-6) -> np.ndarray:
    """(n,) which candidate bases ``base`` (n, 2), m, stand at a cell centre of the estimate's map (the
    cells of :func:`map_cells`), within ``tol`` m."""
    dx, dy = map_cells(scene, c, estimator)
    out = np.ones(len(base), dtype=bool)
    for k, g in ((0, dx), (1, dy)):
        f = (base[:, k] - c[k] - g[0]) / (g[1] - g[0])
        i = np.rint(f)
        out &= (np.abs(f - i) * abs(g[1] - g[0]) <= tol) & (i >= 0) & (i <= len(g) - 1)
    return out


def place(scene, options: PlacementOptions = PlacementOptions(), model=None, empty=None,
          objective: str = "weighted") -> Placement:
    """Search wheelchair poses; ``best`` is None when no possible pose has ERS_est > 0 (infeasible).

    ``objective`` (a scene of several targets only): ``"weighted"`` maximises the weighted mean of the
    targets' robust ERS_est, ``"min"`` their minimum (see the module's docstring)."""
    import time

    from .estimate import ers_estimate_at, estimator

    t0 = time.perf_counter()
    if options.xy_step <= 0 or options.yaws < 1:
        raise ErsError("placement: xy_step must be > 0 and yaws >= 1")
    if not (np.isfinite(options.cell_preference) and options.cell_preference >= 0):
        raise ErsError(f"placement: cell_preference must be a number >= 0 (got {options.cell_preference})")
    if objective not in ("weighted", "min"):
        raise ErsError(f"placement: objective must be 'weighted' or 'min' (got {objective!r})")
    est = estimator(model, empty, scene)
    if len(scene.targets) > 1:
        return _place_targets(scene, options, est, objective, t0)
    prepared = est.prepare(scene)  # the obstacles' features, once for the whole search
    from .blocking.calibration import MIN_FEASIBLE, calibration_for

    cal = calibration_for(est)
    c = np.asarray(scene.target.position, dtype=float)
    n = int(np.ceil(options.search_radius / options.xy_step))
    off = np.arange(-n, n + 1) * options.xy_step
    sx, sy = lattice_shift(scene, c, options.xy_step, est)
    bx, by = c[0] + sx + off, c[1] + sy + off
    BX, BY = np.meshgrid(bx, by)
    base = np.stack([BX.ravel(), BY.ravel()], -1)
    inside = np.hypot(base[:, 0] - c[0], base[:, 1] - c[1]) <= options.search_radius
    ers = np.zeros(len(base))
    robust = np.zeros(len(base))
    p_ok = np.ones(len(base))

    rescore = _Rescore(prepared, base, inside, options.localisation_sigma)

    def score() -> None:  # with a fine map computed where it is read: its bounds where it is not yet
        idx = rescore.bases()
        if len(idx):
            with fine_bounds([prepared]), home_bounds_of([prepared]):
                ers[idx] = ers_estimate_at(prepared, base[idx])
                robust[idx] = robust_ers(prepared, base[idx], options.localisation_sigma)
        rescore.scored()
        if cal is not None:
            p_ok[:] = cal.p_feasible(ers * est.cdgt_max_empty)  # the chance each base is feasible

    score()
    yaws = options.yaw_grid()
    drive = _drive(scene, options)

    free_at = rows_kept(lambda idx: free_yaws(scene, base[idx], options))  # each base's tested once

    # Best rank first (_ranked); the footprint is tested in growing batches along
    # that order, only until the best pose and its runners-up are found.

    def search(drive_) -> list[Pose]:
        order = _ranked(scene, c, base, inside, robust, est, options, drive_)
        # A base the calibration is sure of (>= MIN_FEASIBLE) first; only if none is free, any base.
        sure = order[p_ok[order] >= MIN_FEASIBLE] if cal is not None else order
        fa = free_at if drive_ is None else _reachable_free_at(scene, base, options, free_at, drive_)
        picks = _search(scene, options, base, ers, robust, p_ok if cal is not None else None, sure, yaws, fa,
                        drive=drive_)
        if not picks and len(sure) < len(order):
            picks = _search(scene, options, base, ers, robust, p_ok, order, yaws, fa, drive=drive_)
        return picks

    picks = exact_picks([prepared], options, score, lambda: search(drive))
    return _finish(picks, bx, by, robust.reshape(BX.shape), t0, free_at, drive,
                   (lambda: search(None)) if drive is not None else None)


class _Rescore:
    """Which bases :func:`place`'s ``score`` must score again: at first every base inside the search, then,
    while its fine map is computed where it is read, only those whose readings (the base and the nodes of
    its robust score, :func:`reading_points`) read a fine cell whose values changed since the last score, or
    that was computed since (:meth:`~ease_of_reach.estimate.LazyFineMap.cells_per_point`: the cells a
    reading reads with a weight): every estimate at a base is a function of those cells (their values, and
    whether the engine computed them: a computed pair no cell of the map reaches is checked at the fine
    cell's own grasps) and of the scene alone, so the others' scores are what they were; and those whose
    reading points had their home tested since (:func:`exact_picks`, where :func:`home_bounds_of` holds it
    back). A placement's round changes a few dozen fine cells; a score of the search's ~7,850 bases took
    about 20 ms, a hundred times in a new target's first placement."""

    def __init__(self, prepared, base: np.ndarray, inside: np.ndarray, sigma: float):
        self.prepared, self.base, self.inside, self.sigma = prepared, base, np.nonzero(inside)[0], sigma
        self.reads = None  # (n inside, k): the fine cells each base's readings read
        self.last = None  # the fine map's values at the last score
        self.homes_seen = 0  # how many of the prepared scene's home tests the last score saw
        self.point_base = None  # {reading point's bytes: index into inside}

    def bases(self) -> np.ndarray:
        lazy = lazy_fine(self.prepared)
        if lazy is None or self.last is None or self.reads is None or lazy.values.shape != self.last[0].shape:
            return self.inside
        values, known = self.last
        # a cell computed whose value its screen had already is a change too: a computed pair no cell of
        # the map reaches is checked at that fine cell's own grasps (DirectionalModel.fine_only_blocked)
        changed = ((lazy.values != values).any(axis=0) | (lazy.known != known)).ravel()
        out = changed[self.reads].any(axis=1)
        tested = home_tests(self.prepared)
        if len(tested) > self.homes_seen:  # the home tested at some reading points since (exact_picks)
            if self.point_base is None:
                at = reading_points(self.base[self.inside], self.sigma)
                per = max(1, len(at) // max(1, len(self.inside)))
                self.point_base = {row.tobytes(): i // per for i, row in enumerate(np.ascontiguousarray(at))}
            for key in tested[self.homes_seen:]:
                i = self.point_base.get(key)
                if i is not None:
                    out[i] = True
        return self.inside[out]

    def scored(self) -> None:
        self.homes_seen = len(home_tests(self.prepared))
        lazy = lazy_fine(self.prepared)
        if lazy is None:
            self.last = None
            return
        if self.reads is None:
            at = reading_points(self.base[self.inside], self.sigma) - np.asarray(self.prepared.cup_xy, dtype=float)
            self.reads = lazy.cells_per_point(at).reshape(len(self.inside), -1)
        self.last = (lazy.values.copy(), lazy.known.copy())


def rows_kept(fn: Callable[[np.ndarray], np.ndarray]) -> Callable[[np.ndarray], np.ndarray]:
    """``fn`` (flat base indices (n,) -> one row (n, k) per base, each a function of its base alone: the
    footprint tests of :func:`free_yaws`) with each base's row kept: the search runs again every round
    of :func:`exact_picks` over the same bases, and tests each only once."""
    kept: dict[int, np.ndarray] = {}

    def rows(idx: np.ndarray) -> np.ndarray:
        idx = np.asarray(idx, dtype=int).reshape(-1)
        if not len(idx):
            return fn(idx)
        new = np.array(sorted({int(i) for i in idx} - kept.keys()), dtype=int)
        if len(new):
            for i, row in zip(new.tolist(), fn(new)):
                kept[i] = row
        return np.array([kept[int(i)] for i in idx]).reshape(len(idx), -1)
    return rows


def _drive(scene, options: PlacementOptions):
    """The drive search of a scene with a start pose (:func:`ease_of_reach.room.drive_space`), else None."""
    if options.distance_weight is not None and not (np.isfinite(options.distance_weight) and options.distance_weight >= 0):
        raise ErsError(f"placement: distance_weight must be a number >= 0 (got {options.distance_weight})")
    if scene.wheelchair.start is None:
        return None
    from .room import drive_space

    return drive_space(scene, options.clearance, options.search_radius, pose_is_free)


def _reachable_free_at(scene, base: np.ndarray, options: PlacementOptions, free_at, drive):
    """``free_at`` (flat base indices -> (n, yaws) free) narrowed to the poses the drive search may reach
    (a reachable lattice pose of their heading nearby, :meth:`~ease_of_reach.room.DriveSpace.approx_cost`)."""
    yaws = options.yaw_grid()

    def fa(idx: np.ndarray) -> np.ndarray:
        P = np.repeat(base[idx], len(yaws), axis=0)
        Y = np.tile(yaws, len(idx))
        ch = chair_from_base(scene, P, Y)
        free = np.isfinite(drive.approx_cost(ch[:, 0], ch[:, 1], Y))
        sel = np.nonzero(free)[0]
        if len(sel):  # the footprint against the table, the obstacles and the room's cells
            free[sel] = drive.pose_free_world(ch[sel, 0], ch[sel, 1], Y[sel])
        return free.reshape(len(idx), len(yaws))
    return fa


def _finish(picks: list[Pose], bx, by, robust, t0: float, free_at, drive, without_drive) -> Placement:
    """The :class:`Placement` of ``picks`` (with the path to the best, or, when a drive search found no
    reachable pose, the best pose ``without_drive()`` would give)."""
    import time

    out = Placement(picks[0] if picks else None, picks[1:], bx, by, robust, 0.0, free_at, drive)
    if drive is not None:
        others = without_drive()
        out.best_without_drive = others[0] if others else None
    out.set_path()
    out.seconds = time.perf_counter() - t0
    return out


def _place_targets(scene, options: PlacementOptions, est, objective: str, t0: float) -> Placement:
    """:func:`place` of a scene of several targets (estimator ``est``): each target's ERS_est and robust
    ERS on its own scene, combined by ``objective``; candidates within ``search_radius`` of some target."""
    from .blocking.calibration import MIN_FEASIBLE, calibration_for
    from .estimate import ers_estimate_at, estimator
    from .targets import combine_values

    targets = scene.targets
    scenes = [scene.for_target(i) for i in range(len(targets))]
    ests = [estimator(est, scene=sc) for sc in scenes]  # each target on its own empty map
    weights = scene.weights
    cal = calibration_for(est)
    c = np.asarray(scene.target.position, dtype=float)
    n = int(np.ceil(options.search_radius / options.xy_step))
    rel = np.round((np.array([t.position for t in targets], dtype=float) - c) / options.xy_step).astype(int)
    sx, sy = lattice_shift(scene, c, options.xy_step, ests[0])
    bx = c[0] + sx + np.arange(rel[:, 0].min() - n, rel[:, 0].max() + n + 1) * options.xy_step
    by = c[1] + sy + np.arange(rel[:, 1].min() - n, rel[:, 1].max() + n + 1) * options.xy_step
    BX, BY = np.meshgrid(bx, by)
    base = np.stack([BX.ravel(), BY.ravel()], -1)
    inside = np.zeros(len(base), dtype=bool)
    for t in targets:
        inside |= np.hypot(base[:, 0] - t.position[0], base[:, 1] - t.position[1]) <= options.search_radius
    ers_t = np.zeros((len(targets), len(base)))
    robust_t = np.zeros((len(targets), len(base)))
    prepareds = [ests[i].prepare(scenes[i]) for i in range(len(targets))]
    ers, robust = np.zeros(len(base)), np.zeros(len(base))
    p_t = None if cal is None else np.zeros((len(targets), len(base)))
    p_ok = None if cal is None else np.zeros(len(base))

    def score() -> None:  # with fine maps computed where they are read: their bounds where they are not yet
        with fine_bounds(prepareds):
            for i, prepared in enumerate(prepareds):
                ers_t[i, inside] = ers_estimate_at(prepared, base[inside])
                robust_t[i, inside] = robust_ers(prepared, base[inside], options.localisation_sigma)
        ers[:] = combine_values(ers_t, weights, objective)
        robust[:] = combine_values(robust_t, weights, objective)
        if cal is not None:
            p_t[:] = np.stack([cal.p_feasible(e * ests[i].cdgt_max_empty) for i, e in enumerate(ers_t)])
            p_ok[:] = combine_values(p_t, weights, objective)

    score()
    yaws = options.yaw_grid()
    drive = _drive(scene, options)

    free_at = rows_kept(lambda idx: free_yaws(scene, base[idx], options))  # each base's tested once

    def info(i: int) -> dict:
        return {"objective": objective, "ers_weighted": float(combine_values(ers_t[:, i], weights)),
                "ers_min": float(ers_t[:, i].min()),
                "targets": [{"index": k, "weight": float(t.weight), "ers": float(ers_t[k, i]),
                             "robust_ers": float(robust_t[k, i]),
                             "p_feasible": None if p_t is None else float(p_t[k, i])} for k, t in enumerate(targets)]}

    def search(drive_) -> list[Pose]:
        order = _ranked(scene, c, base, inside, robust, ests[0], options, drive_)
        sure = order[p_ok[order] >= MIN_FEASIBLE] if p_ok is not None else order
        fa = free_at if drive_ is None else _reachable_free_at(scene, base, options, free_at, drive_)
        picks = _search(scene, options, base, ers, robust, p_ok, sure, yaws, fa, info, drive=drive_)
        if not picks and len(sure) < len(order):
            picks = _search(scene, options, base, ers, robust, p_ok, order, yaws, fa, info, drive=drive_)
        return picks

    picks = exact_picks(prepareds, options, score, lambda: search(drive))
    return _finish(picks, bx, by, robust.reshape(BX.shape), t0, free_at, drive,
                   (lambda: search(None)) if drive is not None else None)


def lazy_fine(prepared):
    """The fine map computed where it is read (:class:`~ease_of_reach.estimate.LazyFineMap`) of the
    estimator that prepared ``prepared``, None if it has none or it is computed everywhere already."""
    lazy = getattr(getattr(prepared.estimator, "empty", None), "lazy", None)
    return None if lazy is None or lazy.complete else lazy


def fine_bounds(prepareds) -> contextlib.ExitStack:
    """Within: the fine maps the prepared scenes ``prepareds`` are read with compute nothing, and a
    reading at their uncomputed cells is an upper bound (:meth:`~ease_of_reach.estimate.LazyFineMap.bounds`)."""
    stack = contextlib.ExitStack()
    for p in prepareds:
        lazy = lazy_fine(p)
        if lazy is not None:
            stack.enter_context(lazy.bounds())
    return stack


def home_bounds_of(prepareds) -> contextlib.ExitStack:
    """Within: where the prepared scenes ``prepareds`` have a fine map computed where it is read and their
    arm's home IK is dear (:func:`dear_home`), the home test between the cells runs at no new base and
    counts an untested one free (:class:`~ease_of_reach.blocking.directional.home_bounds`): an upper
    bound, as :func:`fine_bounds`'s, tested at the picks' reading points by :func:`exact_picks`."""
    from .blocking.directional import home_bounds

    stack = contextlib.ExitStack()
    if any(_home_bounded(p) for p in prepareds):
        stack.enter_context(home_bounds())
    return stack


def _home_bounded(prepared) -> bool:
    """Whether a placement reads ``prepared``'s home test between the cells as a bound (untested homes free)
    and tests it at its picks' reading points alone (:func:`exact_picks`): where its fine map is computed
    everywhere (the home test is then all a placement's score computes at bases between the cells: 5,400
    homes a move of the viewer's obstacle, 0.35 s), or its arm's home IK is dear (:func:`dear_home`).
    Otherwise (a fine map computed where it is read, an analytical arm) every point read is tested: the
    fine map's rounds test most of them anyway."""
    return lazy_fine(prepared) is None or dear_home(prepared.scene.arm.name)


@cached("placement.dear_home", 16, "whether an arm's home IK is dear (searched or numerical), per arm name")
def dear_home(arm_name) -> bool:
    """Whether the arm's home IK at a base is dear: a searched redundant joint (the Panda's joint 7: the home
    test at the ~70,000 points a first placement reads took 44 of its 65 s) or the numerical IK. An
    analytical 6-joint solve (the JACO, the UR5) is not: its placement tests every point it reads (fewer
    rounds than testing the picks' alone)."""
    from .arm.model import get_arm

    arm = get_arm(arm_name)
    return arm.spec.redundancy is not None or arm.ik_choice[0] != "analytical"


def home_tests(prepared) -> list:
    """The reading points (their bytes) at which ``prepared``'s home test between the cells ran, in order."""
    state = (getattr(prepared, "lazy", None) or {}).get("fine-only") or {}
    return state.get("homes tested", [])


#: :func:`exact_picks` screens its picks' cells by stages once a screened cell has cost more than this
#: many rounds of rescoring and search: a staged screen makes about 1.3 screens fewer for each round more
#: (simulated on the default scene and scenes 1-7). Measured: the JACO's screen about 0.7 of a round
#: (not staged), the Panda's about 3 (staged: its bottle's screens 620 -> 349).
STAGE_SCREEN = 1.5


def exact_picks(prepareds, options: PlacementOptions, score: Callable[[], None],
                search: Callable[[], list]) -> list:
    """``search()``'s picks once every fine cell they read is computed: the scores (``score()``, read
    within :func:`fine_bounds`) are upper bounds where the fine maps are not yet computed, so the picks'
    cells are tightened and computed and the search run again until the picks' scores are the engine's.
    A round screens the cells the picks read that are not yet screened
    (:meth:`~ease_of_reach.estimate.LazyFineMap.screen`: a tighter bound at a fifth of the engine's cost
    on the JACO, half on the Panda), by stages of their reading points (:func:`reading_stages`: the
    bases, the nodes beside, the corners; one a round) where a screened cell costs more than
    :data:`STAGE_SCREEN` rounds, else at once; once every cell the picks read is screened, it computes
    them, by the same stages: most bases a loose bound raises fall behind on the screen, and some a
    screen leaves high on a part of their cells computed. The order changes the work, never the
    answer: every estimate is monotone in the fine map, so every other base's bound is then at least
    its score, and the search on the whole fine map makes the same picks (their order, the footprint
    tests and the runners-up's separation included)."""
    import time

    t0 = time.perf_counter()
    picks = search()
    round_s = time.perf_counter() - t0
    lazies = [p for p in prepareds if lazy_fine(p) is not None]
    with contextlib.ExitStack() as held:  # the rounds on the workers left running, one executor for all
        for p in lazies:
            held.enter_context(p.estimator.empty.lazy.workers_held())
        picks = _exact_rounds(lazies, options, score, search, picks, round_s)
    for p in lazies:  # the rounds' cells kept in the cache now (they are saved every few seconds)
        p.estimator.empty.lazy.flush()
    done = [p for p in prepareds if lazy_fine(p) is None]  # a fine map computed everywhere: the homes alone
    if done:
        picks = _home_rounds(done, options, score, search, picks)
    return picks


def _home_rounds(prepareds, options: PlacementOptions, score: Callable[[], None], search: Callable[[], list],
                 picks: list) -> list:
    """:func:`exact_picks`' rounds of the home test alone (``prepareds``' fine maps computed everywhere, their
    scores read the untested homes as free: :func:`home_bounds_of`): the picks' reading points tested, then
    every base scored again and the search run again, until a round tests none (the picks' scores are then
    the tested ones, every other base's at least its own: the same picks as testing every home)."""
    while picks and _picks_homes_tested(prepareds, picks, options.localisation_sigma):
        score()
        picks = search()
    return picks


def _picks_homes_tested(prepareds, picks: list, sigma: float) -> bool:
    """Test the homes at ``picks``' reading points (outside :func:`home_bounds_of`: ``prepareds``' estimates
    read there, within their fine maps' bounds), whether any was left to test."""
    from .estimate import ers_estimate_at

    base = np.array([p.base_xy for p in picks]).reshape(-1, 2)
    before = [len(home_tests(p)) for p in prepareds]
    with fine_bounds(prepareds):
        for p in prepareds:
            ers_estimate_at(p, base)
            robust_ers(p, base, sigma)
    return [len(home_tests(p)) for p in prepareds] != before


def _exact_rounds(lazies, options: PlacementOptions, score: Callable[[], None], search: Callable[[], list],
                  picks: list, round_s: float) -> list:
    """:func:`exact_picks`' rounds from ``search()``'s first ``picks`` (its wall time ``round_s``, s)."""
    import time

    while lazies:
        base = np.array([p.base_xy for p in picks]).reshape(-1, 2)
        at = reading_points(base, options.localisation_sigma)
        todo = [p for p in lazies if (lazy := lazy_fine(p)) is not None and not lazy.covered(at - p.cup_xy)]
        if not todo:
            if not any(dear_home(p.scene.arm.name) for p in lazies):
                break  # the scores tested every home they read (home_bounds_of)
            # the picks' cells are the engine's: their homes tested too (the scores read them untested,
            # as free: an upper bound), then scored again; done when none was left to test
            if not _picks_homes_tested(lazies, picks, options.localisation_sigma):
                break
            score()
            picks = search()
            continue
        stages = reading_stages(base, options.localisation_sigma)
        screened = False
        for p in todo:  # through the estimator's map, which then reads the tighter bound
            lazy = p.estimator.empty.lazy
            cost = lazy.screen_cost
            for stage in stages if cost is not None and cost > STAGE_SCREEN * round_s else [at]:
                if not lazy.screened(stage - p.cup_xy):
                    with lazy.screening():
                        p.estimator.empty.cover(stage - p.cup_xy)
                    screened = True
                    break
        if not screened:
            for stage in stages:
                need = [p for p in todo if not p.estimator.empty.lazy.covered(stage - p.cup_xy)]
                for p in need:
                    p.estimator.empty.cover(stage - p.cup_xy)
                if need:
                    break
        t0 = time.perf_counter()
        score()
        picks = search()
        round_s = time.perf_counter() - t0
    return picks


def reading_stages(base_xy: np.ndarray, sigma: float) -> list[np.ndarray]:
    """:func:`reading_points` of arm bases ``base_xy`` (n, 2), m, in the order :func:`exact_picks` computes
    them, by their weight in the robust score (:func:`robust_ers`, ``sigma`` m): the bases (4/9), the four
    nodes beside each (1/9 each), the four corners (1/36 each); one stage with ``sigma`` 0."""
    base = np.asarray(base_xy, dtype=float).reshape(-1, 2)
    if sigma <= 0:
        return [base]
    s = np.sqrt(3.0) * sigma
    beside = np.array([[s, 0.0], [-s, 0.0], [0.0, s], [0.0, -s]])
    corners = np.array([[s, s], [s, -s], [-s, s], [-s, -s]])
    return [base, *((base[:, None, :] + off[None]).reshape(-1, 2) for off in (beside, corners))]


def reading_points(base_xy: np.ndarray, sigma: float) -> np.ndarray:
    """(n * 10, 2): where the placement reads the estimate for arm bases ``base_xy`` (n, 2), m: each base
    and the nine nodes of its robust score (:func:`robust_ers`, ``sigma`` m)."""
    nodes = np.array([-np.sqrt(3.0), 0.0, np.sqrt(3.0)]) * sigma if sigma > 0 else np.zeros(1)
    off = np.array([[0.0, 0.0]] + [[dx, dy] for dx in nodes for dy in nodes])
    return (np.asarray(base_xy, dtype=float)[:, None, :] + off[None]).reshape(-1, 2)


def _ranked(scene, c: np.ndarray, base: np.ndarray, inside: np.ndarray, robust: np.ndarray, est,
            options: PlacementOptions, drive=None) -> np.ndarray:
    """The candidate bases (inside the search, robust score > 0), best first: by the robust score, a base
    at one of the estimate's cells (:func:`at_cells`) raised by ``options.cell_preference``; ties in grid
    order. With a drive search: ties by the drive's cost (a lower bound, its cheapest heading's), or, with
    ``options.distance_weight``, the rank less the weight times that cost."""
    cand = np.nonzero(inside & (robust > 0))[0]
    rank = robust * np.where(at_cells(scene, c, base, est), 1.0 + options.cell_preference, 1.0)
    if drive is None:
        return cand[np.argsort(-rank[cand], kind="stable")]
    cost = _drive_cost(scene, base[cand], options, drive)
    reach = np.isfinite(cost)  # inf: no heading is reachable by the drive search (cost is a lower bound)
    cand, cost = cand[reach], cost[reach]
    if options.distance_weight is None:
        return cand[np.lexsort((cost, -rank[cand]))]
    key = rank[cand] - options.distance_weight * cost
    return cand[np.lexsort((cost, -key))]


def _drive_cost(scene, base: np.ndarray, options: PlacementOptions, drive) -> np.ndarray:
    """(n,) the lowest drive cost (m, a lower bound) over the headings of arm bases ``base`` (n, 2)."""
    yaws = options.yaw_grid()
    P = np.repeat(base, len(yaws), axis=0)
    Y = np.tile(yaws, len(base))
    ch = chair_from_base(scene, P, Y)
    return drive.approx_cost(ch[:, 0], ch[:, 1], Y).reshape(len(base), len(yaws)).min(axis=1)


def _search(scene, options: PlacementOptions, base, ers, robust, p_ok, order, yaws, free_at,
            info: Callable[[int], dict] | None = None, drive=None) -> list[Pose]:
    """The best pose and its runners-up among the bases ``order`` (best rank first: the robust score, a
    cell centre's raised by ``cell_preference``, so a runner-up's ``robust_ers`` may exceed the best's
    by up to that fraction); ``info(i)``
    the :attr:`Pose.per_target` of base ``i`` (several targets). With a drive search ``drive``: a base
    counts only with a heading the drive reaches exactly (:meth:`~ease_of_reach.room.DriveSpace.join`),
    the cheapest such heading chosen."""
    picks: list[Pose] = []
    start, batch = 0, 256
    while start < len(order) and len(picks) <= options.runners_up:
        idx = order[start:start + batch]
        start, batch = start + batch, 2 * batch
        for i, free in zip(idx, free_at(idx)):
            if not free.any():
                continue
            if ers[i] <= 0:
                continue  # positive only thanks to its neighbours: not a place to stop
            if any(np.hypot(base[i, 0] - p.base_xy[0], base[i, 1] - p.base_xy[1]) < options.min_separation for p in picks):
                continue
            ys = yaws[free]
            if drive is not None:
                best_yaw = _reachable_yaw(scene, base[i], ys, drive)
                if best_yaw is None:
                    continue
                chair = chair_from_base(scene, base[i:i + 1], np.array([best_yaw]))[0]
                picks.append(Pose(float(chair[0]), float(chair[1]), float(best_yaw),
                                  (float(base[i, 0]), float(base[i, 1])), float(ers[i]), float(robust[i]),
                                  None if p_ok is None else float(p_ok[i]), None if info is None else info(int(i))))
                if len(picks) > options.runners_up:
                    break
                continue
            # Of the possible yaws, the one with the most clearance (largest growth still free; the
            # growths tested in one call)
            best_yaw = ys[0]
            grows = np.array([0.05, 0.10, 0.20, 0.30])
            ch = chair_from_base(scene, np.repeat(base[i:i + 1], len(ys), 0), ys)
            ok_all = pose_is_free(scene, np.tile(ch[:, 0], len(grows)), np.tile(ch[:, 1], len(grows)),
                                  np.tile(ys, len(grows)), np.repeat(options.clearance + grows, len(ys)))
            for ok in ok_all.reshape(len(grows), len(ys)):
                if not ok.any():
                    break
                best_yaw = ys[np.argmax(ok)]
            chair = chair_from_base(scene, base[i:i + 1], np.array([best_yaw]))[0]
            picks.append(Pose(float(chair[0]), float(chair[1]), float(best_yaw), (float(base[i, 0]), float(base[i, 1])),
                              float(ers[i]), float(robust[i]), None if p_ok is None else float(p_ok[i]),
                              None if info is None else info(int(i))))
            if len(picks) > options.runners_up:
                break
    return picks


def drive_reaches(placement: Placement, pose: Pose) -> bool:
    """Whether the placement's drive search reaches ``pose`` (exactly joined, :meth:`~ease_of_reach.room.DriveSpace.join`)."""
    return placement.drive is not None and placement.drive.join(pose.x, pose.y, pose.yaw) is not None


def _reachable_yaw(scene, base_xy: np.ndarray, ys: np.ndarray, drive) -> float | None:
    """Of the headings ``ys`` (rad) at arm base ``base_xy`` (m), the one the drive search joins exactly
    at the lowest cost; None when it joins none."""
    ch = chair_from_base(scene, np.repeat(base_xy[None], len(ys), 0), ys)
    approx = drive.approx_cost(ch[:, 0], ch[:, 1], ys)
    best = None
    for q in np.argsort(approx, kind="stable"):
        if not np.isfinite(approx[q]) or (best is not None and approx[q] >= best[0]):
            break
        j = drive.join(float(ch[q, 0]), float(ch[q, 1]), float(ys[q]))
        if j is not None and (best is None or j.cost < best[0]):
            best = (j.cost, float(ys[q]))
    return None if best is None else best[1]


@dataclass
class PlaceReport:
    """What ``ers place`` reports (``place.json``): the placement from the estimate and, optionally,
    the exact engine's check of the chosen arm base (``verify``) or of every reported pose (``reranked``,
    after which ``placement.best`` is the pose with the best exact ERS)."""

    scene: object
    options: PlacementOptions
    estimator: str  # the estimator's kind: "recheck" | "eq4"
    placement: Placement
    verify: dict | None = None  # the exact check of placement.best (ease_of_reach.exact.verify_bases)
    reranked: list[dict] | None = None  # [{"pose", "verify"}] in the estimate's order
    directions_est: list[float] | None = None  # the estimate's chance of each approach direction at the best base
    #: the grid cuts the arm's ring of bases off (:func:`~ease_of_reach.estimate.ring_cut_warning` of the
    #: estimate over the grid; one target), or None: in :meth:`to_dict`'s ``warnings``
    ring_cut: str | None = None
    #: several targets: what the search maximised ("weighted" | "min"); None for one target. Then ``verify``
    #: (and each ``reranked`` check) is :func:`ease_of_reach.targets.verify_targets`' (every target's exact
    #: check), and each target's ``directions_est`` is in ``best``'s ``targets``
    objective: str | None = None

    @property
    def feasible(self) -> bool:
        """Some possible pose has a positive estimate."""
        return self.placement.best is not None

    def to_dict(self) -> dict:
        """The ``place.json`` content (``warnings``: where the scene leaves what the estimate was measured
        on, :func:`~ease_of_reach.estimate.training_mismatch`, as ``map.json``'s)."""
        from .estimate import training_mismatch

        pl = self.placement
        out = {"scene": self.scene.to_dict(), "options": self.options.to_dict(), "estimator": self.estimator,
               "feasible": self.feasible, "seconds": pl.seconds,
               "best": pl.best.to_dict() if pl.best else None,
               "runners_up": [p.to_dict() for p in pl.runners_up],
               "warnings": training_mismatch(self.scene) + ([self.ring_cut] if self.ring_cut else [])}
        if self.objective is not None:
            out["objective"] = self.objective
        if self.reranked is not None:
            out["reranked"] = self.reranked
        if self.verify is not None:
            out["verify"] = self.verify
        if self.directions_est is not None:
            out["best"]["directions_est"] = self.directions_est
        if pl.drive is not None:
            out["start"] = list(self.scene.wheelchair.start)
            out["path"] = None if pl.path is None else [[round(float(v), 6) for v in p] for p in pl.path]
            out["path_length"] = pl.path_length
            out["path_turn"] = pl.path_turn
            out["drive_seconds"] = pl.drive.seconds
            u = pl.best_without_drive
            out["best_without_drive"] = None if u is None else u.to_dict()
            out["best_without_drive_reachable"] = None if u is None else drive_reaches(pl, u)
        return out


def place_report(scene, options: PlacementOptions = PlacementOptions(), model=None, verify: bool = False,
                 rerank: bool = False, seed: int = 0, objective: str = "weighted") -> PlaceReport:
    """:func:`place`, then what ``ers place`` adds: with ``verify`` the exact engine at the chosen arm
    base; with ``rerank`` at every reported pose, keeping the one with the best exact ERS (ties: the
    estimate's order); and the estimate's per-direction chances at the final best base. A check's ERS is
    its CDGT over the empty scene's largest at every base of the grid's spacing within the arm's reach
    (:func:`~ease_of_reach.exact.engine.reach_grid`; the grid's own cells where it covers the reach): the
    search goes beyond a smaller grid.

    A scene of several targets: ``objective`` as in :func:`place`; the exact check is every target's at
    the base (:func:`ease_of_reach.targets.verify_targets`), its ``ers`` their combination by
    ``objective`` (what ``rerank`` compares)."""
    from .estimate import estimator
    from .exact import verify_bases

    from .estimate import estimate, ring_cut_warning

    est = estimator(model, scene=scene)
    result = place(scene, options, model=est, objective=objective)
    multi = len(scene.targets) > 1
    report = PlaceReport(scene, options, est.kind, result, objective=objective if multi else None)
    if not multi:
        report.ring_cut = ring_cut_warning(scene, estimate(scene, est).ers, "ERS_est", "{:.2f}")
    if result.best is None:
        return report
    if multi:
        from .targets import verify_targets

        def verify_bases(scene, bases, seed=0):  # noqa: F811 - every target's check at each base
            return verify_targets(scene, bases, seed, objective)
    if rerank or verify:
        from .exact.engine import reach_grid

        # the search is not bounded by the grid: each check's ERS over the empty scene's largest CDGT at
        # every base of the grid's spacing within the arm's reach, not only the grid's cells
        checked = reach_grid(scene)
    if rerank:
        poses = [result.best, *result.runners_up]
        checks = verify_bases(checked, [p.base_xy for p in poses], seed=seed)
        k = max(range(len(checks)), key=lambda i: (checks[i]["ers"], -i))
        report.reranked = [{"pose": p.to_dict(), "verify": c} for p, c in zip(poses, checks)]
        result.best, result.runners_up = poses[k], poses[:k] + poses[k + 1:]
        result.set_path()
        report.verify = checks[k]
    elif verify:
        report.verify = verify_bases(checked, [result.best.base_xy], seed=seed)[0]
    if multi:
        for i, entry in enumerate(result.best.per_target["targets"]):
            sc = scene.for_target(i)
            surv = estimator(est, scene=sc).direction_survival(sc, np.array([result.best.base_xy]))
            if surv is not None:
                entry["directions_est"] = [round(float(v), 4) for v in surv[0]]
        return report
    surv = est.direction_survival(scene, np.array([result.best.base_xy]))  # None: the estimator counts no directions
    if surv is not None:
        report.directions_est = [round(float(v), 4) for v in surv[0]]
    return report
