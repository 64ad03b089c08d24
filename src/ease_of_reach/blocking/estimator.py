"""What every ERS estimator is: the protocol, its prepared scenes, and the empty map's interpolation.

An estimator (the per-direction :class:`~ease_of_reach.blocking.directional.DirectionalModel`, the
paper's Eq. 4 :class:`~ease_of_reach.estimate.Eq4Estimator`, or a third one: one class with these
members) reads a scene once, :meth:`Estimator.prepare`, into what its obstacles do wherever the base
is (their features, the hand's sweep hits, the learned terms), and then evaluates any number of base
positions from that: :meth:`Estimator.ers_at` and :meth:`Estimator.direction_survival` take a scene
or a prepared one. :class:`CupGrid` is the interpolation both empty-scene maps use. :class:`~ease_of_reach.memo.Memo` is
each estimator's one cache (what is kept, under which key, how many, evicted how), and
:class:`OwnEmpty` a scene's own empty map, from which an estimator builds a new estimator for that
scene (:meth:`Estimator.on_own_empty`).

Lengths are metres, angles radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Protocol

import numpy as np

from ..memo import Memo


#: How near a cell centre (in cells) a position reads that cell alone (:meth:`CupGrid.locate`).
SNAP = 1e-9


class CupGrid:
    """Values on evenly spaced cup-relative cells, read anywhere by bilinear interpolation, 0 beyond.

    A ring of zeros around the cells makes the values fade to 0 over one cell beyond the edge (where
    the arm cannot reach).
    """

    def __init__(self, dx: np.ndarray, dy: np.ndarray, values: np.ndarray, fill: np.ndarray | None = None):
        """``dx`` (nx,), ``dy`` (ny,): cell centres relative to the cup (m, evenly spaced, at least 2
        each); ``values`` (ny, nx, ...): one value (or vector) per cell. ``fill`` (ny * nx,): each cell's
        source cell (flat index; :func:`fill_from_nearest`): the cells where no base can stand take a
        neighbour's values, so that a base beside them reads its side's."""
        self.dx, self.dy = np.asarray(dx, dtype=float), np.asarray(dy, dtype=float)
        self._sx, self._sy = self.dx[1] - self.dx[0], self.dy[1] - self.dy[0]
        v = np.asarray(values, dtype=float)
        ny, nx = len(self.dy), len(self.dx)
        if fill is not None:
            v = v.reshape(ny * nx, *v.shape[2:])[fill].reshape(v.shape)
        self._E = np.zeros((ny + 2, nx + 2) + v.shape[2:])
        self._E[1:-1, 1:-1] = v

    def at(self, rel_xy: np.ndarray, where: tuple | None = None) -> np.ndarray:
        """The values at cup-relative positions ``rel_xy`` (n, 2), m: (n, ...). ``where``: those
        positions' :meth:`locate` (grids on the same cells read the same positions with one)."""
        i, j, t, u = self.locate(rel_xy) if where is None else where
        E = self._E
        if E.ndim > 2:
            tail = (1,) * (E.ndim - 2)
            t, u = t.reshape(-1, *tail), u.reshape(-1, *tail)
        return (1 - u) * ((1 - t) * E[j, i] + t * E[j, i + 1]) + u * ((1 - t) * E[j + 1, i] + t * E[j + 1, i + 1])

    def locate(self, rel_xy: np.ndarray) -> tuple:
        """The cells and weights (i, j, t, u) of cup-relative positions ``rel_xy`` (n, 2), m, for :meth:`at`."""
        rel = np.asarray(rel_xy, dtype=float).reshape(-1, 2)
        nx, ny = len(self.dx), len(self.dy)
        fx = np.clip((rel[:, 0] - self.dx[0]) / self._sx + 1, 0, nx + 1)
        fy = np.clip((rel[:, 1] - self.dy[0]) / self._sy + 1, 0, ny + 1)
        # a position within SNAP cells of a cell centre reads that cell alone: the rounding of p - cup
        # would otherwise mix in a neighbour by ~1e-16 (an ERS of 1e-16 where the cell's is 0)
        rx, ry = np.rint(fx), np.rint(fy)
        fx = np.where(np.abs(fx - rx) < SNAP, rx, fx)
        fy = np.where(np.abs(fy - ry) < SNAP, ry, fy)
        i = np.minimum(np.floor(fx).astype(int), nx)
        j = np.minimum(np.floor(fy).astype(int), ny)
        return i, j, fx - i, fy - j


