"""Which approach directions an obstacle blocks at *every* base: the hand's sweep near the cup.

The hand (``j2s6s200_link_6`` and the fingers, all on joint 6) is rigidly attached to the
end-effector frame, and the pre-grasp and grasp poses of a direction do not depend on where the arm
base is (:mod:`ease_of_reach.grasps`). So the volume the hand sweeps along the straight approach of
direction k, from the pre-grasp to the grasp, is the same for every base, and an obstacle that meets
it removes direction k from the whole map. This is the "plateau" of blocking the paper's Gaussian
blocking functions cannot represent (docs/BLOCKING.md): an obstacle 0.3 m beside the cup takes the
one or two directions that come from its side at every base, near or far.

Only the top grasp's roll depends on the base (its fingers close across the bearing from the cup to
the base), so its sweep is tabulated for :data:`TOP_BINS` bearings.

The sweep is a cloud of points: the vertices of the links' convex hulls (the same hulls the exact
engine checks) at every approach step (``approach_step``, 1 cm), on a 1 cm lattice. An obstacle blocks
a direction when one of its points lies inside the obstacle inflated by the engine's padding. It is
a test for an estimate, not a safety check (a box edge could slip between two points; obstacles are
10 cm or more). Points are relative to the grasp point (the cup's axis, half-way up the cup), world
axes, metres.
"""

from __future__ import annotations

import functools

import numpy as np

from ..grasps import N_DIRECTIONS, grasp_poses

#: Bearings (from the cup to the base) at which the top grasp's sweep is tabulated, over 2π.
TOP_BINS = 36
#: Lattice (m) the sweep's points are rounded to (and deduplicated on).
LATTICE = 0.01
TOP = N_DIRECTIONS - 1


@functools.lru_cache(maxsize=1)
def hand_points_ee() -> np.ndarray:
    """Hull vertices (n, 3) of the hand's links (everything on joint 6), end-effector frame, m."""
    from ..arm.model import load_arm
    from ..arm.spheres import _vertices

    arm = load_arm(convex=True)
    ee = arm.model.frames[arm.ee_frame_id]
    j6 = ee.parentJoint
    joint_T_ee = ee.placement
    pts = []
    for g in arm.collision_model.geometryObjects:
        if g.parentJoint != j6:
            continue
        ee_T_geom = joint_T_ee.inverse() * g.placement
        v = _vertices(g.geometry)
        pts.append(v @ ee_T_geom.rotation.T + ee_T_geom.translation)
    return np.vstack(pts)


def _lattice(points: np.ndarray) -> np.ndarray:
    """The points rounded to the lattice, each lattice point once."""
    q = np.round(points / LATTICE).astype(np.int64) + (1 << 20)  # non-negative, < 2^21 for |p| < 10 km
    key = np.unique((q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2])
    mask = (1 << 21) - 1
    q = np.column_stack([key >> 42, (key >> 21) & mask, key & mask]) - (1 << 20)
    return q.astype(float) * LATTICE


