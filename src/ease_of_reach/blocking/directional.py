"""The per-direction estimate: count the approach directions each obstacle leaves, as the exact map does.

The paper's Eq. 4 subtracts one Gaussian per obstacle from the empty-scene ERS. Two things the
exact maps show that a sum of Gaussians cannot (docs/BLOCKING.md, "The plateau"):

1. An obstacle near the cup removes the approach directions that come from its side at *every* base
   (a plateau of blocking, not a bump): the hand itself meets the obstacle on its way in.
2. Obstacles on the same side of the cup block the *same* directions: two of them do not remove
   twice as many grasps. A sum over obstacles counts them twice.

So this model keeps the exact map's structure, ERS = CDGT / CDGT_max with CDGT a count over the 17
directions, and estimates each direction's chance of surviving every obstacle::

    ERS_est(p) = Σ_d [F_d R_d](p) · Π_i (1 − H_id(p)) (1 − h_id) · Π_i (1 − g_i(p))  /  CDGT_max(∅)

Two forms of it. **The grasp re-check** (a model file with a ``body`` section, as ``ers train`` makes
it; kind ``recheck``) is geometry alone: R_d from the arm's body at the empty scene's cached grasps, H
from the hand's sweep, and nothing learned (h = 0, g = 0): an ablation on five families showed that
the learned plateau and the learned chances it had changed no cell of any map (docs/BLOCKING.md, "What
each part of the grasp re-check is worth"). **Without the body check** (no ``body`` section: a
synthetic dataset, an arm whose empty-scene records are not at hand) R_d = 1 and h and g are learned:

* ``F_d(p)``: direction d is feasible at base p in the empty scene (the exact empty map, per
  direction, in cup-relative coordinates, 0 beyond the map; between its cells read from the same
  scene's exact map on cells :data:`FINE_RATIO` times finer, bilinearly between those
  (:class:`DirectionalEmpty`; a model file without ``empty.fine``: bilinearly between its own cells);
* ``R_d`` ∈ {0, 1}: the arm's body at the empty scene's cached grasps (:mod:`~ease_of_reach.blocking.body`),
  per cell, interpolated with F: 1 where some grasp of the cell's direction d (the cached one, the top
  grasp's other rolls and, with ``body.alternatives``, the other IK branches) is clear of every
  obstacle, else 0; 0 too at a cell where the obstacles meet every IK branch of the arm's home (the
  engine has nowhere to start a path from; :meth:`~ease_of_reach.blocking.body.GraspBodies.homeless`);
  with ``body.paths``, 0 too where the exact engine's own re-check of the cell finds no path to any
  of its grasps (:mod:`~ease_of_reach.blocking.paths`: it plans, seconds a new scene); without a
  ``body`` section: 1 everywhere;
* ``H_id(p)`` ∈ {0, 1}: obstacle i meets the hand's sweep along approach d
  (:mod:`~ease_of_reach.blocking.hand`: geometry, the obstacle's real shape, height and yaw; it
  depends on p only for the top grasp, whose roll follows the base's bearing);
* ``h_id`` (without the body check only): the rest of the base-independent blocking of direction d
  (the wrist and forearm near the cup), learned: a kernel (Nadaraya–Watson) average over the dataset of the per-sample
  estimates (shrunk toward 0 where few samples are near), a function of the obstacle's distance r and size s (the paper's two features; s read
  as ``sqrt(size × height)``, :func:`obstacle_size`) and of the angle φ between direction d's
  azimuth and the obstacle's bearing from the cup;
* ``g_i(p) = A_i exp(−|p − o_i|² / 2σ_i²)`` (without the body check only): the base-dependent
  blocking of the arm's body (the paper's Gaussian blocking function, centred on the obstacle, as a
  fraction of the directions that are left), A and σ by the paper's 2-D LOESS over (r, s)
  (:class:`BlockingModel`).

(The "sizes" here are the dataset cubes' sides at training time, :func:`obstacle_size` at
prediction time.)

Independent causes multiply; with no obstacle the estimate is the exact empty map; it never exceeds
it. Without the body check the learned parts are fitted per sample: h from the cells where g is small, then A and σ by
least squares on the ERS map given h, then h again given g and A, σ again given h, then h a last time
(without a Gaussian part: h once, on every available cell).

On disk: JSON (no pickle)::

    {"format": "ease_of_reach.directional_model", "version": 2,
     "options": {"padding": 0.01, "standoff": 0.1, "approach_step": 0.01},   # m, the engine's
     "empty": {"dx": [...], "dy": [...], "ok": [[[0/1 ...]]] (17, ny, nx), "cdgt_max_empty": 14,
               "fine": {"ratio": 5, "bits": "<base64 of the packed bits of (17, 5 ny, 5 nx) 0/1>"}},  # optional
     "hand": {"xy": [[...]], "z": [...], "column": [...]},   # the hand's sweeps (HandSweep), m
     "body": {"alternatives": true,    # the grasp re-check: the other IK branches checked too, or false
              "paths": {"iterations": 1500, "seed": 0}},   # optional: the engine's re-plan where counted (.paths)
     # without "body" (no body check), the learned parts:
     "plateau": {"distance_grid": [...], "size_grid": [...], "phi_grid": [...],
                 "ring": [[[[...]]]] (2, nr, ns, nφ), "top": [[...]] (nr, ns), "bandwidth": [...]},
     "gaussian": {... a BlockingModel's JSON ...} (optional),
     "provenance": {...}}

A version-1 file (before the learned parts of the re-check were removed) still loads: its ``body``
section's learned chances (``rescue``, ``alternative``) and, with a ``body`` section, its plateau
tables are not read (``alternative`` present: the other IK branches are checked).

Lengths are metres, angles radians.
"""

from __future__ import annotations

import contextlib
import functools
import json
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
from pydantic import BaseModel, Field, PrivateAttr, StrictBool, ValidationInfo, field_validator, model_validator

from ..arm.kernels import Consts, directional_count
from ..errors import ErsError
from ..fileio import atomic_write_text, jsonable, read_json
from ..grasps import N_DIRECTIONS, grasp_point
from ..scene import scene_from_dict
from .hand import TOP, TOP_BINS, HandSweep, hand_blocked, top_bin, top_clear, urdf_sweep
from .estimator import OWN_EMPTIES, SNAP, CupGrid, Memo, OwnEmpty, PreparedScene, for_scene, prepared
from .footprint import base_regions, base_ring_of, blocked, region_rows, stack_regions
from .slab import no_base
from .files import (SECTION_CONFIG, Array1, Array2, Array3, Array4, Integer, ModelFile, Number, at_least,
                    fractions, increasing, invalid, shaped, validate, version_field)
from .model import DEFAULT_SPAN, BlockingFile, BlockingModel
from .training_scene import training_scene_dict

FORMAT = "ease_of_reach.directional_model"
#: The version written; :data:`VERSIONS` the versions read.
VERSION = 2
VERSIONS = (1, 2)
#: Azimuth (rad) each approach direction comes from (the top grasp: 0, unused).
AZIMUTH = np.r_[np.arange(8) * np.pi / 4, np.arange(8) * np.pi / 4, 0.0]
#: Cells at least this far (m) from the obstacle give a sample's first estimate of h.
R_FAR = 0.45
#: σ values (m) the per-sample Gaussian fit searches (A is then a closed-form least-squares value).
SIGMA_SEARCH = np.geomspace(0.02, 1.0, 80)
#: Beyond the training distances the plateau fades linearly to 0 over this distance (m): it is the
#: blocking near the cup, which an obstacle farther away cannot cause.
PLATEAU_FADE = 0.10
#: Default kernel bandwidths of the plateau tables: distance (m), size (m), angle (rad).
DEFAULT_BANDWIDTH = (0.025, 0.025, 0.12)
#: Weight of the prior "no plateau" (h = 0) in every kernel average, counted in typical samples (the
#: median weight of a sample's estimate of one direction, sqrt of its cell count): where few samples
#: are near, h shrinks toward 0 instead of copying far ones. Chosen by 5-fold cross-validation
#: (docs/BLOCKING.md).
DEFAULT_PRIOR_SAMPLES = 1.0


#: Within :func:`home_bounds` (this thread): :meth:`DirectionalModel.home_blocked` tests no base it has not
#: tested before and counts such a base free (a home test only lowers an estimate: an upper bound).
_HOME_BOUND = threading.local()


@contextlib.contextmanager
def home_bounds():
    """Within (in this thread): the home test between the cells (:meth:`DirectionalModel.home_blocked`) runs
    at no new base, and a base it has not tested counts as free, so every estimate read is an upper bound
    of the tested one (a placement's rounds, :func:`~ease_of_reach.placement.exact_picks`: the picks'
    reading points are tested, then rescored, until every one is)."""
    _HOME_BOUND.depth = getattr(_HOME_BOUND, "depth", 0) + 1
    try:
        yield
    finally:
        _HOME_BOUND.depth -= 1


def obstacle_size(o) -> float:
    """The size (m) the learned terms read for obstacle ``o``: sqrt(size_m × height).

    The dataset holds cubes only, whose height equals their size, so the paper's "size" (the larger
    horizontal edge, :attr:`Obstacle.size_m`) leaves an obstacle's height out. We read each obstacle
    as the cube with the same side-on silhouette (width × height): a tall bottle counts as more than
    its footprint, a flat tray as less. Measured on the 12 validation scenes (docs/BLOCKING.md): mean
    ARE 0.059 with size_m, 0.050 with this; the cube of equal volume gave 0.051, (size + height)/2 0.051.
    """
    if o.shape == "mesh":  # its hull's bounding box (read only where nothing is learned: the body check)
        g = o.geometry()
        return float(np.sqrt(float(np.ptp(g.hull[:, :2], axis=0).max()) * g.height))
    height = o.size[2] if o.shape == "box" else o.height
    return float(np.sqrt(o.size_m * height))


#: The fine reading of the empty map (:class:`DirectionalEmpty`): its cells are the map's own divided by
#: this (odd: every cell centre of the map is one of the fine grid's). 5 puts the fine cells 2 cm apart
#: on the default 10 cm grid, the placement's lattice step (:class:`~ease_of_reach.placement.PlacementOptions`).
FINE_RATIO = 5


