"""The real-time estimate of the ERS map from the scene's obstacles, without the exact engine.

Two estimators behind one interface (:class:`~ease_of_reach.blocking.estimator.Estimator`), chosen by
the model file (:func:`load_model` tells them apart by their ``format``):

* **the grasp re-check** (kind ``recheck``; :class:`~ease_of_reach.blocking.directional.DirectionalModel`,
  the shipped default, ``data/models/<arm>.json``): counts, like the exact map, the approach directions
  each obstacle leaves at each base, by re-checking the exact engine's cached empty-scene grasps (their
  pre-grasp, approach steps, other IK branches and home) and the hand's sweep against each obstacle
  with the engine's own collision geometry; no motion planning (docs/BLOCKING.md).
* **the paper's Eq. 4** (:class:`Eq4Estimator`: a :class:`~ease_of_reach.blocking.model.BlockingModel`,
  ``data/models/<arm>-eq4.json``, with its empty map): ERS_est(p) = max(0, ERS(p, ∅) − Σ_i B(p, c, o_i)), ``ERS(p, ∅)``
  the exact empty-scene map shipped with the package (or one given), read at any base position by
  bilinear interpolation in cup-relative coordinates (zero beyond the map, where the arm cannot
  reach), each obstacle's B the learned Gaussian (height A and width σ from the obstacle's distance to
  the cup and its size: the larger horizontal edge of a box, the diameter of a cylinder,
  :attr:`Obstacle.size_m`).

An estimator reads a scene once (``prepare``) and then any number of base positions: a caller that
evaluates one scene many times (the placement's robust score) passes the prepared scene.
Everything is vectorised NumPy: a 20 x 20 map with 8 obstacles takes a few hundred microseconds, a
200 x 200 one some tens of milliseconds (``benchmarks/bench_estimate.py``). Note that
``ease_of_reach.estimate`` is this module's :func:`estimate` function (the package exports it);
import names from the module with ``from ease_of_reach.estimate import ...``. Lengths are metres.
"""

from __future__ import annotations

import atexit
import time
import weakref
from contextlib import contextmanager
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

import numpy as np

from .blocking.estimator import (OWN_EMPTIES, SNAP, CupGrid, Estimator, Memo, OwnEmpty, PreparedScene, base_of,
                                 for_scene, grid_shift, own_geometry, prepared, register_specialiser)
from .blocking.footprint import base_regions, blocked
from .blocking.model import BlockingModel
from .blocking.slab import no_base
from .blocking.training_scene import BASE_ABOVE_TABLE, TARGET
from .errors import ErsError
from .fileio import read_json
from .grid import ErsMap
from .target_maps import TargetMaps, combine
from .memo import cached

#: The files an arm's trained models ship as, in ``data/models``: ``{arm}.json`` (the grasp re-check, the
#: default), ``{arm}-eq4.json`` (the paper's Eq. 4) and ``{arm}-empty-map.json`` (Eq. 4's empty map).
MODEL_KINDS = {"recheck": "{arm}.json", "eq4": "{arm}-eq4.json", "empty": "{arm}-empty-map.json"}
#: The words ``--model`` takes for a shipped model: each estimator's kind, and ``directional``, the grasp
#: re-check's former name (scripts written before keep working).
MODEL_WORDS = {"recheck": "recheck", "directional": "recheck", "eq4": "eq4"}


@cached("estimate._models_dir", 1, "the folder of the shipped models (a path, looked up once: a fifth of a "
        "millisecond, each estimate's)")
def _models_dir() -> Path:
    return Path(str(files("ease_of_reach") / "data" / "models"))


def data_path(name: str) -> Path:
    """Path of a file shipped in ``ease_of_reach/data/models``."""
    return _models_dir() / name


def shipped_model_path(arm: str | None = None, kind: str = "recheck") -> Path:
    """Where the shipped ``kind`` (``recheck``, ``eq4`` or ``empty``; or a word of :data:`MODEL_WORDS`)
    model of arm ``arm`` (a name or arm file; None: the default arm) is, whether or not it exists."""
    from .arm.catalog import describe_arm

    return data_path(MODEL_KINDS[MODEL_WORDS.get(kind, kind)].format(arm=describe_arm(arm).name))


def shipped_models(arm: str | None = None) -> list[str]:
    """The kinds of model that ship for arm ``arm`` (``recheck``, ``eq4``)."""
    return [k for k in ("recheck", "eq4") if shipped_model_path(arm, k).is_file()]


@cached("estimate._load_model", 8, "an estimator per model file path (its empty map, fine map and memo: MBs)")
def _load_model(path: str) -> Estimator:
    """The estimator of a model file of either kind, told apart by its ``format``; Eq. 4 on the shipped
    empty map of the arm the model was trained for."""
    from .blocking.directional import FORMAT as DIRECTIONAL, DirectionalModel

    d = read_json(path)
    if isinstance(d, dict) and d.get("format") == DIRECTIONAL:
        return DirectionalModel.from_dict(d, source=str(path))
    gaussian = BlockingModel.from_dict(d, source=str(path))  # its errors name what is wrong
    try:
        empty = default_empty(model_arm(gaussian)["name"])
    except ErsError:
        empty = None  # an arm file shipped with no map: the scene's arm gives it (estimator())
    return Eq4Estimator(gaussian, empty)


def load_model(path: str | Path | None = None, arm: str | None = None) -> Estimator:
    """The estimator of the model file at ``path`` (default: the shipped grasp re-check of arm
    ``arm``, a name or arm file, None: the default arm; ``recheck`` or ``eq4`` (:data:`MODEL_WORDS`), where
    no such file is, the shipped model of that kind), cached per path: a
    :class:`~ease_of_reach.blocking.directional.DirectionalModel`, or an :class:`Eq4Estimator` on its
    arm's shipped empty map. No model shipped for the arm: an :class:`ErsError` that says how to train one."""
    kind = "recheck"
    if path is not None and str(path) in MODEL_WORDS and not Path(path).exists():
        kind, path = MODEL_WORDS[str(path)], None
    if path is None:
        p = shipped_model_path(arm, kind)
        if not p.is_file():
            raise no_model_error(arm, kind)
        path = p
    return _load_model(str(Path(path)))


def no_model_error(arm: str | None, kind: str = "recheck") -> ErsError:
    """The error of an arm (a name or arm file) no ``kind`` model ships for: the commands that train
    one, written for this arm (its file's path where it is not a shipped arm)."""
    import os

    from .arm.catalog import describe_arm, shipped_arms_dir

    d = describe_arm(arm)
    if d.source.resolve().parent == shipped_arms_dir().resolve():
        given, where = d.name, ""
    else:
        rel = os.path.relpath(d.source)
        given, where = (rel if not rel.startswith("..") else os.fspath(d.source)), f" ({d.source})"
    out = f"{d.name}-eq4.json" if kind == "eq4" else f"{d.name}.json"
    how = " --kind eq4" if kind == "eq4" else ""
    return ErsError(f"--model: no {'Eq. 4' if kind == 'eq4' else 'trained'} model ships for the arm {d.name!r}{where}; "
                    f"train one: `ers dataset --arm {given} --samples 100 --out {d.name}-data && ers train "
                    f"{d.name}-data{how} --out {out}`, then give it with --model {out} (docs/ARMS.md)")


def model_arm(model) -> dict:
    """The arm (``{"name", "urdf_sha256"}``) a model was trained for, from its provenance; a model file
    with no ``arm`` in its provenance is the JACO's (the default arm, the only one such files were trained for)."""
    from .arm.catalog import DEFAULT_ARM

    arm = (model.provenance_ or {}).get("arm")
    arm = arm if isinstance(arm, dict) else {}
    name = arm.get("name") if isinstance(arm.get("name"), str) else DEFAULT_ARM
    sha = arm.get("urdf_sha256") if isinstance(arm.get("urdf_sha256"), str) else None
    ident = arm.get("identity_sha256") if isinstance(arm.get("identity_sha256"), str) else None
    return {"name": name, "urdf_sha256": sha, "identity_sha256": ident}


def check_model_arm(model, scene) -> None:
    """An :class:`ErsError` unless ``model`` was trained for the scene's arm: the same name, and the
    same URDF and arm file where the model records their hashes."""
    from .arm.catalog import describe_arm

    arm = describe_arm(scene.arm.name)
    mine = model_arm(model)
    if (mine["name"] != arm.name or mine["urdf_sha256"] not in (None, arm.urdf_sha256)
            or mine["identity_sha256"] not in (None, arm.identity_sha256)):
        what = "another version (URDF or arm file) of " if mine["name"] == arm.name else ""
        raise ErsError(f"--model: the model was trained for {what}the arm {mine['name']!r}, the scene's arm is "
                       f"{arm.name!r} ({arm.source}); use a model trained for it (docs/ARMS.md)")


@cached("estimate._directions", 1, "the approach directions' unit vectors for Eq. 4 (17, 3)")
def _directions() -> np.ndarray:
    from .grasps import approach_directions

    d = approach_directions()
    d.flags.writeable = False
    return d


class EmptyMap(CupGrid):
    """ERS of the empty scene at any base position: bilinear interpolation of an exact empty map."""

    def __init__(self, ers_map: ErsMap, cup_xy: tuple[float, float] = (0.0, 0.0), fill: np.ndarray | None = None):
        """``ers_map``: an exact empty-scene map whose cup was at ``cup_xy`` (m); ``fill``: as
        :class:`~ease_of_reach.blocking.estimator.CupGrid`'s (the cells under a table slab)."""
        self.map = ers_map
        self.ers = np.asarray(ers_map.ers, dtype=float)
        self.cdgt_max_empty = ers_map.cdgt_max_empty
        if len(ers_map.x) < 2 or len(ers_map.y) < 2:
            raise ErsError("empty map: needs at least 2 x 2 cells to interpolate")
        super().__init__(np.asarray(ers_map.x, dtype=float) - cup_xy[0], np.asarray(ers_map.y, dtype=float) - cup_xy[1],
                         self.ers, fill)  # at(rel_xy): ERS(p, ∅) at cup-relative positions (n, 2), m; 0 outside the map

    @classmethod
    def load(cls, path: str | Path | None = None) -> "EmptyMap":
        """From a ``map.json`` of an empty scene (default: the default arm's shipped one)."""
        p = Path(path) if path is not None else shipped_model_path(None, "empty")
        m = ErsMap.load(p)
        cup = tuple(m.meta.get("scene", {}).get("target", {}).get("position", (0.0, 0.0)))
        return cls(m, cup)


