"""Pictures of ERS maps, in the style of the paper's Figures 2 and 3.

The ERS over the grid of arm base positions is drawn as a heat map (colormap ``jet``: blue low, red
high, fixed range [0, 1]), with the target cup, the obstacles and the table footprint drawn to scale
on top. Matplotlib is used through its object API with the Agg canvas, so no display is needed and
the global pyplot state is never touched. Lengths are metres, angles radians.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["cell_edges", "plot_heatmap"]


def cell_edges(centres: np.ndarray, spacing: float | None = None) -> np.ndarray:
    """Cell boundaries (n + 1,) from cell centres (n,): midpoints, the ends extended by half a cell.

    ``spacing`` (m) is only used when there is a single cell (default 1.0 then).
    """
    c = np.asarray(centres, dtype=float)
    if c.size == 0:
        raise ValueError("no cell centres")
    if c.size == 1:
        h = 0.5 * (spacing if spacing is not None else 1.0)
        return np.array([c[0] - h, c[0] + h])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])


def _rect_corners(center, size, yaw: float) -> np.ndarray:
    """Corners (4, 2) of an oriented rectangle: centre (x, y), full size (sx, sy), yaw (rad)."""
    cx, cy = float(center[0]), float(center[1])
    hx, hy = 0.5 * float(size[0]), 0.5 * float(size[1])
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def plot_heatmap(ers_map, scene, path: str | os.PathLike, title: str | None = None) -> Path:
    """Draw ``ers_map`` (an :class:`~ease_of_reach.grid.ErsMap`) over ``scene`` and write a PNG to ``path``.

    The ERS image uses cell edges derived from the map's cell centres; the cup (circle), obstacles
    (boxes as rectangles rotated by their yaw, cylinders as circles) and the table footprint (dashed)
    are drawn to scale; the best cell is marked. The file is written atomically (temporary file in the
    same folder, then :func:`os.replace`). Returns the path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Patch, Polygon

    path = Path(path)
    x = np.asarray(ers_map.x, dtype=float)
    y = np.asarray(ers_map.y, dtype=float)
    ers = np.asarray(ers_map.ers, dtype=float)
    spacing = float(scene.grid.spacing) if scene is not None else None
    xe, ye = cell_edges(x, spacing), cell_edges(y, spacing)

    fig = Figure(figsize=(7.0, 6.0), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    mesh = ax.pcolormesh(xe, ye, ers, cmap="jet", vmin=0.0, vmax=1.0, shading="flat")
    fig.colorbar(mesh, ax=ax, label="ERS")

    handles = []
    if scene is not None:
        fp = scene.table.footprint
        if fp is not None:
            ax.add_patch(Polygon(_rect_corners(fp.center, fp.size, fp.yaw), closed=True, fill=False,
                                 edgecolor="black", linestyle="--", linewidth=1.5, zorder=3))
            handles.append(Line2D([], [], color="black", linestyle="--", label="table footprint"))
        obstacle_style = dict(facecolor="0.55", edgecolor="black", linewidth=1.0, alpha=0.9, zorder=4)
        for ob in scene.obstacles:
            if ob.shape == "box":
                ax.add_patch(Polygon(_rect_corners(ob.position, ob.size[:2], ob.yaw), closed=True, **obstacle_style))
            else:
                ax.add_patch(Circle(tuple(ob.position), ob.radius, **obstacle_style))
        if scene.obstacles:
            handles.append(Patch(facecolor="0.55", edgecolor="black", label="obstacle"))
        t = scene.target
        ax.add_patch(Circle(tuple(t.position), t.radius, facecolor="white", edgecolor="black", linewidth=1.2,
                            zorder=5))
        handles.append(Patch(facecolor="white", edgecolor="black", label="cup"))

    if ers.size and float(np.nanmax(ers)) > 0:
        iy, ix = np.unravel_index(int(np.nanargmax(ers)), ers.shape)
        ax.plot([x[ix]], [y[iy]], marker="*", markersize=14, color="white", markeredgecolor="black", zorder=6,
                linestyle="none")
        handles.append(Line2D([], [], marker="*", markersize=10, color="white", markeredgecolor="black",
                              linestyle="none", label=f"best base, ERS {float(ers[iy, ix]):.2f}"))

    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if title is None:
        kind = getattr(ers_map, "kind", "")
        title = f"Ease-of-Reach Score ({kind})" if kind else "Ease-of-Reach Score"
    ax.set_title(title)
    if handles:
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=len(handles),
                  fontsize="small", frameon=False)
    fig.tight_layout()

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=path.suffix or ".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format=(path.suffix[1:] or "png").lower())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp creates 0600
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path