def fine_cells(d: np.ndarray, ratio: int = FINE_RATIO) -> np.ndarray:
    """The fine cell centres (m) of evenly spaced cell centres ``d`` (m) divided by ``ratio`` (odd): from
    ``ratio // 2`` fine cells before the first to as many after the last, so that every cell of ``d`` is
    one of them (at index ``ratio * k + ratio // 2``)."""
    d = np.asarray(d, dtype=float)
    step = (d[1] - d[0]) / ratio
    return d[0] + (np.arange(len(d) * ratio) - ratio // 2) * step


class DirectionalEmpty(CupGrid):
    """The exact empty map per direction: F_d at any cup-relative base position (bilinear, 0 beyond).

    With a fine map it is read between its cells from the same empty scene's exact
    map on cells :data:`FINE_RATIO` times finer (:func:`fine_cells`): a direction's reach ends
    somewhere between two cells, and a bilinear reading of two 0/1 cells puts a fraction of that
    direction at every base between them, where the engine finds all of it or none (the JACO's mixed06:
    direction 8 is reached at (-0.35, -0.25) m and not 2 cm further out, where the 10 cm cells read
    0.8 of it; the placement chose that base for it). At the map's own cells (``dx``, ``dy``, ``ok``)
    the fine map agrees with it, and there the map is read from its own cells (:meth:`at_cells`), so
    the estimate on the map's cells does not depend on the fine map, nor does it need one computed
    (``fine`` may be a function that gives it, called on the first reading between cells).
    """

    def __init__(self, dx: np.ndarray, dy: np.ndarray, ok: np.ndarray, cdgt_max_empty: int,
                 fill: np.ndarray | None = None, fine=None, fine_fill: np.ndarray | None = None,
                 ratio: int = FINE_RATIO):
        """``dx``, ``dy``: cup-relative cell centres (m, evenly spaced); ``ok``: (17, ny, nx) 0/1.
        ``fill``: the cells no base can stand on take their nearest neighbour's values when read
        (:func:`~ease_of_reach.blocking.estimator.fill_from_nearest`: under a table slab); every grid
        read from this map's cells does the same, and the estimate is 0 at those bases. ``fine``:
        (17, ny * ratio, nx * ratio) 0/1, the same empty scene's exact map on :func:`fine_cells`, with
        its own ``fine_fill``; or a function of no arguments that returns ``(fine, fine_fill)``; None:
        read bilinearly between these cells."""
        self.ok = np.asarray(ok, dtype=float)
        self.cdgt_max_empty = int(cdgt_max_empty)
        self.fill = fill
        super().__init__(dx, dy, np.moveaxis(self.ok, 0, -1), fill)  # at(rel_xy): (n, 17) in [0, 1]
        self.ratio = int(ratio)
        self.fdx, self.fdy = fine_cells(self.dx, self.ratio), fine_cells(self.dy, self.ratio)
        self._fine_source = fine if callable(fine) else None
        self._fine = None if fine is None or callable(fine) else self._checked(fine, fine_fill)
        #: a source that computes the fine map where it is read (``cover``, e.g.
        #: :class:`~ease_of_reach.estimate.LazyFineMap`), else None
        self.lazy = fine if hasattr(fine, "cover") else None
        self.fine_version = 0  # how often the lazy source's cells changed (the grids read from them)
        self._memo_token = object()  # this map in a memo's keys (a model's map may be replaced by another)

    def _checked(self, fine, fill) -> tuple:
        fine = np.asarray(fine, dtype=float)
        want = (self.ok.shape[0], len(self.fdy), len(self.fdx))
        if fine.shape != want:
            raise ValueError(f"a fine map of shape {fine.shape}, not {want}")
        return fine, fill

    @property
    def has_fine(self) -> bool:
        """Whether the map is read between its cells from a fine map (one given, or to be computed)."""
        return self._fine is not None or self._fine_source is not None

    @property
    def fine(self) -> np.ndarray | None:
        """The fine map (17, ny * ratio, nx * ratio), computed on first use if it was given as a function."""
        if self._fine is None and self._fine_source is not None:
            with _FINE_LOCK:
                if self._fine is None:
                    self._fine = self._checked(*self._fine_source())
                    self._fine_source = None
        return None if self._fine is None else self._fine[0]

    def cover(self, rel_xy: np.ndarray) -> None:
        """Before a reading between the cells at cup-relative ``rel_xy`` (n, 2), m: where the fine map is
        computed where it is read (:attr:`lazy`), the cells that reading needs computed, and the grids read
        from the fine map rebuilt if any was."""
        if self.lazy is None:
            return
        with _FINE_LOCK:
            if not self.lazy.cover(rel_xy):
                return
            self._fine = self._checked(*self.lazy())
            self._fine_source = None
            for k in ("read", "fine_total", "fine_top"):  # (the weighted grids are kept per fine_version)
                self.__dict__.pop(k, None)
            self.fine_version += 1

    def on_cells(self) -> "DirectionalEmpty":
        """This map without its fine map (read bilinearly between its own cells)."""
        return DirectionalEmpty(self.dx, self.dy, self.ok, self.cdgt_max_empty, self.fill, ratio=self.ratio)

    def at_cells(self, rel_xy: np.ndarray) -> bool:
        """Whether every cup-relative position of ``rel_xy`` (n, 2), m, is at one of the map's own cells
        (within :data:`~ease_of_reach.blocking.estimator.SNAP` cells; beyond the map counts as not)."""
        rel = np.asarray(rel_xy, dtype=float).reshape(-1, 2)
        fx = (rel[:, 0] - self.dx[0]) / self._sx
        fy = (rel[:, 1] - self.dy[0]) / self._sy
        return bool(np.all(np.abs(fx - np.rint(fx)) < SNAP) and np.all(np.abs(fy - np.rint(fy)) < SNAP))

    def grid(self, values: np.ndarray, fine: bool = True) -> CupGrid:
        """A grid of ``values`` on the fine cells ((nfy, nfx, ...), their fill) or on the map's own."""
        if fine:
            if self.fine is None:  # computed now if it is to be (for its fill)
                raise ValueError("this empty map has no fine map")
            return CupGrid(self.fdx, self.fdy, values, self._fine[1])
        return CupGrid(self.dx, self.dy, values, self.fill)

    @functools.cached_property
    def read(self) -> CupGrid:
        """F_d per direction as read between the cells, ``.at(rel_xy)`` (n, 17): the fine map's (the map's
        own without one)."""
        return self.grid(np.moveaxis(self.fine, 0, -1)) if self.has_fine else self

    def sharpen(self, values: np.ndarray) -> np.ndarray:
        """(17, nfy, nfx): ``values`` (17, ny, nx) on this map's cells, each at most ``ok`` (the empty map
        with the arm's body at its cached grasps weighed in, :meth:`DirectionalModel._grasps`), on the
        fine cells: the fine map, each direction times the fraction of it that ``values`` keep there
        (bilinear ``values`` over bilinear ``ok``, from the map's cells; 1 where no cell around reaches
        that direction: no cached grasp there to check the body at, which
        :meth:`DirectionalScene.fine_values` then checks at the fine cell's own grasps,
        :meth:`DirectionalModel.fine_only_blocked`). At the map's own cells it is ``values`` itself."""
        values = np.asarray(values, dtype=float)
        rel, (i, j, t, u), reach = self._fine_points
        kept_grid = CupGrid(self.dx, self.dy, np.moveaxis(values, 0, -1), self.fill)
        # only the fine cells beside a cell where ``values`` keep less than the map reaches differ from it
        less = (self._E - kept_grid._E > 0).any(axis=-1)  # (ny + 2, nx + 2), the grids' ring of zeros included
        near = np.nonzero(less[j, i] | less[j, i + 1] | less[j + 1, i] | less[j + 1, i + 1])[0]
        out = self.fine.copy()
        if len(near):
            kept = kept_grid.at(rel[near], (i[near], j[near], t[near], u[near]))  # (k, 17)
            r = reach[near]
            frac = np.clip(np.where(r > 0, kept / np.where(r > 0, r, 1.0), 1.0), 0.0, 1.0)
            iy, ix = np.divmod(near, len(self.fdx))
            out[:, iy, ix] *= frac.T
        return out

    @functools.cached_property
    def _fine_points(self) -> tuple:
        """The fine cells as cup-relative points (nfy * nfx, 2), their :meth:`locate` on the map's cells
        and the map read there (nfy * nfx, 17)."""
        X, Y = np.meshgrid(self.fdx, self.fdy)
        rel = np.column_stack([X.ravel(), Y.ravel()])
        where = self.locate(rel)
        return rel, where, self.at(rel, where)

    def ers(self) -> np.ndarray:
        """The empty-scene ERS map [iy, ix] on its own cells."""
        return self.ok.sum(axis=0) / max(self.cdgt_max_empty, 1)

    def weighted(self, w: np.ndarray, fine: bool = False, memo: Memo | None = None) -> CupGrid:
        """Σ_d w_d F_d of the first ``len(w)`` directions as one grid (on the fine cells with ``fine``).
        Bilinear interpolation is linear, so reading it is weighting the directions' read values (to
        rounding), one channel instead of 17. ``memo``: the reading model's (kind ``"weighted"``): the
        same weights again (the obstacles' terms unchanged) give the same grid, on the fine cells only
        while the fine map is the same (:attr:`fine_version`: a fine map computed where it is read gains
        cells, and a grid kept from its bounds would read them as bounds)."""
        w = np.asarray(w, dtype=float)

        def build():
            src = self.fine if fine else self.ok
            return self.grid(np.tensordot(w, src[: len(w)], axes=1), fine)

        if memo is None:
            return build()
        return memo.get("weighted", (self._memo_token, w.tobytes(), bool(fine), self.fine_version if fine else 0),
                        build)

    @functools.cached_property
    def top(self) -> CupGrid:
        """F of the top grasp alone."""
        return self.grid(self.ok[TOP], fine=False)

    @functools.cached_property
    def total(self) -> CupGrid:
        """Σ_d F_d: the empty-scene CDGT."""
        return self.grid(self.ok.sum(axis=0), fine=False)

    @functools.cached_property
    def fine_top(self) -> CupGrid:
        """:attr:`top` on the fine cells."""
        return self.grid(self.fine[TOP])

    @functools.cached_property
    def fine_total(self) -> CupGrid:
        """:attr:`total` on the fine cells."""
        return self.grid(self.fine.sum(axis=0))


#: Held while a fine map given as a function is computed (:attr:`DirectionalEmpty.fine`).
_FINE_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class DirectionalScene(PreparedScene):
    """A scene read by a :class:`DirectionalModel`: per obstacle, everything but the Gaussians' values.

    ``positions`` (k, 2), m, and ``params`` (k, 2), the Gaussians' [A, σ]; ``keep`` (16,): each
    horizontal and 45° direction's chance of surviving every obstacle's hand's sweep and plateau;
    ``keep_top`` (TOP_BINS,): the top grasp's, per bearing bin of the base. ``positions`` is None
    without obstacles.
    """

    positions: np.ndarray | None
    params: np.ndarray | None
    keep: np.ndarray | None
    keep_top: np.ndarray | None
    #: where the arm's base ring stands in an obstacle (:func:`~ease_of_reach.blocking.footprint.base_regions`)
    base_regions: list | None = None
    #: Σ_{d<16} keep_d F_d as one grid (:meth:`DirectionalEmpty.weighted`): the count's side part at once
    side: CupGrid | None = None
    #: the arrays of the compiled count (:func:`~ease_of_reach.arm.kernels.directional_count`), prepared
    #: once: copies of the fields above (None: the count is computed in NumPy from them)
    kernel: Consts | None = None
    #: F_d where the arm's body at the cached grasps is checked (:mod:`~ease_of_reach.blocking.body`):
    #: the empty map per direction without the pairs whose every grasp is blocked, (17, ny, nx) 0/1 on
    #: the map's cells, and its top grasp alone as a grid (None: the model's empty map, nothing blocked)
    body_grasps: np.ndarray | None = None
    top: CupGrid | None = None
    #: what is built on first use, shared by every prepared scene of the same obstacles (:meth:`fine` and
    #: :meth:`grasps`)
    lazy: dict | None = None

    def fine(self) -> tuple[CupGrid, CupGrid, Consts]:
        """``(side, top, kernel)`` on the empty map's fine cells (:meth:`DirectionalEmpty.sharpen`),
        built on first use; for a scene with obstacles whose model's map has a fine map."""
        lazy = {} if self.lazy is None else self.lazy
        empty = self.estimator.empty
        got = lazy.get(("fine", empty.fine_version))
        if got is None:
            sharp = self.fine_values()
            if sharp is None:
                side, top = empty.weighted(self.keep, fine=True, memo=self.estimator.memo), empty.fine_top
            else:
                side, top = empty.grid(np.tensordot(self.keep, sharp[:TOP], axes=1)), empty.grid(sharp[TOP])
            kernel = self.estimator._kernel_consts(self.positions, self.params, self.keep_top, self.base_regions,
                                                   side, top)
            for k in [k for k in lazy if k[0] in ("fine", "grasps", "fine-values") and k[-1] != empty.fine_version]:
                del lazy[k]  # built from a fine map that has since gained cells
            got = lazy[("fine", empty.fine_version)] = (side, top, kernel)
        return got

    def fine_values(self) -> np.ndarray | None:
        """(17, nfy, nfx): :attr:`body_grasps` on the fine cells (:meth:`DirectionalEmpty.sharpen`), and
        0 at the computed fine cells' pairs whose direction no cell around reaches (no cached grasp there
        for the body check) and whose own grasps the scene's obstacles meet
        (:meth:`DirectionalModel.fine_only_blocked`); None where neither changes the fine map (nothing
        blocked). Built once per state of the fine map."""
        empty = self.estimator.empty
        lazy = {} if self.lazy is None else self.lazy
        key = ("fine-values", empty.fine_version)
        if key not in lazy:
            lost = self.estimator.fine_only_blocked(self.scene, self.cup_xy, lazy.setdefault("fine-only", {}))
            if self.body_grasps is None and lost is None:
                lazy[key] = None  # the fine map itself: nothing to sharpen
            else:
                values = empty.sharpen(self.body_grasps if self.body_grasps is not None else empty.ok)
                lazy[key] = values if lost is None else values * ~lost
        return lazy[key]

    def grasps(self, fine: bool) -> CupGrid | None:
        """:attr:`body_grasps` per direction as one grid (n, 17 when read), on the fine cells (with
        :meth:`fine_values`) or the map's own; None when nothing is blocked."""
        values = self.fine_values() if fine else self.body_grasps
        if values is None:
            return None
        empty = self.estimator.empty
        key = ("grasps", bool(fine), empty.fine_version)
        lazy = {} if self.lazy is None else self.lazy
        got = lazy.get(key)
        if got is None:
            got = lazy[key] = empty.grid(np.moveaxis(values, 0, -1), fine)
        return got


def pack_fine(fine: np.ndarray) -> str:
    """A fine map (0/1 array) as the model file's ``empty.fine.bits``: base64 of its packed bits, C order."""
    import base64

    return base64.b64encode(np.packbits(np.asarray(fine) > 0.5).tobytes()).decode("ascii")


def unpack_fine(bits, shape: tuple, ok: np.ndarray, ratio: int) -> np.ndarray:
    """:func:`pack_fine`'s inverse, checked: ``shape`` (17, ny * ratio, nx * ratio), and at the map's own
    cells the map ``ok`` (17, ny, nx); a pydantic error naming what is wrong otherwise."""
    import base64
    import binascii

    if not isinstance(bits, str):
        raise invalid("bits must be a base64 string")
    try:
        raw = np.frombuffer(base64.b64decode(bits, validate=True), dtype=np.uint8)
    except (binascii.Error, ValueError):
        raise invalid("bits is not valid base64") from None
    n = int(np.prod(shape))
    if raw.size != (n + 7) // 8:
        raise invalid(f"bits holds {raw.size} bytes, not the {(n + 7) // 8} of a {' x '.join(map(str, shape))} map")
    fine = np.unpackbits(raw)[:n].reshape(shape).astype(float)
    at = ratio * np.arange(ok.shape[1]) + ratio // 2, ratio * np.arange(ok.shape[2]) + ratio // 2
    differ = int((fine[:, at[0]][:, :, at[1]] != ok).sum())
    if differ:
        raise invalid(f"differs from ok at {differ} (direction, cell) pairs of the map's own cells")
    return fine


def _wrap(a):
    return np.angle(np.exp(1j * np.asarray(a, dtype=float)))


def _gaussian_fit(ers: np.ndarray, e_h: np.ndarray, r2: np.ndarray, cells: np.ndarray | None = None,
                  a_max: float = 1.0) -> tuple[float, float]:
    """Least squares of ERS ≈ E_h (1 − min(1, A exp(−r²/2σ²))) over σ in SIGMA_SEARCH, A in [0, a_max],
    over the ``cells`` (a mask; default every cell). With ``a_max`` 1 the min never binds and A has a
    closed form for each σ; above 1, (A, σ) is searched on a grid (A every a_max / 60)."""
    if cells is not None:
        ers, e_h, r2 = ers[cells], e_h[cells], r2[cells]
    w = np.exp(-r2.ravel()[None, :] / (2.0 * SIGMA_SEARCH[:, None] ** 2))  # (S, n)
    e, gap = e_h.ravel(), (e_h - ers).ravel()
    if a_max > 1.0:
        A = np.linspace(0.0, a_max, 61)
        cost = ((gap[None, None, :] - np.minimum(1.0, A[None, :, None] * w[:, None, :]) * e[None, None, :]) ** 2
                ).sum(axis=2)  # (S, A)
        i, j = np.unravel_index(int(np.argmin(cost)), cost.shape)
        return float(A[j]), float(SIGMA_SEARCH[i])
    w = w * e[None, :]
    den = (w * w).sum(axis=1)
    A = np.clip(np.where(den > 0, (w @ gap) / np.where(den > 0, den, 1.0), 0.0), 0.0, a_max)
    cost = ((gap[None, :] - A[:, None] * w) ** 2).sum(axis=1)
    k = int(np.argmin(cost))
    return float(A[k]), float(SIGMA_SEARCH[k])


#: The largest amplitude of a sample's Gaussian (:func:`_gaussian_fit`'s ``a_max``): the paper's bound of
#: Eq. 9 (``blocking/fit.py``). The blocked fraction min(1, A exp(−r²/2σ²)) can then be 1 over a disc
#: around the obstacle and fall off beyond it; with the cube's own footprint left out of the fit
#: (``sample_terms``' ``ring``) a bound of 1 left only a Gaussian peaked at the hidden centre, and the
#: fit took a lower, wider one. Chosen on the validation scenes (docs/BLOCKING.md, "Fitting the body term").
GAUSSIAN_A_MAX = 1.5


def sample_terms(sample: dict, options: dict, rounds: int = 2, plateau: bool = True, arm: str | None = None,
                 ring: dict | None = None, gaussian: bool = True, target: dict | None = None) -> dict:
    """One sample's learned terms given its hand sweeps: h (17,), their cell counts n (17,), A, σ, the
    hand's sweeps ``hand`` and ``rmse``, the RMSE of the sample's ERS map as these terms reproduce it.

    ``options``: padding, standoff, approach_step (m). h is NaN for a direction with no cell to
    estimate it from (never feasible, or always in the hand's way). ``plateau=False`` fixes h = 0 and
    fits A and σ alone (an ablation, benchmarks/ablate_directional.py).

    ``ring``: the arm's base ring (:func:`~ease_of_reach.blocking.footprint.base_ring_of`). The cells
    where it stands in the cube are 0 by geometry, in the estimate as in the exact map
    (:func:`~ease_of_reach.blocking.footprint.base_regions`), so they are left out of h's and the
    Gaussian's fits: without it the Gaussian is widened to cover the cube's own footprint, and the
    estimate, which zeroes that footprint too, then blocks a ring of bases around the obstacle twice.

    ``gaussian=False``: no Gaussian (A = 0), h fitted on every available cell at once. ``target``: the
    dataset's cup (its config's ``target``; None: the training cup), which the hand's sweep stops at.
    """
    if sample.get("status") is None:
        raise ErsError(f"sample {sample['index']}: no per-direction statuses (a version-1 dataset: "
                       "recompute it with this version of `ers dataset`)")
    F = np.moveaxis(sample["empty_status"] == 0, -1, 0)  # (17, ny, nx)
    G = np.moveaxis(sample["status"] == 0, -1, 0)
    cmax = int(sample["cdgt_max_empty"])
    x, y = np.asarray(sample["x"]), np.asarray(sample["y"])
    X, Y = np.meshgrid(x, y)
    o = np.asarray(sample["position"], dtype=float)
    r2 = (X - o[0]) ** 2 + (Y - o[1]) ** 2
    scene = scene_from_dict(training_scene_dict([{"shape": "box", "position": [float(o[0]), float(o[1])],
                                                  "size": [float(sample["size"])] * 3,
                                                  "yaw": float(sample["bearing"])}], arm=arm, target=target))
    Hcols = hand_blocked(scene, options["padding"], options["standoff"], options["approach_step"],
                         sweep=_training_sweep(options, arm, target))[0]
    H = np.zeros_like(F)
    H[:TOP] = Hcols[:TOP, None, None]
    H[TOP] = Hcols[TOP + top_bin(np.arctan2(Y, X))]
    inside = np.zeros(X.shape, dtype=bool)  # the base ring stands in the cube: 0 by geometry
    regions = base_regions(scene, ring, options["padding"])
    if regions is not None:
        inside = blocked(regions, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    avail = F & ~H & ~inside[None]  # so E_h is 0 where the ring stands in the cube
    ers = G.sum(axis=0) / cmax
    n = avail.reshape(N_DIRECTIONS, -1).sum(axis=1).astype(float)
    far = r2 >= R_FAR ** 2
    g = np.zeros_like(r2)
    A, sigma = 0.0, float(SIGMA_SEARCH[0])
    h = np.full(N_DIRECTIONS, np.nan)
    flat = (N_DIRECTIONS, -1)
    for k in range(rounds + 1):
        # first guess: only the cells far from the obstacle, where g ≈ 0; then every cell, given g
        cells = avail & far[None] if k == 0 and gaussian else avail
        den = (cells * (1.0 - g)[None]).reshape(flat).sum(axis=1)
        got = (G & cells).reshape(flat).sum(axis=1)
        h = np.where(den > 0.5, np.clip(1.0 - got / np.where(den > 0.5, den, 1.0), 0.0, 1.0), np.nan)
        if not plateau:
            h = np.where(np.isnan(h), np.nan, 0.0)
        e_h = (avail * (1.0 - np.nan_to_num(h, nan=0.0))[:, None, None]).sum(axis=0) / cmax
        if k == rounds or not gaussian:
            break
        A, sigma = _gaussian_fit(ers, e_h, r2, ~inside, GAUSSIAN_A_MAX)
        g = A * np.exp(-r2 / (2.0 * sigma ** 2))
    rmse = float(np.sqrt(np.mean((ers - e_h * (1.0 - g)) ** 2)))
    return {"h": h, "n": n, "A": A, "sigma": sigma, "hand": Hcols, "rmse": rmse}


def _kernel_table(points: np.ndarray, values: np.ndarray, weights: np.ndarray, grids: list[np.ndarray],
                  bandwidth: list[float], periodic: list[bool], prior_samples: float = 0.0) -> np.ndarray:
    """Nadaraya–Watson averages of ``values`` at every node of ``grids`` (Gaussian product kernel),
    with a prior value 0 at every node, weighing as much as ``prior_samples`` median-weight points."""
    K = None
    for j, (g, b, per) in enumerate(zip(grids, bandwidth, periodic)):
        d = g[:, None] - points[None, :, j]
        if per:
            d = _wrap(d)
        k = np.exp(-0.5 * (d / b) ** 2)  # (n_g, n_points)
        K = k if K is None else K[..., None, :] * k.reshape((1,) * (K.ndim - 1) + k.shape)
    num = K @ (weights * values)
    den = K @ weights + float(prior_samples) * (float(np.median(weights)) if len(weights) else 0.0)
    return np.where(den > 1e-9, num / np.where(den > 1e-9, den, 1.0), 0.0)


class DirectionalModel:
    """The per-direction estimate (module docstring): fit from a dataset, save, load, evaluate."""

    #: The most entries each kind of :attr:`memo` keeps: prepared scenes (:meth:`prepare`), the terms of
    #: one obstacle in one context (:meth:`_per_obstacle`), weighted empty-map grids
    #: (:meth:`DirectionalEmpty.weighted`), the arm's body at the cached grasps (:meth:`bodies`: tens of
    #: MB for the JACO) and the estimators on other geometries' empty maps
    #: (:func:`~ease_of_reach.estimate.with_own_empty`).
    MEMO_BOUNDS = {"prepared": 64, "obstacle": 4096, "weighted": 256, "bodies": 1, "own": OWN_EMPTIES, "fine-only": 1,
                   "denominator": 64, "home branches": 65536, "empty key": 1, "home evaluator": 1}

    def __init__(self, span: float = DEFAULT_SPAN, bandwidth: tuple[float, float, float] = DEFAULT_BANDWIDTH,
                 prior_samples: float = DEFAULT_PRIOR_SAMPLES):
        """The hyperparameters of :meth:`fit` (the learned parts' LOESS span, kernel bandwidths (m, m,
        rad) and prior weight); :meth:`fit`, :meth:`from_dict` or :meth:`assemble` give the rest."""
        self.span = float(span)
        self.bandwidth = tuple(float(b) for b in bandwidth)
        self.prior_samples = float(prior_samples)
        self.memo = Memo(self.MEMO_BOUNDS, name="directional estimator")
        #: the exact engine's empty-map cache key (scene JSON, settings JSON) of :attr:`empty` where it is a
        #: scene's own (:meth:`on_own_empty`); None: the default scene's of the model's arm and grid
        self.empty_scene_key = None
        self.specialised_from = None
        #: where the arm's home meets a table slab's edge (:class:`~ease_of_reach.blocking.slab.SlabVoid`) on
        #: the scene an estimator of :meth:`on_own_empty` is for; None: nowhere
        self.void_ = None

    # -- fitting -------------------------------------------------------------------------------------
    def fit(self, samples: list[dict], options: dict, terms: list[dict] | None = None,
            arm: str | None = None, ring: dict | None = None, body: bool = False,
            gaussian: bool | None = None, alternatives: bool = True, target: dict | None = None
            ) -> "DirectionalModel":
        """Build the model from single-obstacle samples (with per-direction statuses); ``options``: the
        engine's padding, standoff and approach_step (m).

        ``body``: the grasp re-check (``ers train``): the arm's body checked at the empty scene's cached
        grasps (:mod:`~ease_of_reach.blocking.body`) and the hand's sweep, nothing learned: the samples give
        the empty map and its grid, which must be the default scene's (whose empty-scene records it reads,
        or computes once); ``alternatives``: the other IK branches checked too where the first-tier grasps
        are blocked (:func:`~ease_of_reach.blocking.body.alternative_grasps`). Where those records do not
        fit the samples' grid (:func:`body_of` is None), or with ``body`` False (a synthetic dataset), the
        model without the body check: the plateau h and (``gaussian``, default True there) the Gaussian
        part g learned from the samples. ``terms``: precomputed :func:`sample_terms` (that model only).
        ``ring``: the base ring the learned terms are fitted with (default: the arm's own,
        :func:`~ease_of_reach.blocking.footprint.base_ring_of`). ``target``: the dataset's cup (its config's
        ``target``, a scene's target entry; None: the training cup), recorded as ``provenance_["target"]``
        (the cached grasps and the hand's sweep are that cup's)."""
        if not samples:
            raise ValueError("no samples")
        s0 = samples[0]
        self.options = {k: float(options[k]) for k in ("padding", "standoff", "approach_step")}
        self.sweep_ = _training_sweep(self.options, arm, target)  # as sample_terms
        self.empty = DirectionalEmpty(s0["x"], s0["y"], np.moveaxis(s0["empty_status"] == 0, -1, 0),
                                      int(s0["cdgt_max_empty"]))
        self.provenance_ = {"arm": {"name": arm}, **({} if target is None else {"target": dict(target)})}
        self.body_check, self.alternatives = False, False
        self.n_samples_ = len(samples)
        if body and terms is None:
            bodies = body_of(self, alternatives)
            if bodies is not None:  # the grasp re-check: geometry alone
                self.body_check, self.alternatives = True, bodies.alternatives is not None
                self.distance_grid_ = self.size_grid_ = self.phi_grid_ = self.ring_ = self.top_ = None
                self.gaussian = None
                self.memo.put("bodies", "grasps", bodies)
                self.fit_summary_ = {"cached_grasps": len(bodies),
                                     "other_branches": 0 if bodies.alternatives is None else len(bodies.alternatives.group)}
                self.provenance_ = {} if target is None else {"target": dict(target)}
                return self
        if terms is None:
            if ring is None:
                from ..arm.model import load_arm

                ring = base_ring_of(load_arm(arm))
            gaussian = True if gaussian is None else bool(gaussian)
            terms = [sample_terms(s, options, arm=arm, ring=ring, gaussian=gaussian, target=target) for s in samples]
        elif gaussian is None:  # terms of sample_terms(gaussian=False) have A = 0 throughout: no Gaussian
            gaussian = any(float(t["A"]) > 0.0 for t in terms)
        r = np.array([s["distance"] for s in samples])
        sz = np.array([s["size"] for s in samples])
        bearing = np.array([s["bearing"] for s in samples])
        h = np.array([t["h"] for t in terms])  # (n, 17)
        n = np.array([t["n"] for t in terms])
        gd = np.linspace(r.min(), r.max(), 12)
        gs = np.linspace(sz.min(), sz.max(), 9)
        gp = np.linspace(-np.pi, np.pi, 24, endpoint=False)
        rings = []
        for ring in (range(0, 8), range(8, 16)):
            pts, vals, wts = [], [], []
            for d in ring:
                ok = np.isfinite(h[:, d])
                pts.append(np.column_stack([r[ok], sz[ok], _wrap(AZIMUTH[d] - bearing[ok])]))
                vals.append(h[ok, d])
                wts.append(np.sqrt(n[ok, d]))
            rings.append(_kernel_table(np.vstack(pts), np.concatenate(vals), np.concatenate(wts),
                                       [gd, gs, gp], list(self.bandwidth), [False, False, True], self.prior_samples))
        ok = np.isfinite(h[:, TOP])
        top = _kernel_table(np.column_stack([r[ok], sz[ok]]), h[ok, TOP], np.sqrt(n[ok, TOP]), [gd, gs],
                            list(self.bandwidth[:2]), [False, False], self.prior_samples)
        self.distance_grid_, self.size_grid_, self.phi_grid_ = gd, gs, gp
        self.ring_ = np.clip(np.array(rings), 0.0, 1.0)
        self.top_ = np.clip(top, 0.0, 1.0)
        A = np.array([t["A"] for t in terms])
        sig = np.array([t["sigma"] for t in terms])
        sig[A <= 0.0] = np.nan
        self.gaussian = (BlockingModel(span=self.span).fit(np.column_stack([r, sz]), np.column_stack([A, sig]))
                         if gaussian else None)
        self.fit_summary_ = {"per_sample_ers_rmse_mean": float(np.mean([t["rmse"] for t in terms])),
                             "samples_for_sigma": int(np.isfinite(sig).sum()) if gaussian else 0,
                             "hand_blocked_directions": int(sum(int(t["hand"][:TOP].sum()) for t in terms))}
        self.provenance_ = {}
        return self

    # -- predicting ----------------------------------------------------------------------------------
    def _cell(self, r: np.ndarray, s: np.ndarray):
        """Lower table indices and weights in distance and size (clamped to the grids' edges)."""
        gd, gs = self.distance_grid_, self.size_grid_
        fd = np.interp(r, gd, np.arange(gd.size, dtype=float))
        fs = np.interp(s, gs, np.arange(gs.size, dtype=float))
        i = np.minimum(fd.astype(int), gd.size - 2)
        j = np.minimum(fs.astype(int), gs.size - 2)
        return i, j, fd - i, fs - j

    def plateau(self, distance: np.ndarray, size: np.ndarray, bearing: np.ndarray) -> np.ndarray:
        """h (n_obstacles, 17): the learned base-independent blocking of each direction (0 for the grasp
        re-check, which has none).

        Multilinear lookup of the tables: clamped in size, periodic in the angle, clamped in distance
        up to the training range and fading to 0 over :data:`PLATEAU_FADE` beyond it.
        """
        r, s, b = (np.asarray(a, dtype=float).reshape(-1) for a in (distance, size, bearing))
        out = np.zeros((r.size, N_DIRECTIONS))
        if r.size == 0 or self.ring_ is None:  # the grasp re-check: nothing learned
            return out
        i, j, t, u = (a[:, None] for a in self._cell(r, s))  # (k, 1)
        npg = self.phi_grid_.size
        fp = np.mod(AZIMUTH[None, :TOP] - b[:, None] - self.phi_grid_[0], 2 * np.pi) / (2 * np.pi / npg)  # (k, 16)
        k0 = np.floor(fp).astype(int)
        v = fp - k0
        k0 %= npg
        k1 = (k0 + 1) % npg
        ring = (np.arange(TOP) >= 8).astype(int)[None, :]
        T = self.ring_
        acc = 0.0
        for di, wi in ((0, 1 - t), (1, t)):
            for dj, wj in ((0, 1 - u), (1, u)):
                acc = acc + wi * wj * ((1 - v) * T[ring, i + di, j + dj, k0] + v * T[ring, i + di, j + dj, k1])
        out[:, :TOP] = acc
        i, j, t, u = self._cell(r, s)
        Q = self.top_
        out[:, TOP] = ((1 - t) * ((1 - u) * Q[i, j] + u * Q[i, j + 1]) + t * ((1 - u) * Q[i + 1, j] + u * Q[i + 1, j + 1]))
        fade = np.clip((self.distance_grid_[-1] + PLATEAU_FADE - r) / PLATEAU_FADE, 0.0, 1.0)
        return out * fade[:, None]

    kind = "recheck"
    counts_directions = True

    #: The CDGT_max this model's ERS is divided by where it is not its empty map's largest cell
    #: (:meth:`with_denominator`: a scene grid's, :func:`ease_of_reach.estimate.grid_cdgt_max`); None: the map's.
    denominator_: int | None = None

    @property
    def cdgt_max_empty(self) -> int:
        """CDGT_max(∅), Eq. 2's denominator (a count of directions): the largest count of the empty scene
        over the bases of the scene's grid where :meth:`with_denominator` set it, else the largest over the
        cells of the empty map the model carries."""
        return self.empty.cdgt_max_empty if self.denominator_ is None else self.denominator_

    def with_denominator(self, cdgt_max: int) -> "DirectionalModel":
        """This model with its ERS divided by ``cdgt_max`` (a count) instead of its empty map's largest
        cell: a shallow copy, sharing the empty map (and its fine map), the memo and everything read from
        them (none of which depends on the denominator), specialised from this model's base
        (:func:`~ease_of_reach.blocking.estimator.base_of`)."""
        import copy

        out = copy.copy(self)
        out.denominator_ = int(cdgt_max)
        out.specialised_from = self.specialised_from or self
        return out

    def prepare(self, scene) -> DirectionalScene:
        """``scene`` read once: the hand's sweep hits, the plateau and the Gaussians of its obstacles; a
        mesh or a point cloud is read as its boxes (:meth:`~ease_of_reach.scene.Scene.for_estimate`); by
        the model on ``scene``'s own empty map where its target, mount or table is not this one's
        (:func:`~ease_of_reach.blocking.estimator.for_scene`)."""
        own = for_scene(self, scene)
        if own is not self:
            return own.prepare(scene)
        c = np.asarray(scene.target.position, dtype=float)
        seen = scene.for_estimate()
        # with the body check nothing is learned per obstacle: the hand's sweep alone reads it, and a mesh
        # as its inflated hull (the engine's reading); without it the learned terms read the towers
        obs = scene.body_obstacles() if self.body_check else seen.obstacles
        if not obs:
            return DirectionalScene(self, scene, c, None, None, None, None)
        ring = ((self.provenance_ or {}).get("arm") or {}).get("base_ring")
        # each obstacle's region depends on it, the ring, the padding and the two heights only
        ctx_region = ("region", float(scene.base_height), float(scene.table.height))
        # each obstacle's hand sweep hits, plateau and Gaussian depend on it, the grasp point and the
        # table's height only (the model's own settings aside)
        ctx_rows = ("rows", *map(float, grasp_point(scene)), float(scene.table.height))
        try:  # the same obstacles in the same context again (a robot's loop, the viewer): the same arrays
            raw = tuple(scene.obstacles)
            key = (raw, raw if obs is scene.obstacles else tuple(obs), ctx_region, ctx_rows, tuple(c), bool(ring),
                   self.body_check, self.alternatives, self.paths)
            hash(key)
        except TypeError:  # e.g. a point cloud's arrays
            key = None
        got = None if key is None else self.memo.peek("prepared", key)
        if got is None:
            regions = None
            if ring:
                regions = stack_regions(self._per_obstacle(scene.obstacles, ctx_region, lambda todo: region_rows(
                    scene, ring, self.options["padding"], todo)))
            rows = self._per_obstacle(obs, ctx_rows, lambda todo: self._obstacle_rows(seen, todo, c))
            H = np.array([r[0] for r in rows])
            h = np.array([r[1] for r in rows])
            params = np.array([r[2] for r in rows])
            pos = np.array([o.position for o in obs], dtype=float)
            keep = ((1.0 - H[:, :TOP]) * (1.0 - h[:, :TOP])).prod(axis=0)  # (16,)
            keep_top = top_clear(H[:, TOP:]) * (1.0 - h[:, TOP]).prod()  # (TOP_BINS,)
            grasps = self._grasps(seen, c, scene)
            if grasps is None:
                side, top, per = self.empty.weighted(keep, memo=self.memo), self.empty.top, None
            else:  # the arm's body blocks some cached grasps: this scene's own grids
                side = self.empty.grid(np.tensordot(keep, grasps[:TOP], axes=1), fine=False)
                top = self.empty.grid(grasps[TOP], fine=False)
                per = grasps
            got = (pos, params, keep, keep_top, regions, side,
                   self._kernel_consts(pos, params, keep_top, regions, side, top), per, None if per is None else top,
                   {})  # the fine cells' grids, built on first use (DirectionalScene.fine)
            if key is not None:
                self.memo.put("prepared", key, got)
        return DirectionalScene(self, scene, c, *got)

    def _grasps(self, seen, c: np.ndarray, scene=None) -> np.ndarray | None:
        """(17, ny, nx) 0/1: the empty map per direction without the (cell, direction) pairs whose every
        grasp the arm's body meets at some obstacle of ``scene`` (default ``seen``, the scene as the estimate
        reads it) as the body check reads them (:meth:`~ease_of_reach.scene.Scene.body_obstacles`: a mesh
        as its inflated hull itself), and without the cells whose every home branch it meets
        (:meth:`~ease_of_reach.blocking.body.GraspBodies.masks`, ``homeless``); with :attr:`paths`, without
        the pairs the exact engine's re-plan loses among ``scene``'s own obstacles (default ``seen``'s: the
        engine checks a mesh as its hull, and refuses the towers, which overlap); None without the body
        check (:attr:`body_check`), without cached grasps for its empty map, or when nothing is blocked."""
        bodies = self.bodies()
        if bodies is None:
            return None
        cup = (float(c[0]), float(c[1]))
        # a mesh as its hull itself (the exact engine's reading), not its towers
        body = (seen if scene is None else scene).body_obstacles()
        first, every = bodies.masks(body, cup)
        dead = bodies.homeless(body, cup)  # the obstacles meet every home branch: 0, as in the engine
        lost = None
        if self.paths is not None:  # where the engine finds no path to a grasp the body check leaves
            from .paths import lost_pairs

            lost = lost_pairs(empty_key_of(self), (seen if scene is None else scene).obstacles, cup,
                              self.empty.ok.astype(bool) & ~every & ~dead[None], self.paths)
        if not first.any() and not dead.any() and (lost is None or not lost.any()):
            return None
        out = self.empty.ok * ~every * ~dead[None]
        return out if lost is None else out * ~lost

    def fine_only_blocked(self, scene, cup_xy, state: dict | None = None) -> np.ndarray | None:
        """(17, nfy, nfx) bool: the fine map's computed pairs that no cell of the map around reaches (so no
        cached grasp there is checked against the obstacles: beside a table slab 1.3 % of the pairs a fine
        map reaches, docs/BLOCKING.md) and that the exact engine's first checks lose among ``scene``'s own
        obstacles (world, the target at ``cup_xy``, m): every grasp of the direction at that fine cell in
        the empty scene (each IK branch's pre-grasp and straight approach,
        :meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches` with every branch) is met by
        them (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.approach_free`, its pre-grasp
        ``in_collision``). None without the body check, obstacles, a fine map or such a pair. The grasps
        are kept in the model's memo per fine cell; ``state`` (a prepared scene's, shared by the scenes of
        the same obstacles): the obstacles' evaluator and each pair's verdict, kept as the fine map grows."""
        empty = self.empty
        if not self.body_check or not scene.obstacles or not empty.has_fine or not self._movable(scene):
            return None
        fine = empty.fine
        if fine is None:
            return None
        _, _, reach = empty._fine_points  # the map read at the fine cells, (nfy * nfx, 17)
        known = np.ones(fine.shape[1:], dtype=bool) if empty.lazy is None else empty.lazy.known
        only = (fine > 0.5) & (reach.T.reshape(fine.shape) <= 0.0) & known[None]
        pairs = np.argwhere(only)  # (k, fiy, fix)
        if not len(pairs):
            return None
        import json

        from ..exact.evaluator import CellEvaluator
        from ..exact.records import ExactOptions

        key = empty_key_of(self)
        empty_scene = scene_from_dict(json.loads(key[0]), source="<the estimate's fine cells>")
        options = ExactOptions(**json.loads(key[1]))
        home_xy = np.asarray(empty_scene.target.position, dtype=float)
        ev, grasps = self.memo.get("fine-only", key, lambda: (CellEvaluator(empty_scene, options), {}))
        state = {} if state is None else state
        verdicts = state.setdefault("verdicts", {})
        lost = np.zeros(fine.shape, dtype=bool)
        for k, fiy, fix in pairs.tolist():
            got = verdicts.get((k, fiy, fix))
            if got is None:
                among = self._among(scene, cup_xy, state)[0]
                p = ev.base_world(float(home_xy[0] + empty.fdx[fix]), float(home_xy[1] + empty.fdy[fiy]))
                approaches = grasps.get((k, fiy, fix))
                if approaches is None:
                    approaches = grasps[(k, fiy, fix)] = ev.free_approaches(p, k, all_branches=True)
                among.set_base(p)
                got = verdicts[(k, fiy, fix)] = not any(
                    not among.checker.in_collision(c[0]) and among.approach_free(c) for c in approaches)
            lost[k, fiy, fix] = got
        return lost if lost.any() else None

    @staticmethod
    def _movable(scene) -> bool:
        """Whether ``scene``'s obstacles can be moved with the target into the frame of this model's empty
        scene (:meth:`_among`): every one has a position (a point cloud, in the world frame, has none; its
        bases keep the estimate of the cells around, as before these checks)."""
        return all(hasattr(o, "position") for o in scene.obstacles)

    def _among(self, scene, cup_xy, state: dict) -> tuple:
        """``(evaluator, shift)``: the exact engine's evaluator of the empty scene of this model's map with
        ``scene``'s own obstacles, moved with the target (world, the target at ``cup_xy``, m) by ``shift``
        (2,), m, into that scene's frame; made once and kept in ``state`` (a prepared scene's)."""
        from ..exact.evaluator import CellEvaluator

        got = state.get("among")
        if got is None:
            empty_scene, options, shift, moved = self._moved_obstacles(scene, cup_xy)
            d = empty_scene.to_dict()
            d["obstacles"] = [o.model_dump(mode="json") for o in moved]
            among = CellEvaluator(scene_from_dict(d, source="<the estimate's fine cells>"), options)
            got = state["among"] = (among, shift)
        return got

    def _moved_obstacles(self, scene, cup_xy) -> tuple:
        """``(empty scene, engine options, shift, obstacles)``: this model's empty scene and settings, and
        ``scene``'s own obstacles moved with the target (world, the target at ``cup_xy``, m) by ``shift``
        (2,), m, into that scene's frame (:meth:`_among`, :meth:`_home_tester`)."""
        import json

        from ..exact.records import ExactOptions

        key = empty_key_of(self)
        empty_scene = scene_from_dict(json.loads(key[0]), source="<the estimate's fine cells>")
        shift = np.asarray(empty_scene.target.position, dtype=float) - np.asarray(cup_xy, dtype=float)
        moved = [o.model_copy(update={"position": (float(o.position[0] + shift[0]), float(o.position[1] + shift[1]))})
                 for o in scene.obstacles]
        return empty_scene, ExactOptions(**json.loads(key[1])), shift, moved

    def _home_tester(self, scene, cup_xy, state: dict) -> tuple:
        """``(tester, shift)``: what :meth:`home_blocked` tests with, :meth:`_among`'s evaluator or, where that
        is not made yet, the exact engine's evaluator of this model's empty scene (made once for the model)
        with ``scene``'s own obstacles' probes (made as that evaluator makes them: the same verdicts), for a
        tenth of the cost (an evaluator a scene: 12-14 ms of a moved obstacle's placement)."""
        from ..arm.collision import env_objects
        from ..exact.evaluator import CellEvaluator

        got = state.get("among") or state.get("home tester")
        if got is not None:
            return got
        empty_scene, options, shift, moved = self._moved_obstacles(scene, cup_xy)
        base, lock = self.memo.get("home evaluator", empty_key_of(self),
                                   lambda: (CellEvaluator(empty_scene, options), threading.Lock()))
        with_them = empty_scene.model_copy(update={"obstacles": moved})
        probes = [base.rechecker.probe([o]) for o in env_objects(with_them, options.padding) if o.kind == "obstacle"]
        got = state["home tester"] = (_HomeTester(base, probes, lock), shift)
        return got

    def home_blocked(self, scene, cup_xy, p_xy: np.ndarray, state: dict | None = None) -> np.ndarray | None:
        """(n,) bool: the world bases ``p_xy`` (n, 2), m (the target at ``cup_xy``), at which the exact
        engine's home test (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.home`) finds no home:
        no IK branch of the home pose there, or ``scene``'s own obstacles meet every one (each branch
        checked at the base itself, :meth:`~ease_of_reach.arm.recheck.Recheck.blocked` on the engine's
        padded obstacles: coal's verdict). The engine makes every direction there ``in_collision``; the
        estimate reads the cells around between them, whose homes may be free (:meth:`_grasps` checks
        the homes at the cells alone). The table and the target are not checked (a branch only they meet
        counts as free), so a base called blocked is one the engine finds blocked. A base is tested only
        where some obstacle's padded box comes within the reach of the home's spheres at that box's
        heights (:meth:`_home_reach`); elsewhere no obstacle can meet its home (and a base not tested
        keeps its estimate: that choice never makes a 0). None without the body check or obstacles, or
        with a point cloud among them (:meth:`_movable`). ``state``: a prepared scene's
        (the evaluator, the reach and each base's verdict, kept)."""
        if not self.body_check or not scene.obstacles or not self._movable(scene):
            return None
        p = np.ascontiguousarray(p_xy, dtype=float).reshape(-1, 2)
        state = {} if state is None else state
        batches = state.setdefault("home batches", {})  # the same bases again (a placement's next round)
        whole = p.tobytes()
        got = batches.get(whole)
        if got is not None:
            return got.copy()
        verdicts = state.setdefault("homes", {})
        dead_at = state.setdefault("home dead", [])  # the bases tested blocked, their coordinates' bits
        if getattr(_HOME_BOUND, "depth", 0):
            # within home_bounds: a base is blocked only where it was tested blocked, untested bases free
            # (the same as reading each base's verdict: the bits of its coordinates are its key's bytes),
            # kept by batch until another base is tested blocked
            bounds = state.setdefault("home bound batches", {})
            got = bounds.get(whole)
            if got is not None and got[0] == len(dead_at):
                return got[1].copy()
            out = np.zeros(len(p), dtype=bool)
            if dead_at:
                bits = p.view(np.int64)
                out = (bits[:, None, :] == np.array(dead_at, dtype=np.int64)[None]).all(axis=2).any(axis=1)
            if len(bounds) >= self.HOME_BATCHES:
                bounds.pop(next(iter(bounds)))
            bounds[whole] = (len(dead_at), out)
            return out.copy()
        keys = [row.tobytes() for row in p]
        todo = [i for i, k in enumerate(keys) if k not in verdicts]
        if todo:
            state.setdefault("homes tested", []).extend(keys[i] for i in todo)  # for a placement's rescoring
            among, shift = self._home_tester(scene, cup_xy, state)
            reach = state.get("home_reach")
            if reach is None:
                with getattr(among, "lock", contextlib.nullcontext()):
                    reach = state["home_reach"] = self._home_reach(among)
            P = p[todo] + shift  # in the evaluator's frame
            near = np.zeros(len(todo), dtype=bool)
            z = float(among.scene.base_height)
            rho, z_lo, z_hi = reach
            m = self.HOME_REACH_MARGIN
            for probe in among.obstacle_probes:
                level = (z_lo - m <= probe.hi[2] - z) & (z_hi + m >= probe.lo[2] - z)  # spheres at its heights
                if not level.any():
                    continue
                gap = np.maximum(np.maximum(probe.lo[:2] - P, P - probe.hi[:2]), 0.0)
                near |= np.hypot(gap[:, 0], gap[:, 1]) <= float(rho[level].max()) + m
            dead = np.zeros(len(todo), dtype=bool)
            idx = np.flatnonzero(near)
            if len(idx):
                with getattr(among, "lock", contextlib.nullcontext()):
                    dead[idx] = self._homes_met(among, P[idx])
            for i, v in zip(todo, dead.tolist()):
                verdicts[keys[i]] = v
                if v:
                    dead_at.append(p[i].view(np.int64).copy())
        out = np.array([verdicts[k] for k in keys], dtype=bool)
        if len(batches) >= self.HOME_BATCHES:
            batches.pop(next(iter(batches)))
        batches[whole] = out
        return out.copy()

    #: Batches of bases whose :meth:`home_blocked` answers a prepared scene keeps whole (the placement
    #: reads its lattice and the robust score's eight nodes again every round).
    HOME_BATCHES = 16

    #: Added to the home's reach (m, horizontally and in height) in :meth:`home_blocked`'s choice of the
    #: bases to test.
    HOME_REACH_MARGIN = 0.05

    @staticmethod
    def _home_reach(ev) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rho, z_lo, z_hi)`` (N,) each, m: for every sphere of the arm's cover at every IK branch of
        the home at four bases around the target of ``ev`` (an exact evaluator), how far it reaches
        horizontally from the arm base and its lowest and highest point above the arm base. The home
        pose is one pose in the base frame turned toward the target, so for an arm whose first joint
        turns about the base's vertical its branches are the same at every base, turned about it: an
        obstacle's padded box farther from a base than every sphere at its heights reaches (plus
        :data:`HOME_REACH_MARGIN`) meets no home branch there."""
        from ..arm.recheck import place

        c = np.asarray(ev.p_grasp_world[:2], dtype=float)
        z = float(ev.scene.base_height)
        P = np.array([[c[0] + 0.4 * np.cos(a), c[1] + 0.4 * np.sin(a), z] for a in np.arange(4) * np.pi / 2])
        q, ok = ev.home_configurations(P)
        r = np.asarray(ev.cover.radius, dtype=float)
        rho, z_lo, z_hi = [np.zeros(0)], [np.zeros(0)], [np.zeros(0)]
        for i in range(len(P)):
            Q = q[i][ok[i]]
            if len(Q):
                C, _, _ = place(ev.cover, Q, np.zeros((len(Q), 2)), 0.0)  # base-relative
                rho.append((np.hypot(C[..., 0], C[..., 1]) + r).ravel())
                z_lo.append((C[..., 2] - r).ravel())
                z_hi.append((C[..., 2] + r).ravel())
        return np.concatenate(rho), np.concatenate(z_lo), np.concatenate(z_hi)

    def _homes_met(self, ev, P: np.ndarray) -> np.ndarray:
        """(n,) bool: at each base of ``P`` (n, 2), m, in ``ev``'s frame (an exact evaluator with the
        obstacles), no IK branch of the home, or its obstacles meet every ``ok`` branch."""
        from ..arm.recheck import CONFIGURATIONS, Motions

        z = float(ev.scene.base_height)
        Q, base_of = self._home_branches(ev, np.column_stack([P, np.full(len(P), z)]))
        free = np.zeros(len(P), dtype=bool)
        # each base's first ok branch, then the others only where it is met (most bases: one test)
        first = np.r_[True, base_of[1:] != base_of[:-1]] if len(base_of) else np.zeros(0, dtype=bool)
        for tier in (first, ~first):
            sel = np.flatnonzero(tier & ~free[base_of])
            if not len(sel):
                continue
            motions = Motions(np.ascontiguousarray(Q[sel]), np.arange(len(sel), dtype=np.int64),
                              np.ascontiguousarray(P[base_of[sel]]), z)
            hit = ev.rechecker.blocked(ev.obstacle_probes, motions, CONFIGURATIONS)
            free[base_of[sel[~hit]]] = True
        return ~free

    def _home_branches(self, ev, P3: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(Q (k, dof), base_of (k,))``: the ``ok`` IK branches of the home at the bases ``P3`` (n, 3), m,
        in ``ev``'s frame (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.home_configurations`, each
        base's in their order), and each one's base. A base's branches depend on it and this model's
        geometry alone, not on the obstacles, so they are kept in the model's memo by the base: a placement
        with an obstacle moved (the viewer's drag) reads the same bases again (5,400 solves: 0.24 s)."""
        keys = [row.tobytes() for row in P3]
        branches = [self.memo.peek("home branches", k) for k in keys]
        todo = [i for i, b in enumerate(branches) if b is None]
        if todo:
            q, ok = ev.home_configurations(P3[todo])
            for j, i in enumerate(todo):
                b = np.ascontiguousarray(q[j][ok[j]])
                b.flags.writeable = False
                branches[i] = b
                self.memo.put("home branches", keys[i], b)
        dof = len(ev.home_q)
        counts = np.array([len(b) for b in branches], dtype=np.int64)
        Q = np.concatenate(branches) if int(counts.sum()) else np.zeros((0, dof))
        return Q.reshape(-1, dof), np.repeat(np.arange(len(P3)), counts)

    #: What :meth:`fit` reports about the fit (``ers train`` writes it into the provenance); None: loaded.
    fit_summary_: dict | None = None
    #: Whether the arm's body is checked at the empty scene's cached grasps (the grasp re-check; a model
    #: file with a ``body`` section); False: the model without it (its learned plateau and Gaussians).
    body_check: bool = False
    #: With :attr:`body_check`: whether the other IK branches count where the first-tier grasps are
    #: blocked (:func:`~ease_of_reach.blocking.body.alternative_grasps`; ``body.alternatives``).
    alternatives: bool = False
    #: With :attr:`body_check`: the exact engine's re-plan at the pairs the body check counts
    #: (:class:`~ease_of_reach.blocking.paths.PathCheck`; ``body.paths``), or None (the default: no plan).
    paths = None

    def bodies(self):
        """The arm's spheres at this model's empty-scene grasps (:class:`~ease_of_reach.blocking.body.GraspBodies`),
        built once; None without the body check or where the empty scene's records cannot be had."""
        if not self.body_check:
            return None
        return self.memo.get("bodies", "grasps", lambda: body_of(self))

    def _kernel_consts(self, pos, params, keep_top, regions, side: CupGrid, top: CupGrid) -> Consts:
        """The arrays of :func:`~ease_of_reach.arm.kernels.directional_count` for a prepared scene."""
        f = np.float64
        if regions is None:
            A, lo, hi, box = np.zeros((0, 1, 2)), np.zeros((0, 1)), np.zeros((0, 1)), np.zeros((0, 2, 2))
        else:
            A, lo, hi, box = regions
        return Consts((keep_top, f), (pos, f), (params, f), (A, f), (lo, f), (hi, f), (box, f), (side._E, f),
                      (top._E, f))

    def _per_obstacle(self, obstacles, ctx: tuple, compute) -> list:
        """``compute(obstacles)`` (a list, one entry per obstacle) for the obstacles not seen before in
        context ``ctx``, the others from this model's cache: a scene in which one obstacle moved (the
        viewer, a robot's loop) recomputes only that one's. ``compute`` must give each obstacle's entry
        from that obstacle alone (elementwise over the batch), so cached and fresh ones are the same
        numbers whichever obstacles are computed together."""
        rows = [self.memo.peek("obstacle", (o, ctx)) for o in obstacles]  # None: not kept (or a point cloud's arrays)
        todo = [i for i, r in enumerate(rows) if r is None]
        if todo:
            for i, row in zip(todo, compute([obstacles[i] for i in todo])):
                rows[i] = row
                self.memo.put("obstacle", (obstacles[i], ctx), row)
        return rows

    def _obstacle_rows(self, seen, obstacles, c: np.ndarray) -> list:
        """Per obstacle: (its hand sweep hits (16 + TOP_BINS,), plateau h (17,), Gaussian [A, σ])."""
        pos = np.array([o.position for o in obstacles], dtype=float)
        orel = pos - c
        dist = np.hypot(orel[:, 0], orel[:, 1])
        size = np.array([obstacle_size(o) for o in obstacles], dtype=float)
        H = hand_blocked(seen, self.options["padding"], sweep=self.sweep_, obstacles=obstacles)
        h = self.plateau(dist, size, np.arctan2(orel[:, 1], orel[:, 0]))
        if self.gaussian is None:  # no Gaussian part (the arm's body checked): A = 0
            params = np.column_stack([np.zeros(len(obstacles)), np.ones(len(obstacles))])
        else:
            params = self.gaussian.predict(np.column_stack([dist, size]))
        return [(H[i], h[i], params[i]) for i in range(len(obstacles))]

    def ers_at(self, scene, p_xy: np.ndarray) -> np.ndarray:
        """ERS_est at world base positions ``p_xy`` (n, 2), m: the estimated count of directions over
        :attr:`cdgt_max_empty`; ``scene`` plain or prepared (:meth:`prepare`)."""
        s = prepared(self, scene)
        if s.estimator is not self:  # prepared on the scene's own empty map
            return s.estimator.ers_at(s, p_xy)
        return self._survival(s, p_xy, per_direction=False) / self.cdgt_max_empty

    def direction_survival(self, scene, p_xy: np.ndarray) -> np.ndarray:
        """(n, 17): the estimated chance that each approach direction is feasible at each base ``p_xy``
        (m), in :func:`~ease_of_reach.grasps.approach_directions` order; their sum over the directions
        is the estimated CDGT (``ers_at`` × CDGT_max). Which grasp to try first, from the estimate alone.
        ``scene`` plain or prepared (:meth:`prepare`)."""
        s = prepared(self, scene)
        if s.estimator is not self:  # prepared on the scene's own empty map
            return s.estimator.direction_survival(s, p_xy)
        return self._survival(s, p_xy, per_direction=True)

    def _survival(self, s: DirectionalScene, p_xy: np.ndarray, per_direction: bool) -> np.ndarray:
        p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
        out = self._survival_of(s, p, per_direction)
        void = no_base(s.scene, self.void_, p)  # under a table slab or where the home meets it, as in the exact map
        if void is not None:
            out = out * ~void.reshape((-1,) + (1,) * (out.ndim - 1))
        if s.positions is not None and self.body_check and self.empty.has_fine and not self.empty.at_cells(p - s.cup_xy):
            # between the cells the cells' homes are read; the home at the base itself, as the engine tests it
            live = np.flatnonzero(out > 0 if out.ndim == 1 else (out > 0).any(axis=1))
            if len(live):
                lazy = {} if s.lazy is None else s.lazy
                dead = self.home_blocked(s.scene, s.cup_xy, p[live], lazy.setdefault("fine-only", {}))
                if dead is not None and dead.any():
                    out = out.copy()
                    out[live[dead]] = 0.0
        return out

    def _survival_of(self, s: DirectionalScene, p: np.ndarray, per_direction: bool) -> np.ndarray:
        rel = p - s.cup_xy
        # between the map's cells, the fine map's reading (DirectionalEmpty); at them, the map's own (the same)
        fine = self.empty.has_fine and not self.empty.at_cells(rel)
        if fine:
            self.empty.cover(rel)  # a fine map computed where it is read: these cells now
        if s.positions is None:
            if per_direction:
                return (self.empty.read if fine else self.empty).at(rel)
            return (self.empty.fine_total if fine else self.empty.total).at(rel)
        side, top, kernel = s.fine() if fine else (s.side, self.empty.top if s.top is None else s.top, s.kernel)
        if not per_direction and kernel is not None:
            g = side  # the count alone, compiled (the code below is its twin)
            out = directional_count(kernel, p, s.cup_xy, len(g.dx), len(g.dy), float(g.dx[0]), float(g.dy[0]),
                                    float(g._sx), float(g._sy))
            if out is not None:
                return out
        w_top = s.keep_top[top_bin(np.arctan2(rel[:, 1], rel[:, 0]))]  # (n,)
        dx = p[:, 0, None] - s.positions[None, :, 0]
        dy = p[:, 1, None] - s.positions[None, :, 1]
        r2 = dx * dx + dy * dy
        g = np.clip(s.params[:, 0] * np.exp(-r2 / (2.0 * s.params[:, 1] ** 2)), 0.0, 1.0)
        body = (1.0 - g).prod(axis=1)  # (n,)
        if s.base_regions is not None:
            body = body * ~blocked(s.base_regions, p)  # the base link stands in an obstacle
        if not per_direction:  # the count alone: two interpolated channels (side, top), not seventeen
            where = side.locate(rel)  # the side and top grids share the same cells
            return (side.at(rel, where) + top.at(rel, where) * w_top) * body
        per = s.grasps(fine)
        out = (per if per is not None else self.empty.read if fine else self.empty).at(rel)  # (n, 17)
        out[:, :TOP] *= s.keep[None, :]
        out[:, TOP] *= w_top
        return out * body[:, None]

    # -- other empty maps ------------------------------------------------------------------------------
    @property
    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """The empty map's cup-relative cell centres (dx, dy), m."""
        return self.empty.dx, self.empty.dy

    @property
    def engine_options(self) -> dict:
        """The exact engine's padding, standoff and approach_step (m) the model was built with."""
        return dict(self.options)

    @classmethod
    def assemble(cls, *, options: dict, empty: DirectionalEmpty, sweep: HandSweep, n_samples: int, provenance: dict,
                 body_check: bool, alternatives: bool = False, plateau: dict | None = None,
                 gaussian: BlockingModel | None = None, span: float = DEFAULT_SPAN,
                 bandwidth: tuple = DEFAULT_BANDWIDTH, prior_samples: float = DEFAULT_PRIOR_SAMPLES,
                 empty_scene_key: tuple | None = None, void=None, specialised_from=None,
                 fit_summary: dict | None = None, paths=None) -> "DirectionalModel":
        """A model from its parts, a new object with an empty :attr:`memo`: ``options`` (m), the empty map,
        the hand's sweeps, the training sample count and provenance, whether the arm's body is checked
        (and the other IK branches, and ``paths``: the engine's re-plan,
        :class:`~ease_of_reach.blocking.paths.PathCheck` or None); without the body check its learned ``plateau`` (``{"distance_grid",
        "size_grid", "phi_grid", "ring", "top"}``) and ``gaussian`` part; ``empty_scene_key``, ``void``,
        ``specialised_from``: as :meth:`on_own_empty` sets them; ``fit_summary``: what :meth:`fit` reports
        (``ers train``'s provenance)."""
        m = cls(span=span, bandwidth=bandwidth, prior_samples=prior_samples)
        m.options = {k: float(options[k]) for k in ("padding", "standoff", "approach_step")}
        m.empty, m.sweep_, m.gaussian = empty, sweep, gaussian
        m.n_samples_, m.provenance_ = int(n_samples), dict(provenance)
        m.body_check, m.alternatives = bool(body_check), bool(body_check and alternatives)
        m.paths = paths if m.body_check else None
        if plateau is None or m.body_check:
            m.distance_grid_ = m.size_grid_ = m.phi_grid_ = m.ring_ = m.top_ = None
        else:
            m.distance_grid_, m.size_grid_, m.phi_grid_ = plateau["distance_grid"], plateau["size_grid"], plateau["phi_grid"]
            m.ring_, m.top_ = plateau["ring"], plateau["top"]
        m.empty_scene_key, m.void_, m.specialised_from = empty_scene_key, void, specialised_from
        m.fit_summary_ = fit_summary
        return m

    def _parts(self) -> dict:
        """What :meth:`assemble` takes to build this model again."""
        plateau = None if self.ring_ is None else {"distance_grid": self.distance_grid_, "size_grid": self.size_grid_,
                                                   "phi_grid": self.phi_grid_, "ring": self.ring_, "top": self.top_}
        return {"options": self.options, "empty": self.empty, "sweep": self.sweep_, "n_samples": self.n_samples_,
                "provenance": self.provenance_, "body_check": self.body_check, "alternatives": self.alternatives,
                "plateau": plateau, "gaussian": self.gaussian, "span": self.span, "bandwidth": self.bandwidth,
                "prior_samples": self.prior_samples, "empty_scene_key": self.empty_scene_key, "void": self.void_,
                "specialised_from": self.specialised_from, "fit_summary": self.fit_summary_, "paths": self.paths}

    def with_empty(self, empty: DirectionalEmpty) -> "DirectionalModel":
        """A new model: this one with the empty map ``empty`` of the same geometry (e.g. with or without its
        fine map, :meth:`DirectionalEmpty.on_cells`)."""
        return type(self).assemble(**{**self._parts(), "empty": empty})

    def with_paths(self, paths) -> "DirectionalModel":
        """A new model: this one with the engine's re-plan ``paths`` (a
        :class:`~ease_of_reach.blocking.paths.PathCheck`, or None: none); a model without the body check
        has none."""
        return type(self).assemble(**{**self._parts(), "paths": paths})

    def on_own_empty(self, own: OwnEmpty) -> "DirectionalModel":
        """A new model on a scene's own exact empty map ``own``: its map, read between its cells from the
        fine map ``own.fine`` computes; the arm's body checked at that empty scene's own cached grasps; and
        for another target the hand's sweep to that target's own contact stop, as the engine's approach."""
        empty = DirectionalEmpty(own.dx, own.dy, own.ok, own.cdgt_max_empty, own.fill, own.fine)
        sweep = self.sweep_ if own.sweep_target is None else urdf_sweep(
            self.options["standoff"], self.options["approach_step"], own.arm, own.sweep_target)
        return type(self).assemble(**{**self._parts(), "empty": empty, "sweep": sweep, "empty_scene_key": own.key,
                                      "void": own.void, "specialised_from": self})

    # -- files ---------------------------------------------------------------------------------------
    centre = "obstacle"  # the Gaussian part's centre (for provenance printing)

    def to_dict(self, provenance: dict | None = None) -> dict:
        prov = self.provenance_ if provenance is None else provenance
        return {
            "format": FORMAT, "version": VERSION, "n_samples": int(self.n_samples_),
            "options": dict(self.options),
            "empty": {"dx": self.empty.dx.tolist(), "dy": self.empty.dy.tolist(),
                      "ok": self.empty.ok.astype(int).tolist(), "cdgt_max_empty": self.empty.cdgt_max_empty,
                      # a fine map still to be computed (another target's, estimate.with_own_empty) is not
                      # computed to be written
                      **({} if self.empty._fine is None or self.empty.lazy is not None else
                         {"fine": {"ratio": self.empty.ratio, "bits": pack_fine(self.empty._fine[0])}})},
            **({} if self.ring_ is None else {"plateau": {
                "distance_grid": self.distance_grid_.tolist(), "size_grid": self.size_grid_.tolist(),
                "phi_grid": self.phi_grid_.tolist(), "bandwidth": list(self.bandwidth),
                "prior_samples": self.prior_samples, "ring": self.ring_.tolist(), "top": self.top_.tolist()}}),
            "hand": {"xy": self.sweep_.xy.tolist(), "z": self.sweep_.z.tolist(),
                     "column": self.sweep_.column.tolist()},
            **({} if self.gaussian is None else {"gaussian": self.gaussian.to_dict(provenance={})}),
            **({"body": {"alternatives": bool(self.alternatives),
                         **({} if self.paths is None else {"paths": self.paths.to_dict()})}} if self.body_check else {}),
            "provenance": jsonable(dict(prov or {})),
        }

    def save(self, path, provenance: dict | None = None) -> Path:
        """Write the model as JSON, atomically."""
        if provenance is not None:
            self.provenance_ = dict(provenance)
        atomic_write_text(Path(path), json.dumps(self.to_dict(), allow_nan=False) + "\n")
        return Path(path)

    @classmethod
    def from_dict(cls, d: dict, source: str = "<model>") -> "DirectionalModel":
        """Validate and load the JSON form (:class:`DirectionalFile`); errors are one-line
        :class:`ErsError` naming source and field."""
        f = validate(DirectionalFile, d, source)
        gaussian = None if f.gaussian is None else BlockingModel._from_file(f.gaussian)
        fine = f.empty.fine or {}
        empty = DirectionalEmpty(f.empty.dx, f.empty.dy, f.empty.ok, f.empty.cdgt_max_empty,
                                 fine=fine.get("ok"), ratio=fine.get("ratio", FINE_RATIO))
        body = f.body is not None  # the grasp re-check: nothing learned (a version-1 file's plateau is not read)
        learned = {} if body else {
            "plateau": {k: getattr(f.plateau, k) for k in ("distance_grid", "size_grid", "phi_grid", "ring", "top")},
            "bandwidth": tuple(float(b) for b in f.plateau.bandwidth), "prior_samples": float(f.plateau.prior_samples)}
        return cls.assemble(options=f.options.model_dump(), empty=empty, sweep=f.hand.sweep, n_samples=f.n_samples,
                            provenance=dict(f.provenance), body_check=body,
                            alternatives=body and f.body.checks_alternatives, gaussian=gaussian,
                            paths=f.body.path_check if body else None,
                            span=DEFAULT_SPAN if gaussian is None else gaussian.span, **learned)

    @classmethod
    def load(cls, path) -> "DirectionalModel":
        """Read a model file written by :meth:`save`."""
        return cls.from_dict(read_json(path), source=str(Path(path)))