def fill_from_nearest(void: np.ndarray) -> np.ndarray | None:
    """(ny * nx,) for :class:`CupGrid`'s ``fill``: each cell's own index, or where ``void`` (ny, nx) is
    True (no base can stand there: e.g. under a table slab) the nearest cell's that is not (Euclidean in
    cells; scipy's distance transform); None where nothing is void or everything is."""
    void = np.asarray(void, dtype=bool)
    if not void.any() or void.all():
        return None
    from scipy.ndimage import distance_transform_edt

    _, (iy, ix) = distance_transform_edt(void, return_indices=True)
    return (iy * void.shape[1] + ix).ravel()


@dataclass(frozen=True, eq=False)
class PreparedScene:
    """A scene read once by one estimator; each estimator adds what its obstacles contribute."""

    estimator: Any  # the estimator that prepared it (and the only one that can read it)
    scene: Any  # the :class:`~ease_of_reach.scene.Scene`
    cup_xy: np.ndarray  # (2,), m


def prepared(estimator, scene) -> PreparedScene:
    """``scene`` as ``estimator`` reads it: itself if it is already prepared for it (or for the estimator
    ``estimator`` stands for with that scene's own empty map, :func:`for_scene`), else prepared now. The
    reader is the prepared scene's ``estimator``."""
    if isinstance(scene, PreparedScene):
        if scene.estimator is not estimator and base_of(scene.estimator) is not base_of(estimator):
            raise ValueError("this scene was prepared for another estimator")
        return scene
    return estimator.prepare(scene)


def base_of(estimator):
    """The estimator that ``estimator`` specialises to a scene's own empty map (:func:`for_scene`), or itself."""
    return estimator.specialised_from or estimator


#: ``(estimator, scene) -> estimator``: the estimator on ``scene``'s own exact empty map
#: (:func:`ease_of_reach.estimate.with_own_empty`), registered by :mod:`ease_of_reach.estimate` (which
#: can compute one); None before that module is imported.
_specialiser = None


def register_specialiser(fn) -> None:
    """Make ``fn`` the :func:`for_scene` specialiser (``ease_of_reach.estimate`` registers its own)."""
    global _specialiser
    _specialiser = fn


def for_scene(estimator, scene):
    """The estimator that reads ``scene``: ``estimator`` itself where its empty map is of ``scene``'s
    geometry, else the one on ``scene``'s own empty map (another target, mount or table: :func:`own_geometry`;
    computed on first use and kept by the registered specialiser). So a model asked about a scene it was
    not made for never reads another geometry's empty map: a ValueError where no specialiser is registered."""
    if (not own_geometry(scene) and estimator.specialised_from is None
            and not (getattr(estimator, "body_check", False) and grid_shift(scene, estimator.cell_centres))):
        return estimator  # the model's own geometry on the scene's cells: nothing to look up
    if _specialiser is None:
        raise ValueError(f"this estimator's empty map is not of this scene's geometry ({', '.join(own_geometry(scene))}): "
                         "import ease_of_reach.estimate to have it computed")
    return _specialiser(estimator, scene)


#: How near the trained cup a target is read as that cup (m): a depth camera reads a cup's radius and
#: height to a few millimetres each view (``ers scene-from-points``), and a cup this near gave the
#: trained cup's estimate at every cell (radius 0.038-0.042 m, height 0.118-0.125 m on the default
#: scene and Table 1's scenes 3 and 7: no cell differs, docs/RESULTS.md). The exact engine always
#: checks the scene's own target.
TARGET_TOLERANCE = {"radius": 0.002, "height": 0.005}


