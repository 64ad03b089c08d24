"""The real-time estimate of the ERS map from the scene's obstacles, without the exact engine.

Two estimators, chosen by the model file (``load_model`` tells them apart by their ``format``):

* **per-direction** (:class:`~ease_of_reach.blocking.directional.DirectionalModel`, the shipped
  default, ``data/models/jaco.json``): counts, like the exact map, the approach directions each
  obstacle leaves at each base: the hand's sweep near the cup (geometry), a learned per-direction
  plateau and the paper's Gaussian, multiplied per direction (docs/BLOCKING.md). On the validation
  scenes its mean ARE is about half the paper's estimator's.
* **the paper's Eq. 4** (:class:`~ease_of_reach.blocking.model.BlockingModel`,
  ``data/models/jaco-eq4.json``): ERS_est(p) = max(0, ERS(p, ∅) − Σ_i B(p, c, o_i)), ``ERS(p, ∅)``
  the exact empty-scene map shipped with the package (or one given), read at any base position by
  bilinear interpolation in cup-relative coordinates (zero beyond the map, where the arm cannot
  reach), each obstacle's B the learned Gaussian (height A and width σ from the obstacle's distance to
  the cup and its size: the larger horizontal edge of a box, the diameter of a cylinder,
  :attr:`Obstacle.size_m`).

Everything is vectorised NumPy: a 20 x 20 map with 8 obstacles takes a few hundred microseconds, a
200 x 200 one some tens of milliseconds (``benchmarks/bench_estimate.py``). Note that
``ease_of_reach.estimate`` is this module's :func:`estimate` function (the package exports it);
import names from the module with ``from ease_of_reach.estimate import ...``. Lengths are metres.
"""

from __future__ import annotations

import functools
import time
from importlib.resources import files
from pathlib import Path

import numpy as np

from .errors import ErsError
from .grid import ErsMap

#: The shipped models (per-direction, the default; the paper's Eq. 4) and empty-scene map.
MODEL_FILE = "jaco.json"
EQ4_MODEL_FILE = "jaco-eq4.json"
EMPTY_FILE = "jaco-empty-map.json"


def data_path(name: str) -> Path:
    """Path of a file shipped in ``ease_of_reach/data/models``."""
    return Path(str(files("ease_of_reach") / "data" / "models" / name))


@functools.lru_cache(maxsize=8)
def _load_model(path: str):
    """A model file of either kind, told apart by its ``format`` field."""
    from .blocking.directional import FORMAT as DIRECTIONAL, DirectionalModel
    from .blocking.model import BlockingModel
    from .fileio import read_json

    d = read_json(path)
    if isinstance(d, dict) and d.get("format") == DIRECTIONAL:
        return DirectionalModel.from_dict(d, source=str(path))
    return BlockingModel.from_dict(d, source=str(path))  # its errors name what is wrong


@functools.lru_cache(maxsize=1)
def _default_model():
    p = data_path(MODEL_FILE)
    if not p.is_file():
        raise ErsError(f"{p}: cannot read file: the package ships no trained model (run `ers train`)")
    return _load_model(str(p))


@functools.lru_cache(maxsize=1)
def _directions() -> np.ndarray:
    from .grasps import approach_directions

    d = approach_directions()
    d.flags.writeable = False
    return d


def load_model(path: str | Path | None = None):
    """The blocking model at ``path`` (default: the shipped one), cached per path."""
    if path is None:
        return _default_model()
    return _load_model(str(Path(path)))


class EmptyMap:
    """ERS of the empty scene at any base position: bilinear interpolation of an exact empty map."""

    def __init__(self, ers_map: ErsMap, cup_xy: tuple[float, float] = (0.0, 0.0)):
        """``ers_map``: an exact empty-scene map whose cup was at ``cup_xy`` (m)."""
        self.map = ers_map
        self.dx = np.asarray(ers_map.x, dtype=float) - cup_xy[0]
        self.dy = np.asarray(ers_map.y, dtype=float) - cup_xy[1]
        self.ers = np.asarray(ers_map.ers, dtype=float)
        self.cdgt_max_empty = ers_map.cdgt_max_empty
        if len(self.dx) < 2 or len(self.dy) < 2:
            raise ErsError("empty map: needs at least 2 x 2 cells to interpolate")
        self._sx = self.dx[1] - self.dx[0]
        self._sy = self.dy[1] - self.dy[0]
        # A ring of zeros around the map: it fades to 0 over one cell beyond its edge.
        self._E = np.zeros((len(self.dy) + 2, len(self.dx) + 2))
        self._E[1:-1, 1:-1] = self.ers

    @classmethod
    def load(cls, path: str | Path | None = None) -> "EmptyMap":
        """From a ``map.json`` of an empty scene (default: the shipped one)."""
        p = Path(path) if path is not None else data_path(EMPTY_FILE)
        m = ErsMap.load(p)
        cup = tuple(m.meta.get("scene", {}).get("target", {}).get("position", (0.0, 0.0)))
        return cls(m, cup)

    def at(self, rel_xy: np.ndarray) -> np.ndarray:
        """ERS(p, ∅) at cup-relative positions ``rel_xy`` (n, 2), m; 0 outside the map."""
        rel = np.asarray(rel_xy, dtype=float).reshape(-1, 2)
        fx = (rel[:, 0] - self.dx[0]) / self._sx
        fy = (rel[:, 1] - self.dy[0]) / self._sy
        nx, ny = len(self.dx), len(self.dy)
        E = self._E
        fx, fy = np.clip(fx + 1, 0, nx + 1), np.clip(fy + 1, 0, ny + 1)
        i = np.minimum(np.floor(fx).astype(int), nx)
        j = np.minimum(np.floor(fy).astype(int), ny)
        t, u = fx - i, fy - j
        return ((1 - u) * ((1 - t) * E[j, i] + t * E[j, i + 1]) + u * ((1 - t) * E[j + 1, i] + t * E[j + 1, i + 1]))


