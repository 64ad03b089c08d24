"""Pictures of ERS maps, in the style of the paper's Figures 2 and 3.

The ERS over the grid of arm base positions is drawn as a heat map (colormap ``jet``: blue low, red
high, fixed range [0, 1]), with the target cup, the obstacles and the table footprint drawn to scale
on top. Matplotlib is used through its object API with the Agg canvas, so no display is needed and
the global pyplot state is never touched. Lengths are metres, angles radians.
"""

from __future__ import annotations

import os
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


def _outline(center, size, yaw: float) -> np.ndarray:
    """Corners (4, 2) of an oriented rectangle: centre (x, y), full size (sx, sy), yaw (rad), from the
    (-sx/2, -sy/2) corner (where the outline's dash pattern starts)."""
    from .placement import rect_corners

    return rect_corners(np.array([center[0]], float), np.array([center[1]], float), np.array([yaw], float),
                        0.5 * float(size[0]), 0.5 * float(size[1]))[0][[2, 3, 0, 1]]


def plot_heatmap(ers_map, scene, path: str | os.PathLike, title: str | None = None) -> Path:
    """Draw ``ers_map`` (an :class:`~ease_of_reach.grid.ErsMap`) over ``scene`` and write a PNG to ``path``.

    The ERS image uses cell edges derived from the map's cell centres; the cup (circle), obstacles
    (boxes as rectangles rotated by their yaw, cylinders as circles) and the table footprint (dashed)
    are drawn to scale; the best cell is marked. The file is written atomically (temporary file in the
    same folder, then a rename: :func:`ease_of_reach.fileio.atomic_paths`). Returns the path.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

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
        _draw_scene(ax, scene)
        if scene.table.footprint is not None:
            handles.append(Line2D([], [], color="black", linestyle="--", label="table footprint"))
        if scene.obstacles:
            handles.append(Patch(facecolor="0.55", edgecolor="black", label="obstacle"))
        handles.append(Patch(facecolor="white", edgecolor="black", label=_target_words(scene)))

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

    return save_png(fig, path)


# ---------------------------------------------------------------------------------------------------
# Placement and evaluation figures (the paper's Figures 2, 6 and 7)
# ---------------------------------------------------------------------------------------------------

def _target_words(scene) -> str:
    """The legend's name of the scene's target(s): "cup" for an upright cylinder, "box" for a box."""
    kinds = {t.shape for t in scene.targets}
    words = "cup" if kinds == {"cylinder"} else "box" if kinds == {"box"} else "target"
    return words + ("s" if len(scene.targets) > 1 else "")


def _draw_scene(ax, scene, with_table: bool = True) -> None:
    from matplotlib.patches import Circle, Polygon

    fp = scene.table.footprint
    if with_table and fp is not None:
        ax.add_patch(Polygon(_outline(fp.center, fp.size, fp.yaw), closed=True, fill=False,
                             edgecolor="black", linestyle="--", linewidth=1.2, zorder=3))
    style = dict(facecolor="0.55", edgecolor="black", linewidth=1.0, alpha=0.9, zorder=4)
    for ob in scene.obstacles:
        if ob.shape == "box":
            ax.add_patch(Polygon(_outline(ob.position, ob.size[:2], ob.yaw), closed=True, **style))
        elif ob.shape == "cylinder":
            ax.add_patch(Circle(tuple(ob.position), ob.radius, **style))
        elif ob.shape == "mesh":  # its convex hull seen from above (what the exact engine checks)
            from scipy.spatial import ConvexHull

            xy = ob.world_hull_xy()
            ax.add_patch(Polygon(xy[ConvexHull(xy).vertices], closed=True, **style))
        else:  # a point cloud: its points from above (every n-th of a large cloud)
            pts = ob.geometry(scene.table.height).points
            pts = pts[:: max(1, len(pts) // 4000)]
            ax.scatter(pts[:, 0], pts[:, 1], s=1.0, color="0.35", linewidths=0, zorder=4)
    cup = dict(facecolor="white", edgecolor="black", linewidth=1.2, zorder=5)
    for t in scene.targets:  # every target (a scene of several: each one's scene draws the others as obstacles)
        if t.shape == "box":
            ax.add_patch(Polygon(_outline(t.position, t.size[:2], t.yaw), closed=True, **cup))
        else:
            ax.add_patch(Circle(tuple(t.position), t.radius, **cup))


def save_png(fig, path: Path) -> Path:
    """Save a matplotlib figure as PNG atomically (:func:`ease_of_reach.fileio.atomic_paths`)."""
    from .fileio import atomic_paths

    with atomic_paths(path) as (tmp,):
        fig.savefig(tmp, format="png")
    return Path(path)


def _ers_image(ax, m, spacing):
    xe, ye = cell_edges(np.asarray(m.x, float), spacing), cell_edges(np.asarray(m.y, float), spacing)
    mesh = ax.pcolormesh(xe, ye, np.asarray(m.ers, float), cmap="jet", vmin=0.0, vmax=1.0, shading="flat")
    ax.set_xlim(xe[0], xe[-1])
    ax.set_ylim(ye[0], ye[-1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    return mesh


def draw_room(ax, room, zorder: float = 1.0, max_cells: int = 800) -> None:
    """The occupied cells of a :class:`~ease_of_reach.room.RoomMap` in dark grey, in the world frame (a
    map larger than ``max_cells`` a side drawn in blocks, a block occupied if any of its cells is)."""
    occ = np.asarray(room.occupied, dtype=bool)
    f = max(1, int(np.ceil(max(occ.shape) / max_cells)))
    if f > 1:
        H, W = occ.shape
        pad = np.pad(occ, ((0, (-H) % f), (0, (-W) % f)), constant_values=True)
        occ = pad.reshape(pad.shape[0] // f, f, pad.shape[1] // f, f).any(axis=(1, 3))
    r = room.resolution * f
    jj, ii = np.meshgrid(np.arange(occ.shape[1] + 1) * r, np.arange(occ.shape[0] + 1) * r)
    X, Y = room.to_world(jj, ii)
    ax.pcolormesh(X, Y, np.ma.masked_where(~occ, occ.astype(float)), cmap="Greys", vmin=0.0, vmax=1.6,
                  shading="flat", zorder=zorder, rasterized=True)


def draw_path(ax, scene, path, zorder: float = 6.5) -> None:
    """A drive path (n, 3) (world x, y, yaw) as a line, the wheelchair's footprint at its start (dotted)."""
    from matplotlib.patches import Polygon

    from .placement import footprint_corners

    P = np.asarray(path, dtype=float)
    ax.plot(P[:, 0], P[:, 1], color="tab:orange", linewidth=1.8, zorder=zorder, label="drive path")
    start = footprint_corners(scene, P[0, 0], P[0, 1], P[0, 2])[0]
    ax.add_patch(Polygon(start, closed=True, fill=False, edgecolor="tab:orange", linestyle=":", linewidth=1.5,
                         zorder=zorder))