@cached("estimate.default_empty", 4, "Eq. 4's empty-scene map per arm (20 x 20 cells)")
def default_empty(arm: str | None = None) -> EmptyMap:
    """The empty-scene map Eq. 4 subtracts from, for arm ``arm`` (a name or arm file; None: the
    default arm): the shipped ``<arm>-empty-map.json``, else the exact engine's empty-scene records of
    the default grid (shipped with the package, or in the user cache once computed)."""
    p = shipped_model_path(arm, "empty")
    if p.is_file():
        return EmptyMap.load(p)
    from .exact.cache import find_empty
    from .exact.records import OK, ExactOptions
    from .grid import ers_from_cdgt
    from .scene import load_default_scene

    scene = load_default_scene().with_arm(arm).empty()
    recs = find_empty(scene, ExactOptions(), 0)
    if recs is None:
        raise ErsError(f"arm {scene.arm.name or 'jaco'}: the paper's Eq. 4 needs the exact map of the empty default "
                       f"scene: compute it once with `ers exact default --arm {arm} --out DIR` (it is then cached)")
    x, y = scene.grid_xy()
    cdgt = np.array([[sum(r.status == OK for r in recs[(ix, iy)]) for ix in range(len(x))] for iy in range(len(y))])
    cmax = int(cdgt.max())
    m = ErsMap(kind="exact", x=x, y=y, ers=ers_from_cdgt(cdgt, cmax), cdgt=cdgt, cdgt_max_empty=cmax)
    return EmptyMap(m, tuple(scene.target.position))


def obstacle_features(scene) -> list[tuple[tuple[float, float], float, float]]:
    """``(position_xy, distance to the cup, size)`` of every obstacle (m): the blocking model's input."""
    c = np.asarray(scene.target.position, dtype=float)
    out = []
    for o in scene.obstacles:
        pos = (float(o.position[0]), float(o.position[1]))
        out.append((pos, float(np.hypot(pos[0] - c[0], pos[1] - c[1])), float(o.size_m)))
    return out


@dataclass(frozen=True, eq=False)
class Eq4Scene(PreparedScene):
    """A scene read by an :class:`Eq4Estimator`: its obstacles' Gaussians (centres (k, 2), m, and
    [A, σ] (k, 2)), None without obstacles."""

    centres: np.ndarray | None
    params: np.ndarray | None
    #: where the arm's base ring stands in an obstacle (:func:`~ease_of_reach.blocking.footprint.base_regions`)
    base_regions: list | None = None


class Eq4Estimator:
    """The paper's Eq. 4 as an estimator: ERS(p, ∅) − Σ_i B(p, c, o_i), clipped at 0, with its empty map."""

    kind = "eq4"
    counts_directions = False

    def __init__(self, gaussian: BlockingModel, empty: EmptyMap | None, void=None, specialised_from=None):
        """``gaussian``: the learned Gaussians (a model file of format ``blocking_model``);
        ``empty``: the exact empty-scene map the Gaussians are subtracted from (None: not known yet,
        :func:`estimator` gives it the scene's arm's). ``void``, ``specialised_from``: an estimator on a
        scene's own empty map (:meth:`on_own_empty`): where the arm's home meets a table slab's edge
        (:class:`~ease_of_reach.blocking.slab.SlabVoid`), and the estimator it was built from."""
        self.gaussian = gaussian
        self.empty = empty
        self.cdgt_max_empty = empty.cdgt_max_empty if empty is not None else None
        self.centre = gaussian.centre
        self.n_samples_ = gaussian.n_samples_
        self.provenance_ = gaussian.provenance_
        self.void_ = void
        self.specialised_from = specialised_from
        self.memo = Memo({"own": OWN_EMPTIES}, name="eq4 estimator")

    @property
    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """The empty map's cup-relative cell centres (m); without one, the training grid's (provenance)."""
        if self.empty is not None:
            return self.empty.dx, self.empty.dy
        grid = (self.provenance_ or {}).get("grid") or {}  # e.g. the training cup does not fit this arm's hand
        n, sp = int(grid.get("cells", 20)), float(grid.get("spacing", 0.1))
        d = (np.arange(n, dtype=float) - (n - 1) / 2.0) * sp
        return d, d

    @property
    def engine_options(self) -> dict:
        """The engine's padding, standoff and approach_step (m) the training samples were computed with."""
        from .exact.records import ExactOptions

        planner = (self.provenance_ or {}).get("planner") or {}
        return {k: float(planner.get(k, getattr(ExactOptions, k))) for k in ("padding", "standoff", "approach_step")}

    def on_own_empty(self, own: OwnEmpty) -> "Eq4Estimator":
        """Eq. 4 with the same Gaussians on a scene's own exact empty map ``own``."""
        from .grid import ers_from_cdgt

        cdgt = own.ok.sum(axis=0).astype(int)
        x, y = np.asarray(own.dx) + own.cup_xy[0], np.asarray(own.dy) + own.cup_xy[1]
        m = ErsMap(kind="exact", x=x, y=y, ers=ers_from_cdgt(cdgt, own.cdgt_max_empty), cdgt=cdgt,
                   cdgt_max_empty=own.cdgt_max_empty)
        return Eq4Estimator(self.gaussian, EmptyMap(m, own.cup_xy, own.fill), void=own.void, specialised_from=self)

    def __repr__(self) -> str:
        return f"Eq4Estimator({self.gaussian!r})"

    def prepare(self, scene) -> Eq4Scene:
        """``scene`` read once: each obstacle's Gaussian (centre, A, σ); a mesh is read as its bounding box,
        a point cloud as its boxes (:meth:`~ease_of_reach.scene.Scene.for_estimate`); by the estimator on ``scene``'s
        own empty map where its target, mount or table is not this one's (:func:`~ease_of_reach.blocking.estimator.for_scene`)."""
        own = for_scene(self, scene)
        if own is not self:
            return own.prepare(scene)
        c = np.asarray(scene.target.position, dtype=float)
        feats = obstacle_features(scene.for_estimate(towers=False))
        if not feats:
            return Eq4Scene(self, scene, c, None, None)
        prov = self.provenance_ or {}
        regions = base_regions(scene, (prov.get("arm") or {}).get("base_ring"),
                               float((prov.get("planner") or {}).get("padding", 0.01)))
        return Eq4Scene(self, scene, c, *self.gaussian.gaussians(c, feats), regions)

    def ers_at(self, scene, p_xy: np.ndarray) -> np.ndarray:
        """ERS_est at world base positions ``p_xy`` (n, 2), m; ``scene`` plain or prepared (:meth:`prepare`)."""
        s = prepared(self, scene)
        if s.estimator is not self:  # prepared on the scene's own empty map
            return s.estimator.ers_at(s, p_xy)
        p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
        e = self.empty.at(p - s.cup_xy)
        if s.centres is not None:
            e = e - self.gaussian.blocking_at(p, s.centres, s.params)
        if s.base_regions is not None:
            e = e * ~blocked(s.base_regions, p)  # the base link stands in an obstacle
        void = no_base(s.scene, self.void_, p)  # under a table slab or where the home meets it, as in the exact map
        if void is not None:
            e = e * ~void
        return np.maximum(e, 0.0)

    def direction_survival(self, scene, p_xy: np.ndarray) -> None:
        """None: Eq. 4 has no per-direction terms."""
        return None


@cached("estimate._own_empty_records", 16, "a scene's own exact empty map (17, n, n) per scene and engine options")
def _own_empty_records(scene_json: str, options_json: str, progress: bool) -> tuple[np.ndarray, int]:
    """ok (17, n, n) and CDGT_max of an empty scene's exact map (from the cache, or computed and cached)."""
    import json

    from .exact.empty import empty_scene_records
    from .scene import scene_from_dict

    recs = empty_scene_records(scene_json, options_json, progress)
    scene = scene_from_dict(json.loads(scene_json), source="<empty scene>")
    ok = _ok_of(recs, scene.grid.cells)
    return ok, int(ok.sum(axis=0).max())


def _ok_of(recs: dict, n: int) -> np.ndarray:
    """(17, n, n) 0/1: which directions the engine's records per cell (``{(ix, iy): rows}``) reach."""
    from .exact.records import OK

    ok = np.zeros((17, n, n))
    for (ix, iy), rows in recs.items():
        for r in rows:
            ok[r.direction, iy, ix] = r.status == OK
    return ok


