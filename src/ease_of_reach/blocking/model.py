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
import math
from pathlib import Path

import numpy as np

from ..errors import ErsError
from ..fileio import atomic_write_text, jsonable, read_json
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


def finite_number(v) -> bool:
    """A JSON number (not a boolean) that is finite as a float (a huge integer is not)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


def _numbers_only(v) -> bool:
    """Whether nested lists hold only JSON numbers (no strings, booleans or nulls)."""
    if isinstance(v, list):
        return all(_numbers_only(x) for x in v)
    return isinstance(v, (int, float)) and not isinstance(v, bool)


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

    def blocking(self, p_xy, cup_xy, obstacles) -> np.ndarray:
        """Σ_obstacles A · exp(−|p − centre|² / 2σ²) at the base positions ``p_xy`` (m, 2).

        ``obstacles``: a list of ``(position_xy, distance, size)`` (m; distance from the cup). The
        centre is each obstacle's position (``centre="obstacle"``) or ``cup_xy`` (``centre="cup"``).
        """
        self._check_fitted()
        p = np.asarray(p_xy, dtype=float).reshape(-1, 2)
        if len(obstacles) == 0:
            return np.zeros(p.shape[0])
        pos = np.asarray([o[0] for o in obstacles], dtype=float).reshape(-1, 2)
        feats = np.asarray([(o[1], o[2]) for o in obstacles], dtype=float)
        params = self.predict(feats)
        centres = pos if self.centre == "obstacle" else np.broadcast_to(np.asarray(cup_xy, dtype=float), pos.shape)
        r2 = ((p[:, None, :] - centres[None, :, :]) ** 2).sum(axis=2)  # (m, k)
        return (params[:, 0] * np.exp(-r2 / (2.0 * params[:, 1] ** 2))).sum(axis=1)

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
        """Validate and load the JSON form; errors are one-line :class:`ErsError` naming source and field."""
        def bad(field, msg):
            return ErsError(f"{source}: {field}: {msg}")

        if not isinstance(d, dict):
            raise bad("<top level>", "must be a mapping")
        if "format" not in d:
            raise bad("format", "field required (not a blocking model)")
        if d["format"] != FORMAT:
            raise bad("format", f"{d['format']!r} is not {FORMAT!r} (not a blocking model)")
        if "version" not in d:
            raise bad("version", "field required")
        if type(d["version"]) is not int or d["version"] != VERSION:
            raise bad("version", f"{d['version']!r} is not supported (this version reads {VERSION})")
        for key in ("centre", "span", "n_samples", "distance_grid", "size_grid", "A_table", "sigma_table",
                    "provenance"):
            if key not in d:
                raise bad(key, "field required")
        if d["centre"] not in CENTRES:
            raise bad("centre", f"{d['centre']!r} is not one of {', '.join(CENTRES)}")

        def number(key, integer=False):
            v = d[key]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
                raise bad(key, f"must be {'an integer' if integer else 'a number'}, not {v!r}")
            if not finite_number(v):
                raise bad(key, "non-finite number")
            return v

        span = number("span")
        if not 0.0 < span <= 1.0:
            raise bad("span", f"{span!r} is not in (0, 1]")
        n_samples = number("n_samples", integer=True)
        if n_samples < 0:
            raise bad("n_samples", f"{n_samples!r} is negative")
        grid_points = number("grid_points", integer=True) if "grid_points" in d else None
        if grid_points is not None and grid_points < 2:
            raise bad("grid_points", f"{grid_points!r} is less than 2")
        degree = number("degree", integer=True) if "degree" in d else 2
        if degree not in (1, 2):
            raise bad("degree", f"{degree!r} is not 1 or 2 (LOESS degree)")

        def array(key, ndim):
            v = d[key]
            try:
                if not isinstance(v, list) or not _numbers_only(v):
                    raise ValueError
                a = np.asarray(v, dtype=float)
            except (ValueError, TypeError):
                raise bad(key, "must be a " + ("list of numbers" if ndim == 1 else "rectangular list of lists of numbers")) from None
            except OverflowError:
                raise bad(key, "non-finite number") from None
            if a.ndim != ndim:
                raise bad(key, f"must be {ndim}-dimensional, not of shape {a.shape}")
            if not np.all(np.isfinite(a)):
                raise bad(key, "non-finite number")
            return a

        gd, gs = array("distance_grid", 1), array("size_grid", 1)
        for key, g in (("distance_grid", gd), ("size_grid", gs)):
            if g.size < 2 or np.any(np.diff(g) <= 0):
                raise bad(key, "must hold at least 2 strictly increasing values")
        tabs = {}
        for key in ("A_table", "sigma_table"):
            a = array(key, 2)
            if a.shape != (gd.size, gs.size):
                raise bad(key, f"shape {a.shape} does not match distance_grid × size_grid ({gd.size}, {gs.size})")
            tabs[key] = a
        if np.any(tabs["sigma_table"] <= 0):
            raise bad("sigma_table", "σ must be positive")
        if not isinstance(d["provenance"], dict):
            raise bad("provenance", "must be a mapping")
        m = cls(span=span, grid_points=grid_points if grid_points is not None else int(gd.size),
                centre=d["centre"], degree=degree)
        m.distance_grid_, m.size_grid_ = gd, gs
        m.A_table_, m.sigma_table_ = tabs["A_table"], tabs["sigma_table"]
        m.n_samples_ = int(n_samples)
        _freeze(m)
        tr = d.get("train_rmse")
        m.train_rmse_ = ([float("nan") if x is None else float(x) for x in tr]
                         if isinstance(tr, list) and len(tr) == 2 and all(x is None or isinstance(x, (int, float)) for x in tr)
                         else [float("nan"), float("nan")])
        m.provenance_ = dict(d["provenance"])
        return m

    @classmethod
    def load(cls, path) -> "BlockingModel":
        """Read a model file written by :meth:`save`."""
        return cls.from_dict(read_json(path), source=str(Path(path)))