#: A placement's picture shows the whole room map when its larger side is at most this many times the view
#: of the grid, the start and the path.
ROOM_VIEW = 2.0


def without_room_label(placement) -> tuple[str, bool]:
    """``(label, reachable)``: the picture's legend entry of a drive search's best pose without the room
    (:attr:`~ease_of_reach.placement.Placement.best_without_drive`) and whether the drive reaches it (a
    pose of the chosen ERS at a longer drive, or one no drive reaches)."""
    from .placement import drive_reaches

    u = placement.best_without_drive
    reach = drive_reaches(placement, u)
    return (f"best without the room (ERS_est {u.ers:.2f}), "
            + ("reachable, a longer drive" if reach else "unreachable")), reach


def plot_placement(ers_map, scene, placement, path) -> Path:
    """Figure 2: the ERS_est heatmap, table, obstacles and the wheelchair drawn at its chosen pose; with a
    drive search (a scene with ``wheelchair.start``), the room's map, the path from the start and the
    start's footprint too, the view widened to hold them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon

    from .placement import footprint_corners

    fig = Figure(figsize=(7.5, 6.5), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    mesh = _ers_image(ax, ers_map, scene.grid.spacing)
    fig.colorbar(mesh, ax=ax, label="ERS (estimate)")
    _draw_scene(ax, scene)
    poses = ([placement.best] if placement.best else []) + list(placement.runners_up)
    for rank, pose in enumerate(poses):
        corners = footprint_corners(scene, pose.x, pose.y, pose.yaw)[0]
        best = rank == 0
        ax.add_patch(Polygon(corners, closed=True, fill=best, facecolor=(1, 1, 1, 0.35), edgecolor="white" if best else "0.85",
                             linewidth=2.0 if best else 1.0, linestyle="-" if best else ":", zorder=6))
        # heading arrow
        L = scene.wheelchair.size[0] / 2
        ax.annotate("", xy=(pose.x + L * np.cos(pose.yaw), pose.y + L * np.sin(pose.yaw)), xytext=(pose.x, pose.y),
                    arrowprops=dict(arrowstyle="->", color="white" if best else "0.85"), zorder=7)
        ax.plot([pose.base_xy[0]], [pose.base_xy[1]], marker="*" if best else "o", markersize=14 if best else 6,
                color="white", markeredgecolor="black", zorder=8, linestyle="none")
    drive = getattr(placement, "drive", None)
    handles = []
    if placement.best:
        b = placement.best
        title = f"Wheelchair placement: arm base ({b.base_xy[0]:.2f}, {b.base_xy[1]:.2f}) m, ERS_est {b.ers:.2f}"
        if getattr(placement, "path_length", None) is not None:
            title += f"\ndriven {placement.path_length:.2f} m from the start"
        ax.set_title(title)
    elif drive is not None:
        ax.set_title("Wheelchair placement: no reachable pose reaches the cup")
    else:
        ax.set_title("Wheelchair placement: no possible pose reaches the cup")
    lim = max(abs(np.asarray(ers_map.x)).max(), abs(np.asarray(ers_map.y)).max()) + 0.6
    cx, cy = scene.target.position
    lo, hi = np.array([cx - lim, cy - lim]), np.array([cx + lim, cy + lim])
    if drive is not None:
        draw_room(ax, drive.room)
        pts = [np.asarray(drive.start[:2])[None]]
        if getattr(placement, "path", None) is not None:
            draw_path(ax, scene, placement.path)
            pts.append(np.asarray(placement.path)[:, :2])
        else:
            draw_path(ax, scene, np.array([drive.start]))
        u = placement.best_without_drive
        if u is not None and (placement.best is None or (u.x, u.y, u.yaw) != (placement.best.x, placement.best.y,
                                                                              placement.best.yaw)):
            label, reach = without_room_label(placement)
            colour = "tab:gray" if reach else "red"
            corners = footprint_corners(scene, u.x, u.y, u.yaw)[0]
            ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor=colour, linestyle="--", linewidth=1.5,
                                 zorder=6))
            pts.append(corners)
            handles.append(Line2D([], [], color=colour, linestyle="--", label=label))
        handles[:0] = [Line2D([], [], color="tab:orange", label="drive path"),
                       Line2D([], [], color="tab:orange", linestyle=":", label="start")]
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, fontsize="small",
                  frameon=False)
        P = np.concatenate(pts)
        lo, hi = np.minimum(lo, P.min(0) - 0.8), np.maximum(hi, P.max(0) + 0.8)
        # the whole room where it is not much larger than that (its walls and doors, where the chair could go;
        # an apartment's map would shrink the table to a speck)
        E = np.asarray(drive.room.extent_world()) if getattr(drive, "room", None) is not None else None
        if E is not None and float(max(E.max(0) - E.min(0))) <= ROOM_VIEW * float(max(hi - lo)):
            lo, hi = np.minimum(lo, E.min(0)), np.maximum(hi, E.max(0))
    side = float(max(hi - lo))
    mid = (lo + hi) / 2
    ax.set_xlim(mid[0] - side / 2, mid[0] + side / 2)
    ax.set_ylim(mid[1] - side / 2, mid[1] + side / 2)
    fig.tight_layout()
    return save_png(fig, path)


def plot_exact_vs_estimate(exact, est, scene, path) -> Path:
    """Figure 6: ERS_act above ERS_est, same colour scale."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.0, 10.5), dpi=100)
    FigureCanvasAgg(fig)
    for k, (m, name) in enumerate(((exact, "(a) actual ERS (exact)"), (est, "(b) estimated ERS"))):
        ax = fig.add_subplot(2, 1, k + 1)
        mesh = _ers_image(ax, m, scene.grid.spacing)
        _draw_scene(ax, scene)
        ax.set_title(name)
        fig.colorbar(mesh, ax=ax, label="ERS")
    fig.tight_layout()
    return save_png(fig, path)