def _training_sweep(options: dict, arm: str | None, target: dict | None) -> HandSweep:
    """The hand's sweep of arm ``arm`` for the engine ``options`` (standoff, approach_step, m), stopping at
    a dataset's cup ``target`` (None: the training cup, the sweep a model file carries)."""
    from .hand import sweep_target_key

    key = None
    if target is not None:
        key = sweep_target_key(scene_from_dict(training_scene_dict(arm=arm, target=target)))
    return urdf_sweep(float(options["standoff"]), float(options["approach_step"]), arm, key)


class _HomeTester:
    """The exact engine's evaluator of a model's empty scene (``base``) with another scene's obstacle probes:
    what :meth:`DirectionalModel.home_blocked` reads of an evaluator of that scene (its scene's base height,
    its probes, its re-check, the home's IK and the arm's cover), without building one."""

    def __init__(self, base, probes: list, lock):
        self.base, self.obstacle_probes, self.lock = base, probes, lock  # (one test at a time on the shared base)
        self.scene, self.rechecker, self.cover, self.home_q = base.scene, base.rechecker, base.cover, base.home_q
        self.p_grasp_world = base.p_grasp_world

    def home_configurations(self, p_bases_world: np.ndarray):
        return self.base.home_configurations(p_bases_world)


def empty_key_of(model: "DirectionalModel") -> tuple:
    """The exact engine's empty-map key (the empty scene's JSON, the engine settings' JSON) of the scene
    ``model``'s empty map is of: its own (:attr:`DirectionalModel.empty_scene_key`, a scene's own target
    or mount), else the default scene's of its arm, grid and dataset cup."""
    if model.empty_scene_key is not None:
        return model.empty_scene_key
    return model.memo.get("empty key", 0, lambda: _default_empty_key(model))  # (a YAML read: 20 ms)