def own_fine_empty(empty_scene, ok: np.ndarray, options_json: str, void=None, progress: bool = True,
                   strict: bool = False, quarter: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """``(fine, fill)``: the exact map of ``empty_scene`` (an empty scene, its grid centred on its target;
    its map ``ok`` (17, n, n)) on cells :data:`~ease_of_reach.blocking.directional.FINE_RATIO` times
    finer, (17, n * ratio, n * ratio) 0/1 (from the empty-map cache, or computed and kept there: about
    1-2 minutes for the JACO on two cores), and its cells' ``fill`` beside a table slab (the bases of
    :func:`~ease_of_reach.blocking.slab.no_base` with ``void``, the slab's :class:`~ease_of_reach.blocking.slab.SlabVoid`).
    At the map's own cells it is ``ok`` (the same engine at the same bases: checked on the JACO's mixed
    scenes, where they agree everywhere; should the planner's time budget ever make them differ, the map's
    cells win; with ``strict`` a ValueError). With ``quarter``, a scene that :func:`turns_alike` is
    computed on one quadrant and turned for the others (:func:`fine_map_scene_for`: a quarter of the
    time)."""
    import json

    from .blocking.directional import FINE_RATIO, fine_cells
    from .blocking.estimator import fill_from_nearest
    from .blocking.slab import no_base
    from .exact.empty import _empty_scene_records

    n, spacing = empty_scene.grid.cells, empty_scene.grid.spacing
    computed, turned = fine_map_scene_for(empty_scene, ok, quarter)
    # not kept in memory as records: a 100 x 100 map's are tens of MB, and only the 0/1 map is read
    fine = _ok_of(_empty_scene_records(json.dumps(computed.to_dict(), sort_keys=True), options_json, progress),
                  computed.grid.cells)
    if turned:
        fine = turned_quadrant(fine)
    at = FINE_RATIO * np.arange(n) + FINE_RATIO // 2
    differ = int((fine[:, at[:, None], at[None, :]] != ok).sum())
    if differ and strict:
        raise ValueError(f"the fine map differs from the map at {differ} (direction, cell) pairs of its cells")
    fine[:, at[:, None], at[None, :]] = ok
    d = fine_cells((np.arange(n, dtype=float) - (n - 1) / 2.0) * spacing)
    cx, cy = empty_scene.target.position
    X, Y = np.meshgrid(d + cx, d + cy)
    dead = no_base(empty_scene, void, np.column_stack([X.ravel(), Y.ravel()]))
    return fine, None if dead is None else fill_from_nearest(dead.reshape(X.shape))


def fine_bound(ok: np.ndarray, ratio: int) -> np.ndarray:
    """(17, n * ratio, n * ratio): a guess at an upper bound of the fine map of a map ``ok`` (17, n, n) on its
    fine cells (:func:`~ease_of_reach.blocking.directional.fine_cells`): each direction's largest value over
    the 2 x 2 cells of the map around each fine cell (0 beyond the map), then over the 5 x 5 fine cells
    about it (two fine cells, 4 cm on the default grid, each way), and ``ok`` itself at the map's own
    cells. **Not a bound beside a table slab**: with the arm base 0.2 m below the table top (the first
    held-out family's heldout12) the whole fine maps of its two targets hold 25 and 133 (cell, direction)
    pairs beyond it, some of a direction no cell of the map reaches, so no widening makes it one, and
    there :class:`LazyFineMap` bounds with the screen. On a table plane it held on every whole fine map
    measured (:data:`PLANE_BOUND_HELD`), and :class:`LazyFineMap` starts from it."""
    ok = np.asarray(ok, dtype=float)
    n = ok.shape[1]
    P = np.zeros((ok.shape[0], n + 2, n + 2))
    P[:, 1:-1, 1:-1] = ok
    f = np.arange(n * ratio)
    lo = np.floor((f - ratio // 2) / ratio).astype(int) + 1  # the map's cell at or below each fine cell
    out = np.zeros((ok.shape[0], n * ratio, n * ratio))
    for a in (0, 1):
        for b in (0, 1):
            np.maximum(out, P[:, (lo + a)[:, None], (lo + b)[None, :]], out=out)
    out = window_max(out, 2)
    at = ratio * np.arange(n) + ratio // 2
    out[:, at[:, None], at[None, :]] = ok
    return out


def window_max(a: np.ndarray, half: int) -> np.ndarray:
    """(k, m, n): each entry of ``a`` (k, m, n) replaced by the largest of the (2 half + 1)² entries about
    it in its (m, n) plane, 0 beyond the plane's edge (scipy's ``maximum_filter`` with ``size=(1, w, w)``,
    ``mode="constant"``, ``cval=0``: the same numbers; NumPy alone, so that a placement does not import
    ``scipy.ndimage``, a quarter of a second)."""
    k, m, n = a.shape
    w = 2 * half + 1
    p = np.zeros((k, m + 2 * half, n + 2 * half), dtype=a.dtype)
    p[:, half:half + m, half:half + n] = a
    rows = p[:, :, 0:n].copy()
    for j in range(1, w):
        np.maximum(rows, p[:, :, j:j + n], out=rows)
    out = rows[:, 0:m].copy()
    for i in range(1, w):
        np.maximum(out, rows[:, i:i + m], out=out)
    return out


#: The whole fine maps of a table plane against which :func:`fine_bound` was checked, and the (cell,
#: direction) pairs each held beyond it: none (the JACO's and the Panda's default cup, shipped; the JACO's
#: bottle, mug and box of ``benchmarks/scenes/targets/*/val01.yaml``). Beside a table slab it does not
#: hold (the same JACO families' ``below10`` and ``below20``: 194 and 195 pairs; heldout12's targets 25 and
#: 133), so there :class:`LazyFineMap` bounds by the screen.
PLANE_BOUND_HELD = {"jaco default cup": 0, "panda default cup": 0, "jaco bottle": 0, "jaco mug": 0, "jaco box": 0}


#: Seconds between two saves of a lazy fine map's cells (:meth:`LazyFineMap._save`): each save reads the
#: cache's file and writes it again compressed (about 10 ms for the 100 x 100 fine map).
FINE_SAVE_EVERY = 2.0
#: The lazy fine maps with cells not yet saved, saved when this process exits.
_UNSAVED: "weakref.WeakSet[LazyFineMap]" = weakref.WeakSet()


@atexit.register
def _save_unsaved() -> None:
    for lazy in list(_UNSAVED):
        try:
            lazy.flush()
        except Exception:  # an exit with the cache unwritable: the cells are computed again next time
            pass


class LazyFineMap:
    """The fine map of an empty scene (:func:`own_fine_empty`'s) computed by the exact engine only at the
    fine cells where it is read, and cached (the empty-map cache folder, ``fine-part-<key>-v3.npz``).

    ``values`` (17, n * ratio, n * ratio) holds the engine's 0/1 at the cells computed (:attr:`known`, the
    map's own cells among them) and an upper bound elsewhere: the screen's (:meth:`screen`: the directions
    whose pre-grasp an IK branch reaches collision-free with the target in the open hand,
    :meth:`~ease_of_reach.exact.evaluator.CellEvaluator.reach_directions`; the engine reaches no other)
    where a cell is screened, and where it is not yet, beside a table slab every direction (:attr:`sound`:
    a bound by construction, where the 2 x 2 cells' :func:`fine_bound` did not hold) and on a table plane
    :func:`fine_bound` (which held there on every whole fine map measured, and needs about a third of the
    screens: the placement of the Panda's first bottle 25 CPU-s, not 71). Every estimate read from it
    is monotone in it, so a reading at uncomputed cells is an upper bound of the one the whole fine map
    gives. :meth:`cover` computes the cells a reading needs (what
    :class:`~ease_of_reach.blocking.directional.DirectionalEmpty` asks before each reading between its
    cells); inside :meth:`bounds` it computes nothing (the placement's first pass: it then screens and
    computes the cells of the bases it chooses until their scores are the engine's,
    :func:`ease_of_reach.placement.place`). :meth:`screen` tightens the bound where a reading needs it at
    a fifth of the engine's cost a cell on the JACO, half on the Panda. At a cell the engine evaluates
    only the directions the screen allows (the others are 0), the screen first where a cell was not
    screened. Where the scene
    :func:`turns_alike`, a cell is computed on its quadrant x > 0, y > 0 and gives its three quarter
    turns. Called (no arguments) it is the ``fine`` source of a ``DirectionalEmpty``: ``(values, fill)``.
    Lengths are metres."""

    def __init__(self, empty_scene, ok: np.ndarray, options_json: str, void=None, progress: bool = True,
                 quarter: bool = True, source=None, reach_source=None):
        """``empty_scene``, ``ok`` (17, n, n), ``options_json``, ``void``, ``progress``, ``quarter``: as
        :func:`own_fine_empty`'s. ``source`` (tests): a function of the computed scene's cells (k, 2) (ix,
        iy) that gives their 0/1 (17, k) instead of the engine (nothing is then cached), and
        ``reach_source`` the same for :meth:`screen`'s bound (with ``source`` and no ``reach_source``,
        :meth:`screen` tightens nothing). Nothing is read or computed until the map is first read."""
        import threading

        self._args = (empty_scene, ok, options_json, void, progress, quarter, source, reach_source)
        self._ready = False
        self._bounds = threading.local()  # per thread: the viewer's reading is not a placement's bounds
        self.computed_cells = 0  # fine cells (of the computed scene) this process computed
        self.screened_cells = 0  # fine cells (of the computed scene) this process screened (:meth:`screen`)
        self.screen_seconds = 0.0  # wall time of those screens, s
        self.compute_seconds = 0.0  # wall time of the cells this process computed (with their screens), s
        self.rounds = FineRounds()  # the rounds of screens and computations this process ran, for their lines
        self._cell_tasks = None  # the computed scene's cells worth evaluating (:meth:`_compute`)
        self._dirty, self._saved_at = False, float("-inf")  # cells not yet in the cache; the last save's time
        self._held = None  # the executor a placement's rounds share (:meth:`workers_held`), or None

    def _setup(self) -> None:
        if self._ready:
            return
        self._ready = True
        empty_scene, ok, options_json, void, progress, quarter, source, reach_source = self._args
        import json

        from .blocking.directional import FINE_RATIO, fine_cells
        from .blocking.estimator import fill_from_nearest
        from .blocking.slab import no_base
        from .exact.cache import grid_offset_of

        self.ratio = FINE_RATIO
        n, spacing = empty_scene.grid.cells, empty_scene.grid.spacing
        self.nf = n * self.ratio
        self.ok = np.asarray(ok, dtype=float)
        self.computed, self.turned = fine_map_scene_for(empty_scene, ok, quarter)
        self.options_json, self.progress, self.source, self.reach_source = options_json, progress, source, reach_source
        centred = (np.arange(n, dtype=float) - (n - 1) / 2.0) * spacing
        ox, oy = grid_offset_of(empty_scene)  # (0, 0) but for a grid shifted through a scene's cells
        self.dxf, self.dyf = fine_cells(centred + ox), fine_cells(centred + oy)  # cup-relative
        # beside a table slab a bound that holds (:attr:`sound`): every direction at every fine cell until the
        # screen of a cell (:meth:`screen`, and first at each cell :meth:`_compute` computes) says which the
        # engine may reach; on a table plane :func:`fine_bound`, which held on every whole fine map of a table
        # plane measured (:data:`PLANE_BOUND_HELD`) and costs the placement a third of the screens; with a
        # test's ``source`` and no ``reach_source``, nothing to screen with: :func:`fine_bound`
        self.can_screen = source is None or reach_source is not None
        self.sound = self.can_screen and bool(empty_scene.table_is_slab)
        self.values = np.ones((17, self.nf, self.nf)) if self.sound else fine_bound(ok, self.ratio)
        at = self.ratio * np.arange(n) + self.ratio // 2
        self.values[:, at[:, None], at[None, :]] = self.ok
        self._bound = self.values.copy()  # the bound before any cell is screened or computed
        h = self.nf // 2
        # the computed scene's bound: which directions the engine evaluates at a cell (the others are 0)
        self.part_bound = (self.values[:, h:, h:] if self.turned else self.values).copy()
        at = self.ratio * np.arange(n) + self.ratio // 2
        self.coarse = np.zeros((self.nf, self.nf), dtype=bool)
        self.coarse[at[:, None], at[None, :]] = True
        m = self.computed.grid.cells
        self.part = np.zeros((17, m, m))
        self.part_known = np.zeros((m, m), dtype=bool)
        self.part_reach = np.ones((17, m, m))  # :meth:`screen`'s bound of the computed scene's cells (1: none)
        self.reach_known = np.zeros((m, m), dtype=bool)
        self.known = self.coarse.copy()
        cx, cy = empty_scene.target.position
        X, Y = np.meshgrid(self.dxf + cx, self.dyf + cy)
        dead = no_base(empty_scene, void, np.column_stack([X.ravel(), Y.ravel()]))
        self.fill = None if dead is None else fill_from_nearest(dead.reshape(X.shape))
        self._key = None
        if source is None:
            from .exact.cache import empty_key, find_empty
            from .exact.records import ExactOptions

            options = ExactOptions(**json.loads(options_json))
            self._key = empty_key(self.computed, options, 0)
            whole = find_empty(self.computed, options, 0)  # computed whole before (ers train, an older run)
            if whole is not None:
                self.part, self.part_known[:] = _ok_of(whole, m), True
            else:
                self._load()
            self._spread()

    def __call__(self) -> tuple[np.ndarray, np.ndarray | None]:
        self._setup()
        return self.values, self.fill

    @property
    def complete(self) -> bool:
        """Whether every fine cell is computed."""
        self._setup()
        return bool(self.known.all())

    def _path(self):
        from .fileio import default_cache_dir

        return default_cache_dir() / f"fine-part-{self._key}-v3.npz"

    def _load(self) -> None:
        from .fileio import load_checked_npz

        for other in list(_UNSAVED):  # this process's other maps of the scene: what they hold back first
            if other is not self and other._key == self._key:
                other.flush()
        z = load_checked_npz(self._path())
        try:
            if z is not None and str(z["key"]) == self._key and z["ok"].shape == self.part.shape:
                known = np.asarray(z["known"], dtype=bool)
                self.part[:, known] = np.asarray(z["ok"], dtype=float)[:, known]
                self.part_known |= known
                if "reach_known" in z and z["reach"].shape == self.part_reach.shape:  # not in older files
                    rk = np.asarray(z["reach_known"], dtype=bool)
                    self.part_reach[:, rk] = np.asarray(z["reach"], dtype=float)[:, rk]
                    self.reach_known |= rk
        except (KeyError, ValueError, TypeError):
            pass  # a foreign or damaged file: a cache miss

    def _save(self, now: bool = False) -> None:
        """Keep the cells computed and screened so far in the cache (with another process's there): at
        once with ``now``, else at most every :data:`FINE_SAVE_EVERY` s (a placement runs up to a hundred
        rounds of a few cells each; its end, :meth:`flush`, and this process's exit save the rest)."""
        from .exact.cache import write_cache_npz

        if self._key is None:
            return
        if not now and time.monotonic() - self._saved_at < FINE_SAVE_EVERY:
            self._dirty = True
            _UNSAVED.add(self)
            return
        # unmarked before the others are flushed: another map of the same key that holds cells back writes
        # its own first, and its save reads this one's as on disk, without flushing this one again
        self._dirty = False
        _UNSAVED.discard(self)
        try:
            self._load()  # another process's cells too, and this process's other maps of the scene
            write_cache_npz(self._path(), key=np.array(self._key), ok=self.part.astype(np.uint8),
                            known=self.part_known, reach=self.part_reach.astype(np.uint8),
                            reach_known=self.reach_known)
        except BaseException:
            self._dirty = True  # still held back: the next save, or the exit's, writes it
            _UNSAVED.add(self)
            raise
        self._saved_at = time.monotonic()

    def flush(self) -> None:
        """Save what :meth:`_save` has held back (nothing if nothing is)."""
        if self._dirty:
            self._save(now=True)

    @contextmanager
    def workers_held(self):
        """Within (a placement's rounds, :func:`~ease_of_reach.placement.exact_picks`): the rounds of
        :data:`HELD_ROUND` bases or more run on the local worker processes this process left running idle
        (:func:`~ease_of_reach.exact.executor.kept_workers`: a new target's own empty map leaves them), all
        through one executor, so that each worker builds its evaluator once, not once a round; nothing
        where none is running (the rounds then run as :func:`fine_round_workers` says)."""
        from .exact.executor import Executor, kept_workers

        self._setup()
        n = kept_workers() if self._held is None and self.source is None else 0
        if n <= 1:
            yield self
            return
        ex = self._held = Executor(n, keep_workers=True)
        try:
            yield self
        finally:
            self._held = None
            ex.close()

    def _round_executor(self, n_tasks: int, here: int):
        """The executor of a round of ``n_tasks`` bases: the placement's held one (:meth:`workers_held`)
        from :data:`HELD_ROUND` bases, else :func:`fine_round_workers`' (``here``: its threshold)."""
        from .exact.engine import own_executor

        if self._held is not None and n_tasks >= HELD_ROUND:
            return own_executor(self._held, self._held.workers)
        return own_executor(None, fine_round_workers(n_tasks, here))

    def _spread(self) -> None:
        """:attr:`values` and :attr:`known` from the computed scene's cells (turned where it turns alike);
        the map's own cells keep ``ok`` (the map's cells win, as in :func:`own_fine_empty`)."""
        def spread(a):
            return turned_quadrant(a) if self.turned else a

        full = spread(self.part)
        known = spread(np.broadcast_to(self.part_known, self.part.shape).astype(float))[0] > 0.5
        new = known & ~self.coarse
        self.values[:, new] = full[:, new]
        self.known |= new
        if self.reach_known.any():  # screened, not computed: the bound and the screen's, the lower
            reach = spread(self.part_reach)
            sc = (spread(np.broadcast_to(self.reach_known, self.part.shape).astype(float))[0] > 0.5) & ~self.known
            self.values[:, sc] = np.minimum(self._bound[:, sc], reach[:, sc])

    def cells(self, rel_xy: np.ndarray) -> np.ndarray:
        """The flat indices of the fine cells a bilinear reading at cup-relative ``rel_xy`` (n, 2), m, reads
        with a weight (the four around each position, one or two on a fine cell's row or column; the
        cells a table slab's fill takes values from included)."""
        return np.unique(self.cells_per_point(rel_xy))

    def cells_per_point(self, rel_xy: np.ndarray) -> np.ndarray:
        """(n, k): for each cup-relative position of ``rel_xy`` (n, 2), m, the flat indices of the fine cells
        :meth:`cells` gives for it alone (repeated where fewer than four have a weight; k = 4, or 8 with
        a table slab's fill)."""
        self._setup()
        rel = np.asarray(rel_xy, dtype=float).reshape(-1, 2)
        idx = []
        for k, d in ((0, self.dxf), (1, self.dyf)):
            f = (rel[:, k] - d[0]) / (d[1] - d[0])
            r = np.rint(f)
            f = np.where(np.abs(f - r) < SNAP, r, f)  # as CupGrid.locate reads them
            lo = np.floor(f)
            # at a fine cell's centre the reading takes that cell alone (its neighbour's weight is 0)
            hi = np.where(f > lo, lo + 1, lo)
            idx.append(np.clip(np.stack([lo, hi], axis=1).astype(int), 0, self.nf - 1))  # (n, 2)
        ix, iy = idx
        flat = (iy[:, :, None] * self.nf + ix[:, None, :]).reshape(len(rel), 4)
        if self.fill is not None:
            flat = np.concatenate([flat, self.fill[flat]], axis=1)
        return flat

    def covered(self, rel_xy: np.ndarray) -> bool:
        """Whether every fine cell a reading at ``rel_xy`` (n, 2), m, needs is computed."""
        flat = self.cells(rel_xy)
        return bool(self.known.ravel()[flat].all())

    @contextmanager
    def bounds(self):
        """Within (in this thread): :meth:`cover` computes nothing, readings at uncomputed cells are upper
        bounds."""
        self._bounds.depth = getattr(self._bounds, "depth", 0) + 1
        try:
            yield self
        finally:
            self._bounds.depth -= 1

    @contextmanager
    def screening(self):
        """Within (in this thread): :meth:`cover` screens (:meth:`screen`) instead of computing, so that a
        :class:`~ease_of_reach.blocking.directional.DirectionalEmpty` reading this map rebuilds its grids
        from the tighter bound (its ``cover``)."""
        self._bounds.screen = getattr(self._bounds, "screen", 0) + 1
        try:
            yield self
        finally:
            self._bounds.screen -= 1

    def cover(self, rel_xy: np.ndarray) -> bool:
        """Compute the fine cells a reading at cup-relative ``rel_xy`` (n, 2), m, needs that are not yet
        (none inside :meth:`bounds`; inside :meth:`screening`, screen them); whether any was."""
        if getattr(self._bounds, "depth", 0) or self.complete:  # (set up on first use)
            return False
        if getattr(self._bounds, "screen", 0):
            return self.screen(rel_xy)
        todo = self._part_cells(rel_xy)
        if todo is None:
            return False
        todo = todo[~self.part_known[todo[:, 1], todo[:, 0]]]
        if len(todo):
            self._compute(todo)
        self._spread()
        return True

    def screen_all(self) -> bool:
        """Screen (:meth:`screen`'s bound) every cell of the computed scene neither computed nor screened yet,
        in one round: :attr:`values` is then the screen's bound at every fine cell, the tightest this map
        holds without the engine (tests and benchmarks: the placement screens only the cells its picks
        read, 15-60 % of them, fewer CPU-s than this where a screen is costly: the Panda's val01 1,508 of
        10,000 cells, 71 CPU-s against 224); whether any cell was. Nothing with a test's ``source`` and no
        ``reach_source``."""
        self._setup()
        if not self.can_screen or self.complete:
            return False
        todo = np.argwhere(~(self.part_known | self.reach_known))[:, ::-1]  # (ix, iy)
        if not len(todo):
            return False
        self._screen(todo)
        self._spread()
        return True

    def _part_cells(self, rel_xy: np.ndarray) -> np.ndarray | None:
        """The computed scene's cells (k, 2) (ix, iy) of the fine cells not yet computed that a reading at
        ``rel_xy`` (n, 2), m, needs (each to its quarter turn in the quadrant x > 0, y > 0 where the scene
        turns alike); None if there is none."""
        flat = self.cells(rel_xy)
        flat = flat[~self.known.ravel()[flat]]
        return self.part_of(flat) if len(flat) else None

    def part_of(self, flat: np.ndarray) -> np.ndarray:
        """The computed scene's cells (k, 2) (ix, iy), each once, of the fine cells whose flat indices are
        ``flat`` (each to its quarter turn in the quadrant x > 0, y > 0 where the scene turns alike)."""
        iy, ix = np.divmod(np.asarray(flat, dtype=np.int64), self.nf)
        if self.turned:
            h = self.nf // 2
            for _ in range(3):
                out = (iy < h) | (ix < h)
                iy, ix = np.where(out, ix, iy), np.where(out, self.nf - 1 - iy, ix)
            iy, ix = iy - h, ix - h
        return np.unique(np.column_stack([ix, iy]), axis=0)

    def screened(self, rel_xy: np.ndarray) -> bool:
        """Whether every fine cell a reading at ``rel_xy`` (n, 2), m, needs is computed or screened."""
        if self.complete:
            return True
        todo = self._part_cells(rel_xy)
        return todo is None or bool((self.part_known | self.reach_known)[todo[:, 1], todo[:, 0]].all())

    def screen(self, rel_xy: np.ndarray) -> bool:
        """Tighten the bound at the fine cells a reading at cup-relative ``rel_xy`` (n, 2), m, needs that are
        neither computed nor screened yet: each direction 1 only if
        :meth:`~ease_of_reach.exact.evaluator.CellEvaluator.reach_directions` has it (none inside :meth:`bounds`); whether any
        cell was screened. Still an upper bound of the engine's map at every cell."""
        if getattr(self._bounds, "depth", 0) or self.complete:
            return False
        todo = self._part_cells(rel_xy)
        if todo is None:
            return False
        todo = todo[~(self.part_known | self.reach_known)[todo[:, 1], todo[:, 0]]]
        if not len(todo):
            return False
        self._screen(todo)
        self._spread()
        return True

    def _tasks(self, options, cells: np.ndarray, bound: np.ndarray) -> list:
        """The engine's tasks ``(ix, iy, x, y, seed, directions)`` at the computed scene's cells ``cells``
        (k, 2) (ix, iy) it might reach the target from, each with the directions ``bound`` (17, m, m)
        allows (none: the cell is 0)."""
        from .exact.evaluator import cell_tasks

        if self._cell_tasks is None:  # the grid's, listed once (not every round), by cell
            x, y = self.computed.grid_xy()
            self._cell_tasks = {(t.ix, t.iy): (i, t) for i, t in
                                enumerate(cell_tasks(self.computed, options, x, y, 0, None))}
        tasks = []
        # in the grid's order (cell_tasks'), as listed
        for _, t in sorted(self._cell_tasks[c] for c in {(int(a), int(b)) for a, b in cells} if c in self._cell_tasks):
            ks = [int(k) for k in np.nonzero(bound[:, t.iy, t.ix] > 0.5)[0]]
            if ks:
                tasks.append((t.ix, t.iy, t.x, t.y, t.seed, ks))
        return tasks

    @property
    def screen_cost(self) -> float | None:
        """Wall seconds a screened fine cell took on average in this process (None before the first)."""
        return self.screen_seconds / self.screened_cells if self.screened_cells else None

    def _screen(self, cells: np.ndarray) -> None:
        """:meth:`screen`'s bound at the computed scene's cells ``cells`` (k, 2) (ix, iy) (or :attr:`reach_source`)."""
        t0 = time.perf_counter()
        if self.source is not None:  # without a reach_source: screened, tightened nowhere
            if self.reach_source is not None:
                self.part_reach[:, cells[:, 1], cells[:, 0]] = self.reach_source(cells)
        else:
            import json

            from .exact.empty import reach_work
            from .exact.records import ExactOptions

            options = ExactOptions(**json.loads(self.options_json))
            tasks = self._tasks(options, cells, self.part_bound)
            self.part_reach[:, cells[:, 1], cells[:, 0]] = 0.0  # no task: the engine's 0
            if tasks:
                bar = fine_round_progress("screen", len(tasks), self.progress, state=self.rounds,
                                          seconds_each=self.screen_cost)
                with self._round_executor(len(tasks), SCREEN_HERE) as ex:
                    for _, (ix, iy, ks) in ex.imap(reach_work(self.computed, options), [t[:4] for t in tasks], bar):
                        self.part_reach[ks, iy, ix] = 1.0
        self.reach_known[cells[:, 1], cells[:, 0]] = True
        self.screened_cells += len(cells)
        self.screen_seconds += time.perf_counter() - t0
        if self._key is not None:
            self._save()

    def _compute(self, cells: np.ndarray) -> None:
        """The computed scene's cells ``cells`` (k, 2) (ix, iy) by the engine (or :attr:`source`)."""
        t0 = time.perf_counter()
        if self.source is not None:
            self.part[:, cells[:, 1], cells[:, 0]] = self.source(cells)
        else:
            import json

            from .exact.empty import direction_work
            from .exact.records import OK, ExactOptions

            options = ExactOptions(**json.loads(self.options_json))
            new = cells[~self.reach_known[cells[:, 1], cells[:, 0]]]
            if len(new):  # the screen first: its directions are the only ones the engine can reach
                self._screen(new)
            # the cells the engine might reach the target from, each with the directions the screen allows
            tasks = self._tasks(options, cells, self.part_bound * np.where(self.reach_known, self.part_reach, 1.0))
            self.part[:, cells[:, 1], cells[:, 0]] = 0.0  # no task: out of reach, under a table slab, bound 0
            if tasks:
                bar = fine_round_progress("compute", len(tasks), self.progress, state=self.rounds,
                                          seconds_each=self.compute_seconds / self.computed_cells
                                          if self.computed_cells else None)
                with self._round_executor(len(tasks), COMPUTE_HERE) as ex:
                    for _, (ix, iy, rows) in ex.imap(direction_work(self.computed, options), tasks, bar):
                        for r in rows:
                            self.part[r.direction, iy, ix] = r.status == OK
        self.part_known[cells[:, 1], cells[:, 0]] = True
        self.computed_cells += len(cells)
        self.compute_seconds += time.perf_counter() - t0
        if self._key is not None:
            self._save()


#: A round of the lazy fine map's engine (:meth:`LazyFineMap.cover`) of at most this many bases runs in this
#: process, and a screen (:meth:`LazyFineMap.screen`) of at most :data:`SCREEN_HERE`: starting the local
#: workers costs about 2 CPU-s (Python and the robotics libraries imported in each), more than such a round
#: (a JACO fine cell 8-20 ms of the engine, 2-4 ms of the screen; the Panda's 60-70 and 25-30 ms).
COMPUTE_HERE = 24
SCREEN_HERE = 96
#: A round of at least this many bases runs on the workers a placement holds (:meth:`LazyFineMap.workers_held`):
#: a task there costs about a millisecond more than in this process (sent, answered), a JACO screen 2-4 ms.
HELD_ROUND = 4


def fine_round_workers(n_tasks: int, here: int) -> int:
    """The workers of a round of ``n_tasks`` bases: 1 (this process) up to ``here`` bases, else every core."""
    import os

    return 1 if n_tasks <= here else (os.cpu_count() or 1)


#: A round of the lazy fine map with more bases than this always has its line (the UR3's first placement of a
#: bottle computed rounds of 54-100 bases, 30-40 s each on 2 loaded cores); a smaller one has its line when it
#: is a map's first or :data:`FINE_LINE_EVERY` s have passed since the map's last line.
FINE_ROUND_SAID = 50
#: Seconds between two lines of a map's small rounds (a placement of a new target runs up to dozens of rounds of
#: a few bases, 0.01-1 s each: a line each would be dozens of lines, none a line for tens of seconds).
FINE_LINE_EVERY = 5.0


@dataclass
class FineRounds:
    """What the rounds of one lazy fine map have done in this process (for their progress lines): rounds,
    bases screened and computed, and when (``time.monotonic()``, s) the last line was printed."""

    rounds: int = 0
    screened: int = 0
    computed: int = 0
    last_line: float | None = None


def fine_round_progress(kind: str, n_tasks: int, progress: bool, tty: bool | None = None,
                        state: FineRounds | None = None, seconds_each: float | None = None):
    """Say a round of ``n_tasks`` bases of the lazy fine map (``kind``: "compute", the engine's, or
    "screen", :meth:`LazyFineMap.screen`'s) on stderr and give its progress bar
    (:class:`~ease_of_reach.exact.executor.Progress`) on a terminal (``tty``, default: whether stderr is
    one), or None. Every round has its bar, however small, and the line says what runs: a round expected
    to take :data:`FINE_LINE_EVERY` s or more (``seconds_each``: what a base of this kind took so far in
    this map, s; None: not known yet, and then a round of more than :data:`FINE_ROUND_SAID` bases), a
    map's first round, and otherwise one round every :data:`FINE_LINE_EVERY` s with the rounds since
    (``state``, the map's :class:`FineRounds`, updated here; None: every round's line): a first
    placement beside a table slab ran 81 rounds in 20 s, 30 of them of more than 50 screens, each 0.1-0.2
    s. ``progress`` False: neither; ``--no-progress``
    (:func:`~ease_of_reach.exact.executor.bars_drawn`) turns the bar off and leaves the lines, as for every step."""
    import sys

    from .exact.executor import Progress

    if not progress or n_tasks <= 0:
        return None
    st = state if state is not None else FineRounds()
    st.rounds += 1
    if kind == "screen":
        st.screened += n_tasks
    else:
        st.computed += n_tasks
    now = time.monotonic()
    long = n_tasks > FINE_ROUND_SAID if seconds_each is None else n_tasks * seconds_each >= FINE_LINE_EVERY
    if state is None or long or st.last_line is None or now - st.last_line >= FINE_LINE_EVERY:
        what = (f"screening {n_tasks} of its bases (the directions an IK branch reaches" if kind == "screen"
                else f"computing {n_tasks} of its bases (then cached")
        so_far = (f"; round {st.rounds}: {st.screened} bases screened, {st.computed} computed so far"
                  if st.rounds > 1 else "")
        print(f"ers: the fine map between the cells: {what}{so_far})", file=sys.stderr, flush=True)
        st.last_line = now
    tty = sys.stderr.isatty() if tty is None else tty
    return Progress("fine map", unit="cell") if tty else None


def turns_alike(empty_scene, ok: np.ndarray) -> bool:
    """Whether the empty scene ``empty_scene`` (its grid centred on its target) looks the same from every
    quarter turn about its target, so that one quadrant of a map of it gives the others
    (:func:`~ease_of_reach.grasps.quarter_turn`): an upright cylinder on the table plane (no slab, whose
    edges turn with it), and its exact map ``ok`` (17, n, n) equal to its own quarter turn in every
    (cell, direction) (the arm's part: true of an arm whose first joint turns all the way round and whose
    home faces the target, e.g. the JACO; not of the Panda, whose first joint stops short)."""
    from .grasps import quarter_turn

    g = empty_scene.grid
    centred = g.center is None or np.allclose(g.center, empty_scene.target.position, atol=1e-12)
    return (empty_scene.target.shape == "cylinder" and not empty_scene.table_is_slab and centred
            and np.array_equal(quarter_turn(ok), ok))


def fine_map_scene_for(empty_scene, ok: np.ndarray, quarter: bool = True):
    """``(scene, turned)``: the empty scene whose exact map the engine computes for the fine map of
    ``empty_scene`` (its grid centred on its target or shifted from it by less than half a cell,
    :func:`~ease_of_reach.blocking.estimator.grid_shift`; its map ``ok`` (17, n, n)): its grid's cells
    :data:`~ease_of_reach.blocking.directional.FINE_RATIO` times finer, or, with ``quarter``, where the
    scene :func:`turns_alike` and the fine grid's cells are even, that grid's quadrant x > 0, y > 0
    alone (:func:`~ease_of_reach.exact.empty.quarter_scene`; ``turned``: :func:`turned_quadrant` gives the
    rest): a quarter of the engine's work. Measured on the JACO's shipped fine map, computed whole: its
    quarter turns differ from it at 60 of 170,000 (cell, direction) pairs, at bases 0.10-0.42 m from the
    cup. The one place that decides it: the estimate (:func:`own_fine_empty`) and ``ers train``
    (:func:`ease_of_reach.training.fine_map_scene`) compute the same scene."""
    from .blocking.directional import FINE_RATIO
    from .exact.empty import empty_scene_for, quarter_scene

    # rounded: the map's spacing is often read back from its cells (0.09999999999999998), and the cache is
    # keyed by the scene's numbers
    from .exact.cache import grid_offset_of

    n, spacing = empty_scene.grid.cells, empty_scene.grid.spacing
    fine_scene = empty_scene_for(empty_scene, n * FINE_RATIO, round(spacing / FINE_RATIO, 12),
                                 grid_offset_of(empty_scene))  # a shifted grid's fine cells shifted alike
    if quarter and fine_scene.grid.cells % 2 == 0 and turns_alike(empty_scene, ok):
        return quarter_scene(fine_scene), True
    return fine_scene, False


def turned_quadrant(q: np.ndarray) -> np.ndarray:
    """(17, 2h, 2h): the map of a scene that turns alike from the map ``q`` (17, h, h) of its quadrant
    x > 0, y > 0 (the upper right one, rows y, columns x): ``q`` there, its quarter turns in the others."""
    from .grasps import quarter_turn

    h = q.shape[1]
    part = np.zeros((q.shape[0], 2 * h, 2 * h), dtype=q.dtype)
    part[:, h:, h:] = q
    out = part.copy()
    for _ in range(3):
        part = quarter_turn(part)
        out = np.maximum(out, part)
    return out


def add_fine_empty(model, scene, progress: bool = True, quarter: bool = True):
    """A per-direction ``model`` whose empty map is that of ``scene``'s geometry (its training geometry:
    ``ers train``, ``benchmarks/refresh_models.py``) with the fine map it is read with between its cells
    (:class:`~ease_of_reach.blocking.directional.DirectionalEmpty`), computed by the exact engine (or
    read from the empty-map cache): a new model; a ValueError if the engine's map of ``scene`` is not
    the model's on its cells. ``quarter``: as :func:`own_fine_empty`'s (``benchmarks/refresh_models.py``
    computes the shipped models' whole, as they were made)."""
    import json

    from .blocking.directional import DirectionalEmpty
    from .exact.empty import empty_scene_for

    e = model.empty
    spacing = float(e.dx[1] - e.dx[0])
    empty_scene = empty_scene_for(scene, len(e.dx), round(spacing, 12))
    options = json.dumps({k: float(v) for k, v in model.options.items()}, sort_keys=True)
    fine, fill = own_fine_empty(empty_scene, e.ok, options, None, progress, strict=True, quarter=quarter)
    return model.with_empty(DirectionalEmpty(e.dx, e.dy, e.ok, e.cdgt_max_empty, e.fill, fine, fill, e.ratio))


def with_own_empty(model, scene, progress: bool = True):
    """``model`` (an estimator) on the exact empty map of ``scene``'s own target, mount and table instead
    of the one it was trained with, when they differ (:func:`own_geometry`), or when the model's fine map
    is to be computed where it is read (its provenance's ``"fine_map": "lazy"``: a model trained on first
    use, :func:`~ease_of_reach.training.model_for_arm`); itself otherwise.

    The empty map depends on the target and the mount, and the exact engine computes it in seconds: it
    is computed on demand (on all cores, in "spawn" worker processes: a script calling this must guard
    its top level with ``if __name__ == "__main__":``; a bar on stderr with ``progress`` when stderr is
    a terminal), kept in the empty-map cache
    (:mod:`ease_of_reach.exact.cache`, keyed by arm, target, mount, table, grid, engine settings and
    library versions), and the estimator builds a new estimator on it
    (:meth:`~ease_of_reach.blocking.estimator.Estimator.on_own_empty`), kept in ``model``'s memo (at most
    :data:`OWN_EMPTIES`). The model's grid (cup-relative cells) is kept. An :class:`ErsError` if no base
    of that grid reaches the target.
    """
    import json

    model = base_of(model)  # an estimator specialised for another scene: its base
    # a model trained on first use (training.model_for_arm) has no fine map of its own training geometry:
    # that geometry too is read through a lazy fine map, computed where a placement reads it
    lazy = ((getattr(model, "provenance_", None) or {}).get("fine_map") == "lazy")
    # the body check reads a base at its cell's own grasps: a target off the cells of a map centred on it (a
    # scene's second target) gets its own map on cells through the scene's (blocking.estimator.grid_shift)
    shift = grid_shift(scene, model.cell_centres) if getattr(model, "body_check", False) else None
    if not own_geometry(scene) and not lazy and shift is None:
        return with_grid_denominator(model, scene)
    from .blocking.estimator import fill_from_nearest
    from .blocking.hand import sweep_target_key
    from .blocking.slab import slab_void
    from .exact.empty import empty_scene_for

    cells = model.cell_centres
    if cells is None:
        return model
    dx, dy = (np.asarray(d, dtype=float) for d in cells)
    opts = model.engine_options
    spacing = float(dx[1] - dx[0])
    if len(dx) != len(dy) or abs(dx[0] + dx[-1]) > 1e-6 or abs(dy[0] + dy[-1]) > 1e-6:
        return model  # not a grid centred on the cup: keep the model's own map
    empty_scene = empty_scene_for(scene, len(dx), spacing, shift or (0.0, 0.0))
    if shift is not None:  # cup-relative, as the empty scene's grid: through the scene's cells
        dx, dy = np.round(dx + shift[0], 12), np.round(dy + shift[1], 12)
    engine = {k: float(v) for k, v in opts.items()}
    if getattr(model, "body_check", False):
        from .blocking.body import quarter_turnable

        if quarter_turnable(empty_scene):  # a quarter of its cells computed, the rest turned (ExactOptions)
            engine["quarter_turns"] = True
    key = (json.dumps(empty_scene.to_dict(), sort_keys=True), json.dumps(engine, sort_keys=True))
    held = model.memo.peek("own", key)  # one estimator per geometry (prepared scenes know theirs)
    if held is not None:
        return with_grid_denominator(held, scene)
    if getattr(model, "body_check", False):
        # the body check reads the map's grasp files next: computed with the map, in one pass (the same
        # records and rows; a cell's IK is solved once)
        from .blocking.body import empty_map_with_grasps
        from .exact.records import ExactOptions
        from .scene import scene_from_dict

        empty_map_with_grasps(scene_from_dict(json.loads(key[0]), source="<empty scene>"),
                              ExactOptions(**json.loads(key[1])), bool(getattr(model, "alternatives", False)),
                              progress=progress)
    ok, cmax = _own_empty_records(*key, progress)
    if cmax == 0:
        raise ErsError(f"arm.base_height: from no base of a {len(dx)} x {len(dx)} grid {spacing:g} m apart around "
                       f"the target does the arm reach it (base {scene.base_height - scene.table.height:+.3g} m from "
                       "the table top): nothing to estimate")
    # beside a table slab: the cells under it and those where the arm's home meets its edge (all 0) read
    # as their nearest live neighbours' between the cells, and the estimate is 0 on their side of the
    # boundary the engine's home test finds (blocking/slab.py; docs/BLOCKING.md, "Beside a table slab")
    cup = tuple(float(v) for v in scene.target.position[:2])
    void, dead = slab_void(empty_scene, ok, dx + cup[0], dy + cup[1], opts)
    live_void = void if void is not None and void.clearance > 0 else None
    # read between its cells from the same scene's exact map on finer cells, computed (and cached) cell by
    # cell where it is read between the cells: a placement's chosen bases, not an estimate on the cells
    fine = LazyFineMap(empty_scene, ok, key[1], live_void, progress)
    own = OwnEmpty(key=key, geometry=tuple(own_geometry(scene)), ok=ok, cdgt_max_empty=cmax, dx=dx, dy=dy,
                   cup_xy=cup, fill=fill_from_nearest(dead), void=live_void, fine=fine, arm=scene.arm.name,
                   sweep_target=sweep_target_key(scene))
    out = model.on_own_empty(own)
    model.memo.put("own", key, out)
    return with_grid_denominator(out, scene)


def grid_cdgt_max(model, scene) -> int:
    """Eq. 2's denominator of ``scene`` for the per-direction estimator ``model`` (on ``scene``'s own empty
    map): the largest estimated count of directions, rounded to a whole number as a map shows it
    (:func:`rounded_count`), of ``scene``'s empty scene (its target alone on its table) over the bases of
    ``scene``'s grid (m; :meth:`~ease_of_reach.scene.Scene.grid_xy`).

    The exact map divides each target's CDGT by the largest of its empty scene over the same bases
    (:func:`~ease_of_reach.exact.compute_exact`), so the estimate, which estimates it, does too: a target
    whose bases lie between its empty map's cells (a scene's second target) or a grid that leaves out the
    empty map's best cell is divided by what the exact map divides it by, not by the largest of the empty
    map's own cells. Between the cells the empty estimate reads the exact fine map (computed there, if
    lazy, as the scene's estimate on the same bases computes it). Kept in ``model``'s memo per
    target-relative grid, so computed once per target and grid, not per scene."""
    from .blocking.directional import DirectionalScene

    x, y = scene.grid_xy()
    cup = np.asarray(scene.target.position[:2], dtype=float)
    rel_x, rel_y = np.round(np.asarray(x) - cup[0], 9), np.round(np.asarray(y) - cup[1], 9)
    key = (rel_x.tobytes(), rel_y.tobytes())

    def compute() -> int:
        empty = scene.model_copy(update={"obstacles": ()})
        P = _grid_points(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        lazy = getattr(model.empty, "lazy", None)
        held = getattr(lazy, "_bounds", None)  # a placement's bounds: the denominator is read exactly
        saved = (getattr(held, "depth", 0), getattr(held, "screen", 0)) if held is not None else None
        try:
            if held is not None:
                held.depth, held.screen = 0, 0
            count = model._survival(DirectionalScene(model, empty, cup, None, None, None, None), P, per_direction=False)
        finally:
            if held is not None:
                held.depth, held.screen = saved
        return int(np.max(np.round(count), initial=0))

    return model.memo.get("denominator", key, compute)


def with_grid_denominator(model, scene):
    """``model`` with its ERS divided by :func:`grid_cdgt_max` of ``scene`` (a per-direction estimator:
    :meth:`~ease_of_reach.blocking.directional.DirectionalModel.with_denominator`, kept in its memo); itself
    where that is its empty map's own largest cell, where no base of the grid reaches the target (0:
    nothing to divide by, the estimate is 0 there), or for an estimator that counts no directions (Eq. 4,
    whose learned Gaussians are in ERS units)."""
    if not getattr(model, "counts_directions", False) or not hasattr(model, "with_denominator"):
        return model
    d = grid_cdgt_max(model, scene)
    if d <= 0 or d == model.empty.cdgt_max_empty:
        return model
    return model.memo.get("denominator", ("model", d), lambda: model.with_denominator(d))


register_specialiser(lambda model, scene: with_own_empty(model, scene, progress=True))


def estimator(model=None, empty: EmptyMap | None = None, scene=None) -> Estimator:
    """The estimator ``model`` stands for, for ``scene``'s arm (None: the default arm): None, the arm's
    shipped default (the grasp re-check); a bare :class:`BlockingModel`, Eq. 4 on ``empty`` (default: the
    arm's shipped empty map); an estimator (what :func:`load_model` returns), itself (it carries its
    own empty map). With a scene, a model trained for another arm is an :class:`ErsError`."""
    arm = scene.arm.name if scene is not None else None
    if model is None:
        model = load_model(arm=arm)
    elif isinstance(model, BlockingModel):
        model = Eq4Estimator(model, default_empty(arm) if empty is None else empty)
    if isinstance(model, Eq4Estimator) and model.empty is None and not (scene is not None and empty is None
                                                                        and own_geometry(scene)):
        model = Eq4Estimator(model.gaussian, default_empty(arm))
    if scene is not None:
        check_model_arm(model, scene)
        opening = ((model.provenance_ or {}).get("arm") or {}).get("hand_opening")
        if isinstance(opening, (int, float)):  # the target must fit the hand (no pinocchio needed)
            from .arm.opening import check_widths

            check_widths(scene, float(opening), None, model_arm(model)["name"])
        if empty is None:
            model = with_own_empty(model, scene)
    return model


def ers_estimate_at(scene, p_xy: np.ndarray, model=None, empty: EmptyMap | None = None) -> np.ndarray:
    """ERS_est at world base positions ``p_xy`` (n, 2), m, by :func:`estimator` (``model``, ``empty``).

    ``scene`` may be prepared (``estimator(model, empty).prepare(scene)``): then it is read by the
    estimator that prepared it, and the per-obstacle work is not repeated.
    """
    if isinstance(scene, PreparedScene):
        return scene.estimator.ers_at(scene, p_xy)
    return estimator(model, empty, scene).ers_at(scene, p_xy)


#: The geometry every shipped model (and every model `ers train` makes) was learned for: the
#: dataset's cup and an arm base on the table plane (:mod:`~ease_of_reach.blocking.training_scene`). m.
TRAINED_CUP_RADIUS = float(TARGET["radius"])
TRAINED_CUP_HEIGHT = float(TARGET["height"])
TRAINED_BASE_ABOVE_TABLE = BASE_ABOVE_TABLE


#: The targets and mounts the estimate was measured on (docs/RESULTS.md, "Targets and mounts"): with its
#: own exact empty map, its mean ARE there stays that of the trained cup. Outside, it warns. m.
# the target's widest horizontal extent (a box's: its footprint's diagonal); 5 cm: the three bottle scenes of
# benchmarks/ur5_bottle_are.py (the JACO's ARE 0.0016, 0, 0; docs/RESULTS.md, "Per arm")
MEASURED_WIDTH = (0.05, 0.10)
MEASURED_HEIGHT = (0.10, 0.18)
MEASURED_BELOW = (0.0, 0.20)  # the arm base below the table top


#: The grid cuts the arm's ring of bases off (:func:`ring_cut_warning`) when a cell on its edge has at least
#: this share of the map's largest value.
RING_CUT_SHARE = 0.5


def grid_reach_words(scene) -> str:
    """How far the scene's grid of bases reaches, in the words every grid warning uses: "the N x N cells S m
    apart reach R m from the target" (R: the centre-to-edge-cell distance along x or y, m)."""
    n, sp = scene.grid.cells, scene.grid.spacing
    return f"the {n} x {n} cells {sp:g} m apart reach {(n - 1) * sp / 2:.2f} m from the target"


def ring_cut_warning(scene, values, what: str = "empty-scene CDGT", fmt: str = "{:.0f}") -> str | None:
    """The warning (one line, naming the scene's fields and the command's ``--cells``) when the arm reaches
    the target well (:data:`RING_CUT_SHARE`) from a cell on the grid's edge, or None: ``values`` (ny, nx)
    the empty scene's CDGT, or another map whose values say so (an estimate's ERS), ``what`` naming them,
    ``fmt`` their numbers. Its ring of bases then goes on beyond the grid, and so may the best base."""
    from .arm.model import get_arm
    from .grasps import grasp_point

    c = np.asarray(values, dtype=float)
    if c.size == 0:
        return None
    edge = np.concatenate([c[0], c[-1], c[:, 0], c[:, -1]])
    if edge.max() <= 0 or edge.max() < RING_CUT_SHARE * c.max():  # (the JACO's default grid: 1 of 15 at a corner)
        return None
    arm = get_arm(scene.arm.name)
    reach = arm.horizontal_reach(float(grasp_point(scene)[2]) - scene.base_height)
    need = int(np.ceil(2 * reach / scene.grid.spacing - 1e-9)) + 1
    return (f"grid.cells, grid.spacing: the arm {arm.name!r} reaches the target from the grid's edge ({what} up to "
            f"{fmt.format(edge.max())} there, of {fmt.format(c.max())}): {grid_reach_words(scene)}, the arm up to "
            f"{reach:.2f} m; its ring of bases is cut off (grid.cells {need} at this spacing covers it: --cells {need})")


def off_cells_warning(scene, model=None) -> str | None:
    """The warning (one line, naming the scene's grid fields) when ``scene``'s grid cells are not among the
    cells of the estimate's own empty map (``model``: :func:`estimator`'s; a per-direction estimate with
    cells, the target at the grid's centre), or None: there the estimate is read between its cells, from
    the grasps and counts of the cells around, and can miss a gap between obstacles that one base fits in
    (a 6 x 6 grid 0.2 m apart beside a box: estimated 0 where the exact map has 0.54). A grid through the
    target whose cells are its own (its spacing a multiple of theirs, the cells on theirs) is read at them."""
    from .blocking.estimator import grid_shift

    est = estimator(model, None, scene)
    cells = getattr(base_of(est), "cell_centres", None)
    if cells is None or not getattr(est, "body_check", False) or grid_shift(scene, cells) is not None:
        return None
    dx, dy = (np.asarray(d, dtype=float) for d in cells)
    x, y = scene.grid_xy()
    tx, ty = (float(v) for v in scene.target.position[:2])

    def among(v, d):
        return bool(np.all(np.min(np.abs(np.asarray(v, dtype=float)[:, None] - d[None, :]), axis=1) < 1e-6))

    if among(x - tx, dx) and among(y - ty, dy):
        return None
    s = float(dx[1] - dx[0])
    return (f"grid.cells, grid.spacing: the grid's cells lie between the estimate's own cells ({s:g} m apart, "
            f"{abs(float(dx[0])) % s:g} m off the target), where it is read from the cells around and can miss a "
            f"gap between obstacles one base fits in; a grid on them (e.g. --cells {len(dx)} --spacing {s:g}) is "
            "read at its own cells (check this one with ers exact)")


def training_mismatch(scene) -> list[str]:
    """Where ``scene`` leaves what the estimate was measured on (one line each): a target wider or
    narrower, taller or lower than the measured ones, a grasp point not half-way up, an arm base above
    the table plane or more than 0.20 m below it.

    Within that range the estimate starts from the target's and mount's own exact empty map
    (:func:`with_own_empty`) and its accuracy was measured to stay that of the trained cup; outside it
    the learned terms extrapolate (the exact engine does not: ``ers exact`` / ``--verify``). The ranges
    are the JACO's (its target and mount families): for another arm the line says so.
    """
    out = []
    check = "check it with ers place --verify or ers exact"
    # the ranges were measured with the JACO: for another arm, say so rather than claim them for it
    from .arm.catalog import DEFAULT_ARM

    jaco = (scene.arm.name or DEFAULT_ARM) == "jaco"
    measured = "was measured" if jaco else "was measured with the JACO (not this arm)"
    for k, t in enumerate(scene.targets):
        name = f"target[{k}]" if len(scene.targets) > 1 else "target"
        width = 2 * t.radius if t.shape == "cylinder" else float(np.hypot(t.size[0], t.size[1]))
        what = (f"a box of {t.size[0]:g} x {t.size[1]:g} x {t.size[2]:g} m" if t.shape == "box" else
                f"a cylinder of radius {t.radius:g} m and height {t.height:g} m")
        if not (MEASURED_WIDTH[0] - 1e-9 <= width <= MEASURED_WIDTH[1] + 1e-9
                and MEASURED_HEIGHT[0] - 1e-9 <= t.height <= MEASURED_HEIGHT[1] + 1e-9):
            out.append(f"{name}: {what}; the estimate {measured} on targets {MEASURED_WIDTH[0]:g}-{MEASURED_WIDTH[1]:g} m "
                       f"wide and {MEASURED_HEIGHT[0]:g}-{MEASURED_HEIGHT[1]:g} m tall, so it extrapolates ({check})")
        elif abs(t.grasp_z - t.height / 2) > 1e-9:
            out.append(f"{name}: grasp_height {t.grasp_z:g} m; the estimate {measured} with the grasp half-way up, "
                       f"so it extrapolates ({check})")
    below = scene.table.height - scene.base_height
    if not (MEASURED_BELOW[0] - 1e-9 <= below <= MEASURED_BELOW[1] + 1e-9):
        out.append(f"arm.base_height: the arm base is {-below:+g} m from the table plane; the estimate {measured} "
                   f"with the base on it or up to {MEASURED_BELOW[1]:g} m below it, so it extrapolates ({check})")
    return out


def model_kind(model) -> str:
    """The :attr:`Estimator.kind` of :func:`estimator` (``model``): ``"recheck"`` or ``"eq4"``."""
    return estimator(model).kind


def rounded_count(est, ers: np.ndarray) -> np.ndarray:
    """``ers`` of an estimator ``est`` that counts directions (:attr:`Estimator.counts_directions`) as its
    count rounded to the nearest whole number, over CDGT_max (Eq. 2); any other's (Eq. 4's) as it is.

    The per-direction estimate sums each direction's chance of surviving, an expected count; the exact
    map counts whole directions. Chosen on the validation scenes (mean ARE 0.041 → 0.038) and checked
    held out (Table 1 0.040 → 0.036, "around" 0.039 → 0.033, "mixed" 0.029 → 0.025; docs/RESULTS.md):
    it trades a few Type 3 cells (a count under 0.5 becomes 0) for a few Type 2 ones."""
    if not est.counts_directions or not est.cdgt_max_empty:
        return ers
    c = est.cdgt_max_empty
    return np.round(ers * c) / c


#: The bases (n², 2) of recent grids, by their cell centres (:func:`_grid_points`).
_GRID_POINTS: dict = {}


def _grid_points(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The grid's bases (len(y) * len(x), 2), m, row by row (``[iy * nx + ix]``), read-only; kept for
    the next estimate of the same grid (a robot's loop: ~15 µs of the estimate's ~100)."""
    key = (x.tobytes(), y.tobytes())
    P = _GRID_POINTS.get(key)
    if P is None:
        X, Y = np.meshgrid(x, y)
        P = np.column_stack([X.ravel(), Y.ravel()])
        P.flags.writeable = False
        if len(_GRID_POINTS) >= 16:
            _GRID_POINTS.clear()
        _GRID_POINTS[key] = P
    return P


def estimate(scene, model=None, empty: EmptyMap | None = None, provenance: bool = False) -> ErsMap:
    """The ERS_est map of ``scene`` over its grid (``kind="estimate"``; ``.ers[iy, ix]`` at ``.x``, ``.y``),
    by :func:`estimator` (``model``, ``empty``).

    The per-direction estimate's map is its count of directions rounded to a whole number (CDGT is a
    count; :func:`rounded_count`) over Eq. 2's denominator as the exact map's, the largest count of the
    target's empty scene over the grid's bases (:func:`grid_cdgt_max`, ``.cdgt_max_empty``); placement
    and the calibration read the unrounded count.

    ``provenance=True`` records the scene and the model in ``.meta`` (for ``map.json``), the unrounded
    count (``meta["cdgt_est"]``, ``[iy][ix]``), and, where
    the arm's calibration ships (:mod:`~ease_of_reach.blocking.calibration`), ``meta["p_feasible"]``:
    each cell's calibrated chance of being feasible, ``[iy][ix]``; it costs more than the estimate
    itself, so a robot's loop leaves it off.

    A scene of several targets gives their combined map (the weighted mean of each target's,
    :func:`estimate_targets`, which also gives each target's and the minimum).
    """
    if len(scene.targets) > 1:
        return estimate_targets(scene, model, empty, provenance).combined
    t0 = time.perf_counter()
    est = estimator(model, empty, scene)
    x, y = scene.grid_xy()
    raw = est.ers_at(est.prepare(scene), _grid_points(x, y)).reshape(len(y), len(x))
    ers = rounded_count(est, raw)
    seconds = time.perf_counter() - t0
    meta = {}
    if provenance:
        meta = {"scene": scene.to_dict(), "warnings": training_mismatch(scene),
                "model": {"kind": est.kind, "n_samples": int(est.n_samples_), "centre": est.centre,
                          "dataset_hash": (est.provenance_ or {}).get("dataset_hash"),
                          # the engine's re-plan (a model file's body.paths), where the model has it on
                          **({} if getattr(est, "paths", None) is None else {"paths": est.paths.to_dict()})}}
        from .blocking.calibration import calibration_for

        if ers is not raw:  # the unrounded count too: what placement and the calibration read
            meta["cdgt_est"] = np.round(raw * est.cdgt_max_empty, 4).tolist()
        cal = calibration_for(est)
        if cal is not None:
            meta["p_feasible"] = np.round(cal.p_feasible(raw * est.cdgt_max_empty), 4).tolist()
    return ErsMap(kind="estimate", x=x, y=y, ers=ers, cdgt=None, cdgt_max_empty=est.cdgt_max_empty,
                  directions=_directions(), seconds=seconds, meta=meta)


def estimate_targets(scene, model=None, empty=None, provenance: bool = False) -> TargetMaps:
    """The ERS estimate of every target of ``scene`` (each on ``scene.for_target(i)``, by
    :func:`estimate` with ``model``, ``empty``, ``provenance``) and their combinations
    (:class:`~ease_of_reach.target_maps.TargetMaps`), all on the scene's grid (m)."""
    t0 = time.perf_counter()
    est = estimator(model, empty, scene)  # one model (and its arm check) for every target
    maps = [estimate(scene.for_target(i), est, provenance=provenance) for i in range(len(scene.targets))]
    combined, minimum = combine(scene, maps, time.perf_counter() - t0)
    return TargetMaps(scene, maps, combined, minimum)
