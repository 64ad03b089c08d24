"""Two-dimensional LOESS (Cleveland 1979; Cleveland & Devlin 1988) with scikit-misc, over (distance, size).

scikit-misc wraps Cleveland's own ``dloess`` code. It misreads the memory layout of a 2-D predictor
array (a fit of ``z = 3·x0`` explains nothing): every array handed to it goes through
:func:`_skmisc_layout`, and the tests guard it. A leaf module: scikit-misc is imported only when a
surface is fitted, so loading a model imports neither it nor SciPy. Lengths are metres.
"""

from __future__ import annotations

import numpy as np

LOESS_PACKAGE = "scikit-misc"


def _skmisc_layout(X: np.ndarray) -> np.ndarray:
    """The (n, 2) array as scikit-misc 0.5.3 reads it correctly (it misreads a plain C-ordered array)."""
    X = np.asarray(X, dtype=float)
    return np.ascontiguousarray(X.T).reshape(X.shape)


def loess_fit(distance, size, values, frac: float = 0.5, degree: int = 2, family: str = "gaussian"):
    """A fitted ``skmisc.loess.loess`` of ``values`` over (distance, size), predictors normalised.

    ``surface="direct"`` (exact local fits everywhere, also outside the data's box, no kd-tree
    interpolation). ``family="symmetric"`` adds Cleveland's robustness iterations.
    """
    from skmisc.loess import loess

    d = np.asarray(distance, dtype=float).ravel()
    s = np.asarray(size, dtype=float).ravel()
    z = np.asarray(values, dtype=float).ravel()
    if not (d.size == s.size == z.size):
        raise ValueError(f"distance ({d.size}), size ({s.size}) and values ({z.size}) must have one length")
    if not (np.all(np.isfinite(d)) and np.all(np.isfinite(s)) and np.all(np.isfinite(z))):
        raise ValueError("LOESS inputs must be finite")
    if not 0.0 < frac <= 1.0 or frac * d.size < 3 * (degree + 1):
        raise ValueError(f"LOESS: span {frac} on {d.size} points is too small (needs ~{3 * (degree + 1)} points)")
    model = loess(_skmisc_layout(np.column_stack([d, s])), z, span=float(frac), degree=int(degree),
                  family=family, surface="direct", normalize=True)
    model.fit()
    return model


def loess_predict(model, distance, size) -> np.ndarray:
    """Evaluate a :func:`loess_fit` model at points (distance, size)."""
    d = np.asarray(distance, dtype=float).ravel()
    s = np.asarray(size, dtype=float).ravel()
    return np.asarray(model.predict(_skmisc_layout(np.column_stack([d, s])), stderror=False).values, dtype=float)


def loess_surface(distance, size, values, grid_d, grid_s, frac: float = 0.5, degree: int = 2,
                  family: str = "gaussian") -> np.ndarray:
    """LOESS of ``values`` over (distance, size) evaluated on the regular grid: ``table[i_d, i_s]``.

    ``frac`` is LOESS's span (fraction of the points in each local fit), ``degree`` its local
    polynomial degree. Returns an array of shape ``(len(grid_d), len(grid_s))``.
    """
    gd = np.asarray(grid_d, dtype=float).ravel()
    gs = np.asarray(grid_s, dtype=float).ravel()
    model = loess_fit(distance, size, values, frac=frac, degree=degree, family=family)
    D, S = np.meshgrid(gd, gs, indexing="ij")
    return loess_predict(model, D.ravel(), S.ravel()).reshape(gd.size, gs.size)