def _default_empty_key(model: "DirectionalModel") -> tuple:
    """:func:`empty_key_of` of a model on the default scene of its arm, grid and dataset cup."""
    from ..exact.empty import empty_scene_for
    from ..scene import load_default_scene

    dx = model.empty.dx
    arm = ((model.provenance_ or {}).get("arm") or {}).get("name")
    base = load_default_scene().with_arm(arm)
    target = (model.provenance_ or {}).get("target")  # a dataset's own, narrower cup
    if target is not None:
        base = scene_from_dict({**base.to_dict(), "target": dict(target)})
    scene = empty_scene_for(base, len(dx), round(float(dx[1] - dx[0]), 9))
    return (json.dumps(scene.to_dict(), sort_keys=True),
            json.dumps({k: float(v) for k, v in model.options.items()}, sort_keys=True))


def body_of(model: "DirectionalModel", alternatives: bool | None = None):
    """The :class:`~ease_of_reach.blocking.body.GraspBodies` of ``model``'s empty map: the exact engine's
    records of the empty scene the map is of (a model specialised to a scene's own target or mount,
    :func:`~ease_of_reach.estimate.with_own_empty`: that scene's; else the default scene's, whose records
    ship with the package for the shipped arms), read from the empty-map cache or computed once. None
    where that scene's grid is not the model's (a model trained on another grid). ``alternatives``: with
    the other IK branches as the second tier (:func:`~ease_of_reach.blocking.body.alternative_grasps`;
    None: as the model says, :attr:`DirectionalModel.alternatives`)."""
    import os

    from ..exact.empty import empty_scene_records
    from .body import GraspBodies, alternative_grasps, home_grasps, top_roll_grasps

    key = empty_key_of(model)
    dx, dy = model.empty.dx, model.empty.dy
    scene = scene_from_dict(json.loads(key[0]), source="<empty scene>")
    x, y = scene.grid_xy()
    cup = tuple(float(v) for v in scene.target.position)
    if len(x) != len(dx) or len(y) != len(dy) or not (np.allclose(x - cup[0], dx, atol=1e-9)
                                                      and np.allclose(y - cup[1], dy, atol=1e-9)):
        return None
    recs = empty_scene_records(key[0], key[1], True)
    from ..exact.records import ExactOptions

    options = ExactOptions(**json.loads(key[1]))
    rolls = top_roll_grasps(scene, options, recs, progress=True)
    if alternatives is None:
        alternatives = bool(model.alternatives)
    others = (alternative_grasps(scene, options, recs, rolls, progress=True, workers=os.cpu_count() or 1)
              if alternatives else None)
    return GraspBodies(scene.arm.name, recs, x, y, cup, scene.base_height, scene.table.height,
                       model.options["padding"], rolls, others, home_grasps(scene, options, recs))