@functools.lru_cache(maxsize=4)
def hand_sweeps(standoff: float = 0.10, approach_step: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """The sweeps of every direction, stacked: ``(points (n, 3), direction (n,))``.

    Directions 0–15 as they are; the top grasp (16) once per bearing bin ``b`` of :data:`TOP_BINS`,
    with direction index ``16 + b``. Points relative to the grasp point, world axes, m.
    """
    n_steps = max(1, int(np.ceil(standoff / approach_step)))
    offsets = np.linspace(standoff, 0.0, n_steps + 1)
    P = hand_points_ee()
    out_p, out_d = [], []

    def sweep(T):  # T: (n_offsets, 4, 4) world_T_ee relative to the grasp point
        return _lattice(np.vstack([P @ t[:3, :3].T + t[:3, 3] for t in T]))

    T = grasp_poses(np.zeros(3), 0.0, standoff, offsets)
    for k in range(TOP):
        s = sweep(T[k])
        out_p.append(s)
        out_d.append(np.full(len(s), k))
    for b in range(TOP_BINS):
        beta = 2 * np.pi * b / TOP_BINS
        s = sweep(grasp_poses(np.zeros(3), beta, standoff, offsets)[TOP])
        out_p.append(s)
        out_d.append(np.full(len(s), TOP + b))
    pts, d = np.vstack(out_p), np.concatenate(out_d)
    pts.flags.writeable = False
    d.flags.writeable = False
    return pts, d


@functools.lru_cache(maxsize=4)
def _sweep_columns(standoff: float, approach_step: float):
    """The sweeps seen from above: per (column, lattice cell in x, y) the lowest point's height.

    Obstacles are vertical prisms standing on the table, so a point meets one exactly when its
    (x, y) is in the footprint and the lowest point above that (x, y) is below the obstacle's top.
    Returns ``(xy (m, 2), z_low (m,), column (m,), radius, start, end, lo, hi, z_min)``, sorted by
    column; ``radius``: the farthest (x, y) from the grasp point's vertical, m; per column: its
    points ``start:end``, their (x, y) bounding box ``lo``, ``hi`` and lowest height ``z_min``.
    """
    pts, d = hand_sweeps(standoff, approach_step)
    key = np.column_stack([d, np.round(pts[:, :2] / LATTICE).astype(np.int64)])
    order = np.lexsort((pts[:, 2], key[:, 2], key[:, 1], key[:, 0]))
    key, z = key[order], pts[order, 2]
    first = np.ones(len(key), dtype=bool)
    first[1:] = np.any(key[1:] != key[:-1], axis=1)  # the lowest point of each (column, x, y)
    xy = key[first, 1:].astype(float) * LATTICE
    col = key[first, 0].copy()
    cols = np.arange(TOP + TOP_BINS)
    start = np.searchsorted(col, cols)
    end = np.append(start[1:], len(col))
    lo = np.array([xy[a:b].min(axis=0) for a, b in zip(start, end)])
    hi = np.array([xy[a:b].max(axis=0) for a, b in zip(start, end)])
    zmin = np.array([z[first][a:b].min() for a, b in zip(start, end)])
    out = (xy, z[first].copy(), col, float(np.hypot(xy[:, 0], xy[:, 1]).max()), start, end, lo, hi, zmin)
    for a in out:
        if isinstance(a, np.ndarray):
            a.flags.writeable = False
    return out


@functools.lru_cache(maxsize=4)
def _column_index(standoff: float, approach_step: float) -> tuple[np.ndarray, ...]:
    """Per column, the indices of its points in :func:`_sweep_columns`'s arrays."""
    start, end = _sweep_columns(float(standoff), float(approach_step))[4:6]
    return tuple(np.arange(a, b) for a, b in zip(start, end))


def hand_blocked(scene, padding: float = 0.01, standoff: float = 0.10, approach_step: float = 0.01) -> np.ndarray:
    """Which sweeps each obstacle of ``scene`` meets: bool ``(n_obstacles, 16 + TOP_BINS)``.

    Column k < 16 is direction k; column 16 + b the top grasp seen from bearing bin b
    (:func:`top_bin`). Obstacles are inflated by ``padding`` m, as in the exact engine.
    """
    xy, z_low, col, radius, start, end, lo, hi, zmin = _sweep_columns(float(standoff), float(approach_step))
    n_cols = TOP + TOP_BINS
    t = scene.target
    g = np.array([t.position[0], t.position[1], scene.table.height + t.height / 2])
    dz = g[2] - scene.table.height  # the grasp point's height above the table top
    out = np.zeros((len(scene.obstacles), n_cols), dtype=bool)
    for i, o in enumerate(scene.obstacles):
        rx, ry = o.position[0] - g[0], o.position[1] - g[1]
        if o.shape == "box":
            hx, hy, top = o.size[0] / 2 + padding, o.size[1] / 2 + padding, o.size[2] + padding
            bound = np.hypot(hx, hy)
        else:
            top, bound = o.height + padding, o.radius + padding
        if np.hypot(rx, ry) - bound > radius:
            continue  # too far from the cup for the hand to meet it
        cand = np.nonzero((lo[:, 0] <= rx + bound) & (hi[:, 0] >= rx - bound) & (lo[:, 1] <= ry + bound)
                          & (hi[:, 1] >= ry - bound) & (zmin + dz <= top))[0]
        if len(cand) == 0:
            continue
        idx = np.concatenate([_column_index(standoff, approach_step)[k] for k in cand])
        x, y = xy[idx, 0] - rx, xy[idx, 1] - ry
        if o.shape == "box":
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            inside = (np.abs(c * x + s * y) <= hx) & (np.abs(-s * x + c * y) <= hy)
        else:
            inside = x * x + y * y <= bound * bound
        inside &= z_low[idx] + dz <= top
        out[i, col[idx[inside]]] = True
    return out


def top_bin(bearing: np.ndarray) -> np.ndarray:
    """The :data:`TOP_BINS` bin (int array) of bearings (rad) from the cup to the base."""
    b = np.round(np.mod(np.asarray(bearing, dtype=float), 2 * np.pi) / (2 * np.pi / TOP_BINS)).astype(int)
    return b % TOP_BINS