def own_geometry(scene) -> list[str]:
    """What of ``scene``'s empty scene differs from the geometry the models' empty maps were computed
    for (the dataset's cup, an arm base on the table plane): ``target`` (another shape, or a cylinder
    more than :data:`TARGET_TOLERANCE` from the cup, or grasped off half-way up), ``arm.base_height``,
    ``table`` (a slab). Empty: the model's own empty map holds."""
    from .training_scene import BASE_ABOVE_TABLE, TARGET

    out = []
    t = scene.target
    radius, height = float(TARGET["radius"]), float(TARGET["height"])
    if (t.shape != "cylinder" or abs(t.radius - radius) > TARGET_TOLERANCE["radius"] + 1e-12
            or abs(t.height - height) > TARGET_TOLERANCE["height"] + 1e-12
            or abs(t.grasp_z - height / 2) > TARGET_TOLERANCE["height"] / 2 + 1e-12):
        out.append("target")
    if abs(scene.base_height - scene.table.height - BASE_ABOVE_TABLE) > 1e-9:
        out.append("arm.base_height")
    if scene.table_is_slab:
        out.append("table")
    return out


def grid_shift(scene, cells) -> tuple[float, float] | None:
    """(sx, sy), m, each in [-s/2, s/2): how far the cells of a grid of spacing s centred on ``scene``'s
    target (``cells``: an estimator's cup-relative cell centres, dx (nx,), dy (ny,), m) must move so that
    ``scene``'s own grid cells (:meth:`~ease_of_reach.scene.Scene.grid_xy`) are among them: a target that
    is not the centre of ``scene``'s grid (a scene's second target, :meth:`~ease_of_reach.scene.Scene.for_target`,
    or a grid given ``grid.center`` off the target), or a grid whose cells lie between the model's (a
    6 x 6 grid 0.2 m apart: its cells 0.1 m off the target, the model's 0.05 m). None where the cells
    already are among them, where no shift can make them so (a scene spacing that is not a whole multiple
    of s), or without ``cells``.

    Why: the body check reads a base at the cached grasps of its cell, and between the cells at those of
    the cells around, which miss a gap between obstacles one base fits in (the 6 x 6 grid beside a box:
    estimated 0 where the exact map has 0.54); the target's own map on cells shifted by this is read at
    the scene's cells at their own grasps, as the exact map is."""
    if cells is None:
        return None
    tx, ty = (float(v) for v in scene.target.position[:2])
    dx, dy = (np.asarray(d, dtype=float) for d in cells)
    if len(dx) < 2 or len(dy) < 2:
        return None
    s = float(dx[1] - dx[0])
    ratio = float(scene.grid.spacing) / s
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-6:
        return None
    x, y = scene.grid_xy()
    out = []
    for first, d0 in ((float(x[0]) - tx, float(dx[0])), (float(y[0]) - ty, float(dy[0]))):
        k = round((first - d0) / s, 9)  # (rounded: a shift of s/2 is -s/2 however its float falls)
        v = round(float(k - np.floor(k + 0.5)) * s, 9)  # in [-s/2, s/2)
        out.append(0.0 if abs(v) < 1e-9 else v)
    return None if out == [0.0, 0.0] else (out[0], out[1])


#: How many other geometries' estimators an estimator keeps (:meth:`Memo` kind ``"own"``; the least
#: recently used goes first). Each holds its empty map and, once the arm's body is checked, its cached
#: grasps' spheres (tens of MB for the JACO's 20 x 20 grid); the maps stay in the disk cache.
OWN_EMPTIES = 4