# -- the model file ----------------------------------------------------------------------------------
class EngineOptions(BaseModel):
    """``options``: the exact engine's settings the model was learned with (m)."""

    model_config = SECTION_CONFIG

    padding: Number
    standoff: Number
    approach_step: Number

    @field_validator("padding", "standoff")
    @classmethod
    def _non_negative(cls, v):
        return at_least(v, 0.0, " m")

    @field_validator("approach_step")
    @classmethod
    def _positive(cls, v):
        return at_least(v, 0.0, " m", strict=True)


class EmptySection(BaseModel):
    """``empty``: the exact empty map per direction (:class:`DirectionalEmpty`)."""

    model_config = SECTION_CONFIG

    dx: Array1
    dy: Array1
    ok: Array3
    cdgt_max_empty: Integer

    @field_validator("dx", "dy")
    @classmethod
    def _cells(cls, v):
        return increasing(v, uniform=True)

    @field_validator("ok")
    @classmethod
    def _ok(cls, v, info: ValidationInfo):
        dx, dy = info.data.get("dx"), info.data.get("dy")
        if dx is not None and dy is not None:
            shaped(v, (N_DIRECTIONS, dy.size, dx.size), "directions, dy, dx")
        if not np.all((v == 0) | (v == 1)):
            raise invalid("must hold 0 or 1 only")
        return v

    @field_validator("cdgt_max_empty")
    @classmethod
    def _cmax(cls, v, info: ValidationInfo):
        at_least(v, 1)
        ok = info.data.get("ok")
        if ok is not None and v != int(ok.sum(axis=0).max()):
            raise invalid(f"is {v}, not the empty map's largest count, {int(ok.sum(axis=0).max())}")
        return v

    #: the same empty scene's exact map on cells ``ratio`` times finer (:func:`fine_cells`), read between
    #: the cells (:class:`DirectionalEmpty`): ``{"ratio": 5, "bits": base64 of numpy's packbits of the
    #: (17, ny * ratio, nx * ratio) 0/1 array, C order}``; optional (without it the map is read
    #: bilinearly between its cells)
    fine: dict | None = None

    @field_validator("fine")
    @classmethod
    def _fine(cls, v, info: ValidationInfo):
        if v is None:
            return None
        if set(v) != {"ratio", "bits"}:
            raise invalid(f"must have the keys ratio and bits (got {sorted(v)})")
        ratio = v["ratio"]
        if not isinstance(ratio, int) or isinstance(ratio, bool) or ratio < 3 or ratio % 2 == 0:
            raise invalid(f"ratio must be an odd whole number of at least 3 (got {ratio!r})")
        ok, dx, dy = info.data.get("ok"), info.data.get("dx"), info.data.get("dy")
        if ok is None or dx is None or dy is None:
            return None
        return {"ratio": ratio, "ok": unpack_fine(v["bits"], (N_DIRECTIONS, dy.size * ratio, dx.size * ratio), ok, ratio)}