@functools.lru_cache(maxsize=1)
def default_empty() -> EmptyMap:
    """The shipped empty-scene map."""
    return EmptyMap.load()


def obstacle_features(scene) -> list[tuple[tuple[float, float], float, float]]:
    """``(position_xy, distance to the cup, size)`` of every obstacle (m): the blocking model's input."""
    c = np.asarray(scene.target.position, dtype=float)
    out = []
    for o in scene.obstacles:
        pos = (float(o.position[0]), float(o.position[1]))
        out.append((pos, float(np.hypot(pos[0] - c[0], pos[1] - c[1])), float(o.size_m)))
    return out


def ers_estimate_at(scene, p_xy: np.ndarray, model=None, empty: EmptyMap | None = None) -> np.ndarray:
    """ERS_est at world base positions ``p_xy`` (n, 2), m.

    A :class:`~ease_of_reach.blocking.directional.DirectionalModel` (the shipped default) carries its
    own per-direction empty map and ignores ``empty``; a
    :class:`~ease_of_reach.blocking.model.BlockingModel` computes the paper's Eq. 4 on ``empty``.
    """
    model = load_model() if model is None else model
    if hasattr(model, "ers_at"):
        return model.ers_at(scene, p_xy)
    empty = default_empty() if empty is None else empty
    p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
    c = np.asarray(scene.target.position, dtype=float)
    e = empty.at(p - c)
    feats = obstacle_features(scene)
    if feats:
        e = e - model.blocking(p, c, feats)
    return np.maximum(e, 0.0)


#: The geometry every shipped model (and every model `ers train` makes) was learned for: the
#: dataset's cup (blocking/dataset.py's TARGET) and an arm base on the table plane. Lengths in m.
TRAINED_CUP_RADIUS = 0.04
TRAINED_CUP_HEIGHT = 0.12
TRAINED_BASE_ABOVE_TABLE = 0.0


def training_mismatch(scene) -> list[str]:
    """What in ``scene`` differs from the geometry the models were learned for (one line each).

    The empty-scene map and the learned terms hold for that cup and an arm base on the table plane;
    elsewhere the estimate is an extrapolation (the exact engine is not: ``ers exact`` / ``--verify``).
    """
    out = []
    t = scene.target
    if abs(t.radius - TRAINED_CUP_RADIUS) > 1e-9 or abs(t.height - TRAINED_CUP_HEIGHT) > 1e-9:
        out.append(f"target: a cup of radius {t.radius:g} m and height {t.height:g} m; the model was learned for "
                   f"{TRAINED_CUP_RADIUS:g} m and {TRAINED_CUP_HEIGHT:g} m, so the estimate extrapolates "
                   "(check it with ers place --verify or ers exact)")
    above = scene.base_height - scene.table.height
    if abs(above - TRAINED_BASE_ABOVE_TABLE) > 1e-9:
        out.append(f"arm.base_height: the arm base is {above:+g} m from the table plane; the model was learned for "
                   "a base on the table plane, so the estimate extrapolates "
                   "(check it with ers place --verify or ers exact)")
    return out


def model_kind(model) -> str:
    """``"directional"`` (per-direction counts) or ``"eq4"`` (the paper's sum of Gaussians)."""
    return "directional" if hasattr(model, "ers_at") else "eq4"


def estimate(scene, model=None, empty: EmptyMap | None = None, provenance: bool = False) -> ErsMap:
    """The ERS_est map of ``scene`` over its grid (``kind="estimate"``; ``.ers[iy, ix]`` at ``.x``, ``.y``).

    ``provenance=True`` records the scene and the model in ``.meta`` (for ``map.json``); it costs more
    than the estimate itself, so a robot's loop leaves it off.
    """
    t0 = time.perf_counter()
    model = load_model() if model is None else model
    if hasattr(model, "ers_at"):
        empty = model.empty
    else:
        empty = default_empty() if empty is None else empty
    x, y = scene.grid_xy()
    X, Y = np.meshgrid(x, y)
    ers = ers_estimate_at(scene, np.column_stack([X.ravel(), Y.ravel()]), model, empty).reshape(X.shape)
    seconds = time.perf_counter() - t0
    meta = {}
    if provenance:
        prov = getattr(model, "provenance_", {}) or {}
        meta = {"scene": scene.to_dict(), "warnings": training_mismatch(scene),
                "model": {"kind": model_kind(model), "n_samples": int(getattr(model, "n_samples_", 0)),
                          "centre": model.centre, "dataset_hash": prov.get("dataset_hash")}}
    return ErsMap(kind="estimate", x=x, y=y, ers=ers, cdgt=None, cdgt_max_empty=empty.cdgt_max_empty,
                  directions=_directions(), seconds=seconds, meta=meta)
