"""The learned blocking model: tables of A and σ over (distance, size), and the blocking sum (Eq. 4–7).

``BlockingModel.fit`` smooths the per-sample Gaussian parameters by 2-D LOESS and stores the two
surfaces on a regular grid over the training range; ``predict`` interpolates the tables bilinearly
(vectorised NumPy, no LOESS at predict time) and ``blocking`` sums the obstacles' Gaussians.

On disk: one JSON file (no pickle), written atomically::

    {"format": "ease_of_reach.blocking_model", "version": 1, "centre": "obstacle", "span": 0.5,
     "grid_points": 24, "degree": 2, "n_samples": 1300,
     "distance_grid": [...], "size_grid": [...],       # metres, strictly increasing
     "A_table": [[...], ...], "sigma_table": [[...], ...],   # [i_distance][i_size]
     "provenance": {...}}                               # what the caller says it was trained on

Lengths are metres.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import ValidationInfo, field_validator

from ..fileio import atomic_write_text, jsonable, read_json
from .files import (Array1, Array2, Integer, ModelFile, Number, at_least, increasing, invalid,
                    shaped, validate)
from .loess import loess_surface

#: Bounds of the blocking Gaussian's standard deviation σ (m), shared with the per-sample fits
#: (:mod:`.fit`, which imports them from here: loading a model and predicting imports neither SciPy
#: nor scikit-misc, nor the exact engine).
SIGMA_BOUNDS = (0.02, 1.5)

FORMAT = "ease_of_reach.blocking_model"
VERSION = 1
CENTRES = ("obstacle", "cup")
#: The smallest σ (m) predict returns (the Gaussian fit's lower bound).
SIGMA_FLOOR = SIGMA_BOUNDS[0]


def _freeze(model) -> None:
    for k in ("distance_grid_", "size_grid_", "A_table_", "sigma_table_"):
        getattr(model, k).flags.writeable = False


#: LOESS span, chosen by 5-fold cross-validation of the predicted blocking maps on the shipped
#: dataset (RMSE of B over the grid, degree 2): span 0.1: 0.0947, 0.2: 0.0953, 0.3: 0.0958,
#: 0.5: 0.0968, 0.75: 0.0981 (degree 1 was worse at every span). See docs/BLOCKING.md.
DEFAULT_SPAN = 0.1

class BlockingModel:
    """A, σ = T_A, T_σ(distance, size) (Eqs. 6–7) as LOESS tables; scikit-learn style.

    Parameters: ``span`` (LOESS's fraction of points in each local fit), ``grid_points`` (table size
    along each axis), ``centre`` (``"obstacle"``: the Gaussian of an obstacle is centred on it, our
    choice after comparing fits; ``"cup"``: centred on the cup, Eq. 5 as written), ``degree`` (LOESS's
    local polynomial degree).

    Learned attributes (after :meth:`fit` or :meth:`load`): ``distance_grid_`` (G,), ``size_grid_``
    (G,), ``A_table_`` and ``sigma_table_`` (G, G) indexed ``[i_distance, i_size]``, ``n_samples_``,
    ``train_rmse_`` (rmse of the model's predictions at the training points, per output: A, σ) and
    ``provenance_``.
    """

    def __init__(self, span: float = DEFAULT_SPAN, grid_points: int = 24, centre: str = "obstacle", degree: int = 2):
        self.span = span
        self.grid_points = grid_points
        self.centre = centre
        self.degree = degree

    def __repr__(self) -> str:
        return (f"BlockingModel(span={self.span!r}, grid_points={self.grid_points!r}, "
                f"centre={self.centre!r}, degree={self.degree!r})")

    # -- learning ------------------------------------------------------------------------------------
    def fit(self, X, y) -> "BlockingModel":
        """Fit both LOESS surfaces. ``X`` (n, 2): [distance, size] (m); ``y`` (n, 2): [A, σ].

        Rows whose σ is NaN (an undetermined width, e.g. an all-zero blocking map) are used for the A
        surface only. The tables cover the training range; A is clipped ≥ 0 and σ ≥ ``SIGMA_FLOOR``.
        """
        if self.centre not in CENTRES:
            raise ValueError(f"centre must be one of {CENTRES}, not {self.centre!r}")
        X = np.asarray(X, dtype=float)
        y = np.asarray(y, dtype=float)
        if X.ndim != 2 or X.shape[1] != 2 or y.shape != X.shape:
            raise ValueError(f"X and y must both have shape (n, 2); got {X.shape} and {y.shape}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y[:, 0]))):
            raise ValueError("X and y[:, 0] (A) must be finite")
        g = int(self.grid_points)
        if g < 2:
            raise ValueError(f"grid_points must be at least 2, not {g}")
        d, s = X[:, 0], X[:, 1]
        if np.ptp(d) <= 0 or np.ptp(s) <= 0:
            raise ValueError("the training distances and sizes must each span a range")
        gd = np.linspace(d.min(), d.max(), g)
        gs = np.linspace(s.min(), s.max(), g)
        a_tab = loess_surface(d, s, y[:, 0], gd, gs, frac=self.span, degree=self.degree)
        ok = np.isfinite(y[:, 1])
        s_tab = loess_surface(d[ok], s[ok], y[ok, 1], gd, gs, frac=self.span, degree=self.degree)
        self.distance_grid_ = gd
        self.size_grid_ = gs
        self.A_table_ = np.clip(a_tab, 0.0, None)
        self.sigma_table_ = np.clip(s_tab, SIGMA_FLOOR, None)
        self.n_samples_ = int(X.shape[0])
        _freeze(self)
        p = self.predict(X)
        self.train_rmse_ = [float(np.sqrt(np.mean((p[:, 0] - y[:, 0]) ** 2))),
                            float(np.sqrt(np.mean((p[ok, 1] - y[ok, 1]) ** 2))) if ok.any() else float("nan")]
        self.provenance_ = {}
        return self

    def _check_fitted(self) -> None:
        if not hasattr(self, "A_table_"):
            raise RuntimeError("this BlockingModel is not fitted yet: call fit() or BlockingModel.load()")

    # -- predicting ----------------------------------------------------------------------------------
    def predict(self, X) -> np.ndarray:
        """[A, σ] (n, 2) at ``X`` (n, 2) = [distance, size] by bilinear interpolation of the tables.

        Outside the training range each coordinate is clamped to the table's edge (nearest edge value).
        """
        self._check_fitted()
        X = np.asarray(X, dtype=float)
        if X.ndim == 1:
            X = X.reshape(1, -1)
        if X.ndim != 2 or X.shape[1] != 2 or not np.isfinite(X).all():
            raise ValueError(f"X must be a finite (n, 2) array of [distance, size]; got shape {X.shape}")
        gd, gs, flat, off = self._lookup()
        # Fractional table indices, clamped to the edges (np.interp clamps), valid for any increasing grid.
        fd = np.interp(X[:, 0], gd, np.arange(gd.size, dtype=float))
        fs = np.interp(X[:, 1], gs, np.arange(gs.size, dtype=float))
        i = np.minimum(fd.astype(np.intp), gd.size - 2)
        j = np.minimum(fs.astype(np.intp), gs.size - 2)
        t = fd - i
        u = fs - j
        w = (np.stack([1.0 - t, t], axis=1)[:, :, None] * np.stack([1.0 - u, u], axis=1)[:, None, :]).reshape(-1, 4)
        corners = flat[(i * gs.size + j)[:, None] + off]  # (n, 4, 2): A and σ at the cell's corners
        out = np.einsum("nk,nkc->nc", w, corners)
        np.maximum(out, self._floor, out=out)
        return out

    _floor = np.array([0.0, SIGMA_FLOOR])

    def _lookup(self):
        """Grids, both tables as one (G_d·G_s, 2) array and the corner offsets.

        Cached while the attributes are the same objects (they are made read-only by ``fit`` and
        ``load``; assign new arrays to change a model).
        """
        key = (self.distance_grid_, self.size_grid_, self.A_table_, self.sigma_table_)
        cached = getattr(self, "_lookup_key", None)
        if cached is None or any(a is not b for a, b in zip(cached, key)):
            gd = np.asarray(self.distance_grid_, dtype=float)
            gs = np.asarray(self.size_grid_, dtype=float)
            flat = np.stack([self.A_table_, self.sigma_table_], axis=-1).reshape(-1, 2)
            off = np.array([0, 1, gs.size, gs.size + 1], dtype=np.intp)
            self._lookup_cache = (gd, gs, flat, off)
            self._lookup_key = key
        return self._lookup_cache

    def gaussians(self, cup_xy, obstacles) -> tuple[np.ndarray, np.ndarray]:
        """The obstacles' Gaussians: centres (k, 2), m, and [A, σ] (k, 2).

        ``obstacles``: a list of ``(position_xy, distance, size)`` (m; distance from the cup). The
        centre is each obstacle's position (``centre="obstacle"``) or ``cup_xy`` (``centre="cup"``).
        """
        self._check_fitted()
        pos = np.asarray([o[0] for o in obstacles], dtype=float).reshape(-1, 2)
        feats = np.asarray([(o[1], o[2]) for o in obstacles], dtype=float)
        params = self.predict(feats)
        centres = pos if self.centre == "obstacle" else np.broadcast_to(np.asarray(cup_xy, dtype=float), pos.shape)
        return centres, params

    @staticmethod
    def blocking_at(p_xy, centres: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Σ_k A_k · exp(−|p − centre_k|² / 2σ_k²) at the base positions ``p_xy`` (m, 2), for the
        Gaussians of :meth:`gaussians`."""
        p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
        r2 = ((p[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)  # (m, k)
        return (params[:, 0] * np.exp(-r2 / (2.0 * params[:, 1] ** 2))).sum(axis=1)

    def blocking(self, p_xy, cup_xy, obstacles) -> np.ndarray:
        """Σ_obstacles A · exp(−|p − centre|² / 2σ²) at the base positions ``p_xy`` (m, 2) (Eq. 4's sum).

        ``obstacles``: a list of ``(position_xy, distance, size)`` (m; distance from the cup), as in
        :meth:`gaussians`.
        """
        self._check_fitted()
        if len(obstacles) == 0:
            return np.zeros(np.asarray(p_xy, dtype=float).reshape(-1, 2).shape[0])
        return self.blocking_at(p_xy, *self.gaussians(cup_xy, obstacles))

    # -- files ---------------------------------------------------------------------------------------
    def to_dict(self, provenance: dict | None = None) -> dict:
        """The JSON form (see the module's docstring). ``provenance`` defaults to ``provenance_``."""
        self._check_fitted()
        prov = self.provenance_ if provenance is None else provenance
        return {
            "format": FORMAT, "version": VERSION, "centre": self.centre, "span": float(self.span),
            "grid_points": int(self.grid_points), "degree": int(self.degree), "n_samples": int(self.n_samples_),
            "train_rmse": jsonable(list(getattr(self, "train_rmse_", [None, None]))),
            "distance_grid": self.distance_grid_.tolist(), "size_grid": self.size_grid_.tolist(),
            "A_table": self.A_table_.tolist(), "sigma_table": self.sigma_table_.tolist(),
            "provenance": jsonable(dict(prov or {})),
        }

    def save(self, path, provenance: dict | None = None) -> Path:
        """Write the model as JSON, atomically (temporary file in the same folder, then rename)."""
        path = Path(path)
        if provenance is not None:
            self.provenance_ = dict(provenance)
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        atomic_write_text(path, text + "\n")
        return path

    @classmethod
    def from_dict(cls, d, source: str = "<model>") -> "BlockingModel":
        """Validate and load the JSON form (:class:`BlockingFile`); errors are one-line :class:`ErsError`
        naming source and field."""
        return cls._from_file(validate(BlockingFile, d, source))

    @classmethod
    def _from_file(cls, f: "BlockingFile") -> "BlockingModel":
        m = cls(span=f.span, grid_points=f.grid_points if f.grid_points is not None else int(f.distance_grid.size),
                centre=f.centre, degree=f.degree)
        m.distance_grid_, m.size_grid_ = f.distance_grid, f.size_grid
        m.A_table_, m.sigma_table_ = f.A_table, f.sigma_table
        m.n_samples_ = int(f.n_samples)
        _freeze(m)
        tr = f.train_rmse
        m.train_rmse_ = ([float("nan") if x is None else float(x) for x in tr]
                         if isinstance(tr, list) and len(tr) == 2 and all(x is None or isinstance(x, (int, float)) for x in tr)
                         else [float("nan"), float("nan")])
        m.provenance_ = dict(f.provenance)
        return m

    @classmethod
    def load(cls, path) -> "BlockingModel":
        """Read a model file written by :meth:`save`."""
        return cls.from_dict(read_json(path), source=str(Path(path)))



class BlockingFile(ModelFile):
    """The model file of :class:`BlockingModel` (the module's docstring), validated."""

    FORMAT: ClassVar[str] = FORMAT
    VERSION: ClassVar[int] = VERSION
    WHAT: ClassVar[str] = "a blocking model"

    centre: str
    span: Number
    grid_points: Integer | None = None
    degree: Integer = 2
    train_rmse: Any = None  # informative only: read leniently
    distance_grid: Array1
    size_grid: Array1
    A_table: Array2
    sigma_table: Array2

    @field_validator("centre")
    @classmethod
    def _centre(cls, v):
        if v not in CENTRES:
            raise invalid(f"must be one of {', '.join(CENTRES)}, not {v!r}")
        return v

    @field_validator("span")
    @classmethod
    def _span(cls, v):
        if not 0.0 < v <= 1.0:
            raise invalid(f"must be in (0, 1], not {v!r}")
        return v

    @field_validator("grid_points")
    @classmethod
    def _grid_points(cls, v):
        return v if v is None else at_least(v, 2)

    @field_validator("degree")
    @classmethod
    def _degree(cls, v):
        if v not in (1, 2):
            raise invalid(f"must be 1 or 2 (LOESS degree), not {v!r}")
        return v

    @field_validator("distance_grid", "size_grid")
    @classmethod
    def _grids(cls, v):
        return increasing(v)

    @field_validator("A_table", "sigma_table")
    @classmethod
    def _tables(cls, v, info: ValidationInfo):
        gd, gs = info.data.get("distance_grid"), info.data.get("size_grid")
        if gd is not None and gs is not None:
            shaped(v, (gd.size, gs.size), "distance_grid × size_grid")
        if info.field_name == "sigma_table" and np.any(v <= 0):
            raise invalid("σ must be positive")
        return v