class PlateauSection(BaseModel):
    """``plateau``: the learned base-independent blocking h, tabulated (fractions)."""

    model_config = SECTION_CONFIG

    distance_grid: Array1
    size_grid: Array1
    phi_grid: Array1
    bandwidth: Array1
    prior_samples: Number = 0.0
    ring: Array4
    top: Array2

    @field_validator("distance_grid", "size_grid")
    @classmethod
    def _grids(cls, v):
        return increasing(v)

    @field_validator("phi_grid")
    @classmethod
    def _angles(cls, v):
        increasing(v, uniform=True)
        if not (np.isclose(v[0], -np.pi) and np.isclose(v[1] - v[0], 2 * np.pi / v.size)):
            raise invalid("must cover [-π, π) evenly, from -π")
        return v

    @field_validator("bandwidth")
    @classmethod
    def _bandwidth(cls, v):
        if v.shape != (3,) or np.any(v <= 0):
            raise invalid("must be 3 positive numbers (m, m, rad)")
        return v

    @field_validator("prior_samples")
    @classmethod
    def _prior(cls, v):
        return at_least(v, 0.0)

    @field_validator("ring", "top")
    @classmethod
    def _tables(cls, v, info: ValidationInfo):
        grids = [info.data.get(k) for k in ("distance_grid", "size_grid", "phi_grid")]
        if all(g is not None for g in grids):
            gd, gs, gp = grids
            if info.field_name == "ring":
                shaped(v, (2, gd.size, gs.size, gp.size), "rings, distance_grid, size_grid, phi_grid")
            else:
                shaped(v, (gd.size, gs.size), "distance_grid, size_grid")
        return fractions(v)