def plot_error_types(exact, est, scene, path) -> Path:
    """Figure 7: where the estimate is right (both positive: dot), Type 2 (triangle) and Type 3 (square)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .metrics import AGREE, TYPE1, TYPE2, TYPE3, error_types

    t = error_types(est.ers, exact.ers)
    X, Y = np.meshgrid(np.asarray(exact.x, float), np.asarray(exact.y, float))
    fig = Figure(figsize=(6.5, 6.0), dpi=110)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    _draw_scene(ax, scene)
    both = (t == AGREE) | (t == TYPE1)
    ax.plot(X[both], Y[both], "o", color="0.2", markersize=3, linestyle="none", label=f"both > 0 ({both.sum()})")
    ax.plot(X[t == TYPE2], Y[t == TYPE2], "^", color="tab:red", markersize=8, linestyle="none",
            label=f"Type 2: act > 0, est = 0 ({(t == TYPE2).sum()})")
    ax.plot(X[t == TYPE3], Y[t == TYPE3], "s", color="tab:blue", markersize=7, fillstyle="none", linestyle="none",
            label=f"Type 3: act = 0, est > 0 ({(t == TYPE3).sum()})")
    s = scene.grid.spacing
    ax.set_xlim(X.min() - s, X.max() + s)
    ax.set_ylim(Y.min() - s, Y.max() + s)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("Errors of the estimate (no mark: both zero)")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize="small", frameon=False, ncol=1)
    fig.tight_layout()
    return save_png(fig, path)