@dataclass(frozen=True, eq=False)
class OwnEmpty:
    """A scene's own exact empty map on an estimator's cells (another target, mount or table than the one
    it was trained for: :func:`own_geometry`), computed by the estimate layer
    (:func:`ease_of_reach.estimate.with_own_empty`) for :meth:`Estimator.on_own_empty`."""

    key: tuple  # (the empty scene's JSON, the engine settings' JSON): the exact engine's empty-map cache key
    geometry: tuple  # what differs from the trained geometry (:func:`own_geometry`)
    ok: np.ndarray  # (17, ny, nx) 0/1: the directions the engine reaches at each cell
    cdgt_max_empty: int
    dx: np.ndarray  # (nx,) cup-relative cell centres, m
    dy: np.ndarray  # (ny,)
    cup_xy: tuple  # the scene's target (world, m)
    fill: np.ndarray | None  # the cells no base can stand on: their nearest live cell's (:func:`fill_from_nearest`)
    void: Any  # where the arm's home meets a table slab's edge (:class:`~ease_of_reach.blocking.slab.SlabVoid`), or None
    fine: Callable[[], tuple] | None  # () -> (fine, fine_fill): the map on cells five times finer, computed on call
    arm: str | None  # the scene's arm
    sweep_target: Any  # :func:`~ease_of_reach.blocking.hand.sweep_target_key` of the scene (None: the trained cup)


class Estimator(Protocol):
    """The interface of an ERS estimator: everything its callers read."""

    #: ``"recheck"`` (the grasp re-check), ``"eq4"`` (the paper's Eq. 4), ...: what ``place.json``,
    #: ``map.json`` and evaluate's rows call it.
    kind: str
    #: True: its ERS × CDGT_max is an expected count of approach directions, which a map shows rounded to
    #: whole directions (:func:`~ease_of_reach.estimate.rounded_count`) as the exact map counts them;
    #: False: a continuous estimate, shown as it is (Eq. 4).
    counts_directions: bool
    #: Its empty-scene map's largest count of directions, CDGT_max(∅) (the ERS's denominator).
    cdgt_max_empty: int
    #: The learned Gaussians' :class:`~ease_of_reach.blocking.model.BlockingModel` (the whole Eq. 4
    #: model, the per-direction model's base-dependent part): its tables are Figure 5. None for a
    #: per-direction model that has no Gaussian part (the arm's body checked at the cached grasps instead).
    gaussian: Any
    #: Where the Gaussians are centred (``"obstacle"`` or ``"cup"``), the training samples' number and
    #: what the model file says it was trained on.
    centre: str
    n_samples_: int
    provenance_: dict
    #: The cup-relative cell centres (dx (nx,), dy (ny,), m) of the empty map it reads, which placement's
    #: lattice passes through; None: it has none (the scene's grid is used).
    cell_centres: tuple | None
    #: The exact engine's ``padding``, ``standoff`` and ``approach_step`` (m) its empty maps are computed with.
    engine_options: dict
    #: The estimator this one was built from for a scene of another geometry (:meth:`on_own_empty`), else None.
    specialised_from: Any
    #: Where the arm's home meets a table slab's edge on the scene it was built for (None: nowhere).
    void_: Any
    #: Its cache (:class:`Memo`): prepared scenes, per-obstacle terms, other geometries' estimators.
    memo: Memo

    def on_own_empty(self, own: OwnEmpty) -> "Estimator":
        """A new estimator: this one on a scene's own empty map ``own`` (its own memo; nothing shared but
        what it was trained with)."""

    def prepare(self, scene) -> PreparedScene:
        """The scene read once: everything that does not depend on the base position."""

    def ers_at(self, scene, p_xy: np.ndarray) -> np.ndarray:
        """ERS_est (n,) at world base positions ``p_xy`` (n, 2), m; ``scene`` plain or prepared."""

    def direction_survival(self, scene, p_xy: np.ndarray) -> np.ndarray | None:
        """(n, 17): each approach direction's estimated chance at each base ``p_xy`` (m), or None for
        an estimator without per-direction terms (Eq. 4)."""