class HandSection(BaseModel):
    """``hand``: the hand's sweeps (:class:`~ease_of_reach.blocking.hand.HandSweep`), m."""

    model_config = SECTION_CONFIG

    xy: Array2
    z: Array1
    column: Array1
    _sweep: HandSweep = PrivateAttr()

    @field_validator("column")
    @classmethod
    def _columns(cls, v):
        if np.any(v != np.round(v)) or np.any((v < 0) | (v >= TOP + TOP_BINS)):
            raise invalid(f"must hold integers in [0, {TOP + TOP_BINS})")
        return v

    @model_validator(mode="after")
    def _as_sweep(self):
        try:
            self._sweep = HandSweep(self.xy, self.z, self.column.astype(np.int64))
        except ValueError as e:
            raise invalid(str(e)) from None
        return self

    @property
    def sweep(self) -> HandSweep:
        """The sweeps, ready for :func:`~ease_of_reach.blocking.hand.hand_blocked`."""
        return self._sweep


class PathsSection(BaseModel):
    """``body.paths``: the exact engine's re-plan where the body check counts a direction
    (:class:`~ease_of_reach.blocking.paths.PathCheck`): ``iterations``, RRT-Connect's budget of one
    query (at least 1), ``seed``, the engine's seed (at least 0)."""

    model_config = SECTION_CONFIG

    iterations: Integer = 1500
    seed: Integer = 0

    @field_validator("iterations")
    @classmethod
    def _budget(cls, v):
        return at_least(v, 1)

    @field_validator("seed")
    @classmethod
    def _seed(cls, v):
        return at_least(v, 0)


