"""Fitting the blocking maps: one Gaussian per sample (Eq. 9), by least squares.

Eq. 9 fits ``f(A, σ, p) = A · exp(−|p − centre|² / (2σ²))`` to a sample's brute-force blocking map
``B(p)`` (Eq. 8) by least squares over every grid cell. The paper's text says the blocking function is
"highest for values of p = o" (the obstacle) while Eq. 5 writes ``dist(p, c)`` (the cup); we fit both
centres and report which explains the data better (:func:`fit_dataset`). The per-sample parameters
are then smoothed over (distance, size) by the 2-D LOESS of :mod:`.loess`
(:meth:`~ease_of_reach.blocking.model.BlockingModel.fit`).

Lengths are metres.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from .model import SIGMA_BOUNDS
from .training_scene import CUP_XY

#: Bounds of the Gaussian's height A (blocking is a fraction of the best empty-scene cell count). Those
#: of its standard deviation σ, :data:`SIGMA_BOUNDS` (m), are the model's: with all-zero blocking σ is
#: undetermined and set to the lower bound (see :func:`fit_gaussian`).
A_BOUNDS = (0.0, 1.5)
#: σ values (m) tried before the least-squares polish, besides the moment estimate (cheap and
#: vectorised: it keeps the solver out of the flat tails of the objective).
_SIGMA_SCAN = np.geomspace(SIGMA_BOUNDS[0], SIGMA_BOUNDS[1], 32)


@dataclass(frozen=True)
class GaussianFit:
    """A least-squares Gaussian ``A · exp(−r² / 2σ²)`` on one blocking map.

    ``rmse`` is the root-mean-square residual over the ``n_points`` cells; ``success`` is the solver's
    flag (True for an all-zero map, whose fit is exact: A = 0, σ = the lower bound, by convention).
    """

    A: float
    sigma: float
    rmse: float
    n_points: int
    success: bool

    def to_dict(self) -> dict:
        return asdict(self)


def _squared_radius(x, y, blocking, centre_xy) -> tuple[np.ndarray, np.ndarray]:
    """Flattened ``|p − centre|²`` and ``B(p)`` over the grid (``blocking[iy, ix]`` at ``(x[ix], y[iy])``)."""
    b = np.asarray(blocking, dtype=float)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim == 1 and y.ndim == 1:
        if b.shape != (y.size, x.size):
            raise ValueError(f"blocking has shape {b.shape}, expected (len(y), len(x)) = ({y.size}, {x.size})")
        dx2 = (x - centre_xy[0]) ** 2
        dy2 = (y - centre_xy[1]) ** 2
        r2 = dy2[:, None] + dx2[None, :]
    else:  # full meshes of cell centres
        if not (x.shape == y.shape == b.shape):
            raise ValueError(f"x {x.shape}, y {y.shape} and blocking {b.shape} must match")
        r2 = (x - centre_xy[0]) ** 2 + (y - centre_xy[1]) ** 2
    return r2.ravel(), b.ravel()


def fit_gaussian(x, y, blocking, centre_xy) -> GaussianFit:
    """Fit ``A · exp(−|p − centre|² / (2σ²))`` to ``blocking`` over every grid cell (Eq. 9).

    ``x`` (nx,) and ``y`` (ny,) are the cell centres (m) and ``blocking`` is ``[iy, ix]`` (or ``x``,
    ``y`` and ``blocking`` are three meshes of one shape). Bounds: A ∈ [0, 1.5], σ ∈ [0.02, 1.5] m.

    The initial guess is A = max B (clipped) and σ from the B-weighted spread around the centre
    (``E_B[r²] = 2σ²`` for a 2-D Gaussian, clipped to the bounds); a vectorised scan of σ with the
    best A for each σ (closed form) replaces it when it has a lower cost, then
    ``scipy.optimize.least_squares`` (trust-region reflective, analytic Jacobian) polishes.

    An all-zero (or all-non-positive) map has the exact fit A = 0 for any σ: it returns A = 0,
    σ = ``SIGMA_BOUNDS[0]``, success = True, rmse of the map itself (0 if all zero).
    """
    r2, b = _squared_radius(x, y, blocking, centre_xy)
    if not np.all(np.isfinite(b)):
        raise ValueError("blocking map holds non-finite values")
    n = int(b.size)
    lo = np.array([A_BOUNDS[0], SIGMA_BOUNDS[0]])
    hi = np.array([A_BOUNDS[1], SIGMA_BOUNDS[1]])
    pos = np.clip(b, 0.0, None)
    if n == 0 or pos.max() <= 0.0:
        return GaussianFit(A=0.0, sigma=float(SIGMA_BOUNDS[0]), rmse=float(np.sqrt(np.mean(b ** 2))) if n else 0.0,
                           n_points=n, success=True)

    # Initial guess from the moments of B⁺.
    a0 = float(np.clip(pos.max(), *A_BOUNDS))
    s0 = float(np.clip(np.sqrt(np.sum(pos * r2) / (2.0 * np.sum(pos))), *SIGMA_BOUNDS))

    def cost(a, s):
        g = np.exp(-r2 / (2.0 * s * s))
        return float(np.sum((a * g - b) ** 2))

    # Scan of σ with A*(σ) = clip(<g, B> / <g, g>): the global shape of the 1-D profile.
    g = np.exp(-r2[None, :] / (2.0 * _SIGMA_SCAN[:, None] ** 2))
    gg = np.einsum("ij,ij->i", g, g)
    a_scan = np.clip((g @ b) / np.maximum(gg, 1e-300), *A_BOUNDS)
    c_scan = np.sum((a_scan[:, None] * g - b[None, :]) ** 2, axis=1)
    k = int(np.argmin(c_scan))
    start = np.array([a0, s0])
    if c_scan[k] < cost(a0, s0):
        start = np.array([a_scan[k], _SIGMA_SCAN[k]])
    start = np.clip(start, lo + 1e-12, hi - 1e-12)

    def residual(p):
        a, s = p
        return a * np.exp(-r2 / (2.0 * s * s)) - b

    def jacobian(p):
        a, s = p
        e = np.exp(-r2 / (2.0 * s * s))
        return np.column_stack([e, a * e * r2 / s ** 3])

    res = least_squares(residual, start, jac=jacobian, bounds=(lo, hi), method="trf",
                        x_scale=np.array([1.0, 0.1]), xtol=1e-8, ftol=1e-8, gtol=1e-8, max_nfev=200)
    a, s = (float(v) for v in res.x)
    rmse = float(np.sqrt(np.mean(res.fun ** 2)))
    return GaussianFit(A=a, sigma=s, rmse=rmse, n_points=n, success=bool(res.success))


def gaussian_map(x, y, centre_xy, A: float, sigma: float) -> np.ndarray:
    """``A · exp(−|p − centre|² / 2σ²)`` on the grid, ``[iy, ix]``."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    r2 = (y[:, None] - centre_xy[1]) ** 2 + (x[None, :] - centre_xy[0]) ** 2
    return A * np.exp(-r2 / (2.0 * sigma * sigma))


