"""The paper's Figures 4 and 5 from a blocking model (and its dataset), as PNG files; the plateau figure.

Above :mod:`ease_of_reach.blocking` and :mod:`ease_of_reach.plots` (whose PNG writer it uses).

Matplotlib without pyplot (``Figure`` + ``FigureCanvasAgg``: no display, no global state); every file
is written to a temporary name in its folder and renamed. Lengths are metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .blocking.directional import AZIMUTH
from .blocking.fit import fit_gaussian, gaussian_map
from .blocking.hand import hand_blocked
from .blocking.training_scene import CUP_XY, TARGET, training_scene_dict
from .plots import save_png
from .scene import scene_from_dict

#: Figure 4's obstacle in the paper: a 21 cm cube 0.43 m from the cup.
FIG4_DISTANCE, FIG4_SIZE = 0.43, 0.21


def _new_figure(width: float, height: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=110, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def nearest_sample(samples: list[dict], distance: float = FIG4_DISTANCE, size: float = FIG4_SIZE) -> dict:
    """The sample whose (distance, size) is nearest (Euclidean, m) to the given one."""
    k = int(np.argmin([(s["distance"] - distance) ** 2 + (s["size"] - size) ** 2 for s in samples]))
    return samples[k]


def _extent(x, y):
    hx = (x[1] - x[0]) / 2 if len(x) > 1 else 0.05
    hy = (y[1] - y[0]) / 2 if len(y) > 1 else 0.05
    return (x[0] - hx, x[-1] + hx, y[0] - hy, y[-1] + hy)


def _draw_scene(ax, sample: dict) -> None:
    from matplotlib.patches import Circle, Polygon

    ox, oy = (float(v) for v in np.asarray(sample["position"])[:2])
    h, b = float(sample["size"]) / 2, float(sample["bearing"])
    c, s = np.cos(b), np.sin(b)
    corners = [(ox + c * u - s * v, oy + s * u + c * v) for u, v in ((-h, -h), (h, -h), (h, h), (-h, h))]
    ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor="white", linewidth=1.5, label="obstacle"))
    ax.add_patch(Circle(CUP_XY, TARGET["radius"], fill=True, facecolor="white", edgecolor="black", linewidth=1,
                        label="cup"))


def figure4(sample: dict, path, centre: str = "obstacle") -> Path:
    """One sample's brute-force B(p) (Eq. 8) beside its least-squares Gaussian (Eq. 9), one colour scale."""
    x, y = np.asarray(sample["x"], float), np.asarray(sample["y"], float)
    b = np.asarray(sample["blocking"], float)
    cxy = tuple(np.asarray(sample["position"], float)[:2]) if centre == "obstacle" else CUP_XY
    f = fit_gaussian(x, y, b, cxy)
    g = gaussian_map(x, y, cxy, f.A, f.sigma)
    vmin, vmax = min(0.0, float(b.min()), float(g.min())), max(float(b.max()), float(g.max()), 1e-9)
    fig = _new_figure(10.0, 4.4)
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    ext = _extent(x, y)
    im = None
    for ax, data, title in ((axes[0], b, "(a) B(p, c, o), brute force (Eq. 8)"),
                            (axes[1], g, f"(b) fitted Gaussian (Eq. 9): A = {f.A:.3f}, σ = {f.sigma:.3f} m")):
        im = ax.imshow(data, origin="lower", extent=ext, vmin=vmin, vmax=vmax, cmap="viridis",
                       interpolation="nearest")
        _draw_scene(ax, sample)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("base x (m)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("base y (m)")
    fig.colorbar(im, ax=list(axes), shrink=0.85, label="blocking B")
    fig.suptitle(f"Sample {int(sample['index'])}: cube {float(sample['size']):.2f} m at "
                 f"{float(sample['distance']):.2f} m from the cup; Gaussian centred on the {centre}, "
                 f"rmse {f.rmse:.3f}", fontsize=10)
    return save_png(fig, path)


def figure5(model, path, points=None) -> Path:
    """(a) σ and (b) A over distance × size from the model's tables; (c) the Gaussians' shapes.

    ``points``: optional (n, 2) [distance, size] of the training samples, drawn over (a) and (b).
    """
    gd, gs = model.distance_grid_, model.size_grid_
    fig = _new_figure(15.0, 4.8)
    axes = fig.subplots(1, 3)
    ext = _extent(gd, gs)
    for ax, tab, title, label in ((axes[0], model.sigma_table_, "(a) σ of the blocking Gaussian", "σ (m)"),
                                  (axes[1], model.A_table_, "(b) A of the blocking Gaussian", "A")):
        im = ax.imshow(tab.T, origin="lower", extent=ext, aspect="auto", cmap="magma", interpolation="nearest")
        if points is not None and len(points):
            pts = np.asarray(points, float)
            ax.scatter(pts[:, 0], pts[:, 1], s=3, c="cyan", alpha=0.5, linewidths=0, label="samples")
        fig.colorbar(im, ax=ax, label=label)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("obstacle distance to the cup (m)")
        ax.set_ylabel("obstacle size (m)")

    # (c) small multiples of B(r) = A exp(−r² / 2σ²), placed at their (distance, size).
    ax = axes[2]
    nd, ns = 5, 5
    ds = np.linspace(gd[0], gd[-1], nd)
    ss = np.linspace(gs[0], gs[-1], ns)
    D, S = np.meshgrid(ds, ss, indexing="ij")
    params = model.predict(np.column_stack([D.ravel(), S.ravel()]))
    step_d = (ds[1] - ds[0]) if nd > 1 else 0.1
    step_s = (ss[1] - ss[0]) if ns > 1 else 0.1
    r_max = 0.6
    r = np.linspace(-r_max, r_max, 121)
    a_max = max(float(params[:, 0].max()), 1e-9)
    for (d, s), (a, sig) in zip(zip(D.ravel(), S.ravel()), params):
        prof = a * np.exp(-r ** 2 / (2 * sig ** 2))
        xs = d + r / r_max * 0.45 * step_d
        ys = s - 0.4 * step_s + prof / a_max * 0.85 * step_s
        ax.plot(xs, ys, color="tab:blue", linewidth=1.2)
        ax.plot([xs[0], xs[-1]], [s - 0.4 * step_s] * 2, color="0.7", linewidth=0.6)
    ax.set_xlim(ds[0] - 0.6 * step_d, ds[-1] + 0.6 * step_d)
    ax.set_ylim(ss[0] - 0.6 * step_s, ss[-1] + 0.6 * step_s)
    ax.set_title(f"(c) B(r) = A exp(−r²/2σ²), |r| ≤ {r_max} m\nheights ∝ A (max {a_max:.2f}), "
                 "widths not to scale", fontsize=9)
    ax.set_xlabel("obstacle distance to the cup (m)")
    ax.set_ylabel("obstacle size (m)")
    fig.suptitle(f"Blocking model ({model.n_samples_} samples, LOESS span {model.span}, "
                 f"Gaussian centred on the {model.centre})", fontsize=10)
    return save_png(fig, path)


def figure_plateau(model, path, size: float = 0.2) -> Path:
    """The per-direction model's base-independent blocking for a cube of side ``size`` m facing the cup.

    Rows: the horizontal and the 45° directions; columns: (a) the hand's sweep (geometry: 1 where
    the hand meets the cube on its way in) and, for a model without the body check, (b) the learned
    plateau h (what else blocks the direction at every base; the grasp re-check has none), over the
    cube's distance to the cup (the training range) and the angle between the direction's azimuth and
    the cube's bearing.
    """
    learns = model.distance_grid_ is not None
    if learns:
        lo, hi = float(model.distance_grid_[0]), float(model.distance_grid_[-1])
    else:
        lo, hi = ((model.provenance_ or {}).get("distance_range") or (0.2, 0.75))[:2]
    gd = np.linspace(float(lo), float(hi), 23)
    phis = np.linspace(-np.pi, np.pi, 73)
    hand = np.zeros((2, gd.size, phis.size))
    learned = np.zeros((2, gd.size, phis.size))
    for i, d in enumerate(gd):
        # bearing b = -φ puts the cube at angle φ from direction 0's (ring 0) / 8's (ring 1) azimuth
        for j, phi in enumerate(phis):
            b = float(AZIMUTH[0] - phi)
            try:
                scene = scene_from_dict(training_scene_dict([
                    {"shape": "box", "position": [d * np.cos(b), d * np.sin(b)], "size": [size] * 3, "yaw": b}]))
            except Exception:  # the cube would overlap the cup
                hand[:, i, j] = np.nan
                learned[:, i, j] = np.nan
                continue
            H = hand_blocked(scene, model.options["padding"], sweep=model.sweep_)[0]
            hand[:, i, j] = H[0], H[8]
            if learns:
                h = model.plateau(np.array([d]), np.array([size]), np.array([b]))[0]
                learned[:, i, j] = h[0], h[8]
    panels = [(hand, "(a) the hand's sweep meets the cube")] + ([(learned, "(b) learned plateau h")] if learns else [])
    fig = _new_figure(5.5 * len(panels), 7.5)
    axes = np.asarray(fig.subplots(2, len(panels))).reshape(2, len(panels))
    ext = (-180.0, 180.0, gd[0], gd[-1])
    for r, ring in enumerate(("horizontal", "45° from above")):
        for c, (tab, title) in enumerate(panels):
            ax = axes[r, c]
            im = ax.imshow(tab[r], origin="lower", extent=ext, aspect="auto", cmap="magma", vmin=0, vmax=1,
                           interpolation="nearest")
            fig.colorbar(im, ax=ax, label="blocked fraction of the bases")
            ax.set_title(f"{title}: {ring} directions", fontsize=9)
            ax.set_xlabel("angle between the direction's azimuth and the cube's bearing (deg)")
            ax.set_ylabel("cube distance to the cup (m)")
    fig.suptitle(f"Base-independent blocking of a {size:.2f} m cube (model: {model.n_samples_} samples; "
                 "white: the cube would overlap the cup)", fontsize=10)
    return save_png(fig, path)