class BodySection(BaseModel):
    """``body``: the arm's body checked at the empty scene's cached grasps (:mod:`~ease_of_reach.blocking.body`):
    ``alternatives``, whether the other IK branches are checked too where the first-tier grasps are
    blocked (:func:`~ease_of_reach.blocking.body.alternative_grasps`). A version-1 file has instead the
    learned chances ``rescue`` and (optional) ``alternative``, 17 fractions each: validated, not read
    (``alternative`` present: the other branches are checked). ``paths`` (optional): the exact engine's
    re-plan at the pairs the body check counts (:class:`PathsSection`, :mod:`~ease_of_reach.blocking.paths`)."""

    model_config = SECTION_CONFIG

    alternatives: StrictBool | None = None
    rescue: Array1 | None = None
    alternative: Array1 | None = None
    paths: PathsSection | None = None

    @field_validator("rescue", "alternative")
    @classmethod
    def _chances(cls, v):
        if v is None:
            return v
        if v.shape != (N_DIRECTIONS,):
            raise invalid(f"must hold {N_DIRECTIONS} numbers, one per approach direction")
        return fractions(v)

    @model_validator(mode="after")
    def _one_form(self):
        if self.alternatives is None and self.rescue is None:
            raise invalid("needs alternatives (true or false)")
        if self.alternatives is not None and (self.rescue is not None or self.alternative is not None):
            raise invalid("has alternatives and a version-1 file's learned chances (rescue, alternative): keep alternatives")
        return self

    @property
    def checks_alternatives(self) -> bool:
        """Whether the other IK branches are checked."""
        return bool(self.alternatives) if self.alternatives is not None else self.alternative is not None

    @property
    def path_check(self):
        """``paths`` as a :class:`~ease_of_reach.blocking.paths.PathCheck`, or None."""
        from .paths import PathCheck

        return None if self.paths is None else PathCheck(self.paths.iterations, self.paths.seed)


class ObstacleCentredGaussians(BlockingFile):
    """``gaussian``: the Gaussian part, a blocking model's file whose Gaussians are centred on the obstacle."""

    @field_validator("centre")
    @classmethod
    def _on_the_obstacle(cls, v):
        if v != "obstacle":
            raise invalid(f"must be 'obstacle' (the per-direction model's Gaussians are centred on it), not {v!r}")
        return v


class DirectionalFile(ModelFile):
    """The model file of :class:`DirectionalModel` (the module's docstring), validated."""

    FORMAT: ClassVar[str] = FORMAT
    VERSION: ClassVar[int] = VERSION
    WHAT: ClassVar[str] = "a per-direction model"

    options: EngineOptions
    empty: EmptySection
    hand: HandSection
    body: BodySection | None = None  # none: the model without the body check, whose learned parts follow
    plateau: PlateauSection | None = Field(default=None, validate_default=True)
    gaussian: ObstacleCentredGaussians | None = None

    @field_validator("version")
    @classmethod
    def _version(cls, v):
        return version_field(v, VERSIONS)

    @field_validator("plateau", "gaussian")
    @classmethod
    def _learned_parts(cls, v, info: ValidationInfo):
        if "body" not in info.data:  # the body section is wrong itself: its error is the one to say
            return v
        body = info.data["body"]
        if v is None and body is None and info.field_name == "plateau":
            raise invalid("field required (a model without a body section needs its learned plateau)")
        if v is not None and body is not None and info.data.get("version") == 2:
            raise invalid(f"a grasp re-check (a body section) has no learned {info.field_name}")
        return v