def fit_sample(sample: dict) -> dict:
    """Both fits of one dataset sample: ``{"obstacle": GaussianFit, "cup": GaussianFit, "better": str}``.

    ``obstacle``: centred on the obstacle's position (p = o, the paper's text); ``cup``: centred on the
    cup (Eq. 5 as written, dist(p, c)). ``better`` names the centre with the lower rmse (ties: obstacle).
    """
    x, y, b = sample["x"], sample["y"], sample["blocking"]
    obstacle = fit_gaussian(x, y, b, tuple(np.asarray(sample["position"], dtype=float)[:2]))
    cup = fit_gaussian(x, y, b, CUP_XY)
    return {"obstacle": obstacle, "cup": cup, "better": "obstacle" if obstacle.rmse <= cup.rmse else "cup"}


#: Columns of :func:`fit_dataset`'s table, in order (also the samples CSV's).
TABLE_COLUMNS = ("index", "distance", "size", "bearing", "A", "sigma", "rmse", "A_cup", "sigma_cup", "rmse_cup")


def fit_dataset(samples: list[dict]) -> tuple[dict, dict]:
    """Fit every sample; returns ``(table, summary)``.

    ``table``: numpy arrays (one entry per sample) named by :data:`TABLE_COLUMNS`, plus the boolean
    ``success`` and ``success_cup``. ``A``/``sigma``/``rmse`` are the obstacle-centred fit, the
    ``_cup`` columns the cup-centred one. ``summary``: the mean rmse of each centre, the fraction of
    samples where the obstacle-centred fit is better (strictly lower rmse; all-zero maps, where both
    fits are exact, count as ties and are left out), the number of all-zero maps and of solver failures.
    """
    rows = {k: [] for k in TABLE_COLUMNS + ("success", "success_cup")}
    for s in samples:
        f = fit_sample(s)
        o, c = f["obstacle"], f["cup"]
        for k, v in (("index", int(s["index"])), ("distance", float(s["distance"])), ("size", float(s["size"])),
                     ("bearing", float(s["bearing"])), ("A", o.A), ("sigma", o.sigma), ("rmse", o.rmse),
                     ("A_cup", c.A), ("sigma_cup", c.sigma), ("rmse_cup", c.rmse),
                     ("success", o.success), ("success_cup", c.success)):
            rows[k].append(v)
    table = {k: np.asarray(v, dtype=int if k == "index" else bool if k.startswith("success") else float)
             for k, v in rows.items()}
    n = len(samples)
    zero = (table["A"] == 0.0) & (table["A_cup"] == 0.0) & (table["rmse"] == table["rmse_cup"])
    decided = ~zero
    summary = {
        "samples": n,
        "mean_rmse_obstacle": float(np.mean(table["rmse"])) if n else float("nan"),
        "mean_rmse_cup": float(np.mean(table["rmse_cup"])) if n else float("nan"),
        "fraction_obstacle_better": (float(np.mean(table["rmse"][decided] < table["rmse_cup"][decided]))
                                     if decided.any() else float("nan")),
        "all_zero_maps": int(zero.sum()),
        "failed_fits_obstacle": int((~table["success"]).sum()),
        "failed_fits_cup": int((~table["success_cup"]).sum()),
    }
    return table, summary
