"""Which approach directions an obstacle blocks at *every* base: the hand's sweep near the cup.

The hand (every link on the grasp frame's joint: the JACO's link 6 and fingers) is rigidly attached to the
end-effector frame, and the pre-grasp and grasp poses of a direction do not depend on where the arm
base is (:mod:`ease_of_reach.grasps`). So the volume the hand sweeps along the straight approach of
direction k, from the pre-grasp to the grasp (contact) pose, is the same for every base, and an obstacle that meets
it removes direction k from the whole map. This is the "plateau" of blocking the paper's Gaussian
blocking functions cannot represent (docs/BLOCKING.md): an obstacle 0.3 m beside the cup takes the
one or two directions that come from its side at every base, near or far.

Only the top grasp's roll depends on the base (its fingers close across the bearing from the cup to
the base), so its sweep is tabulated for :data:`TOP_BINS` bearings. The sweep follows the exact
engine's approach: from ``s* + standoff`` to ``s*`` before the axis pose, ``s*`` the contact stop of
the open hand against the default scene's cup (:mod:`ease_of_reach.arm.contact`; the estimate's models
are fitted on that cup). Approximation: the top column of bearing b stands for the engine's roll 0
only (fingers across the bearing); the exact engine also tries ``top_rolls - 1`` other rolls and
calls the top grasp blocked only when all are, so the estimate may call a top grasp hand-blocked that
another roll saves (the estimate's sweep format and the shipped models are unchanged).

The sweep is a cloud of points: the vertices of the links' convex hulls (the same hulls the exact
engine checks) at every approach step (``approach_step``, 1 cm), thinned to the lowest point in each
:data:`LATTICE` (2.5 mm) cell of the plane (:class:`HandSweep`). An obstacle blocks a direction when one of its
points lies inside the obstacle inflated by the engine's padding. It is a test for an estimate, not a
safety check (a box edge could slip between two points; obstacles are 10 cm or more). Points are
relative to the grasp point (the cup's axis, half-way up the cup), world axes, metres.
"""

from __future__ import annotations


import functools

import numpy as np

from ..grasps import N_DIRECTIONS, approach_directions, approach_offsets, grasp_point, grasp_poses
from ..memo import cached

#: Bearings (from the cup to the base) at which the top grasp's sweep is tabulated, over 2π.
TOP_BINS = 36
#: Cell (m) of the plane in which the sweep keeps its lowest point, 2.5 mm: at 1 cm the thinning
#: drops a finger's outermost vertices (in the scene mixed06 a finger tip 1.1 mm deep in a padded
#: cylinder, whose nearest kept point was 2 mm outside), and the estimate's mean ARE was 0.034 on
#: Table 1 against 0.027 at 5 mm and 2.5 mm (chosen on the validation families: "around" 0.0255 /
#: 0.0243 / 0.0220 at 10 / 5 / 2.5 mm; CHANGELOG.md, "the hand's sweep on a 2.5 mm lattice"). 66,000
#: points against 8,700 at 1 cm: an estimate with nothing cached 1.7 ms against 0.85.
LATTICE = 0.0025
TOP = N_DIRECTIONS - 1


def target_scene(target_json: str | None = None):
    """The default scene, its target replaced by ``target_json`` (a target's fields as JSON, position
    ignored: the target stands where the cup does) when given."""
    import json

    from ..scene import load_default_scene, scene_from_dict

    scene = load_default_scene()
    if target_json is None:
        return scene
    t = dict(json.loads(target_json))
    t["position"] = list(scene.target.position)
    return scene_from_dict({**scene.to_dict(), "target": t, "obstacles": []}, source="<target>")


def sweep_target_key(scene) -> str | None:
    """``target_json`` of :func:`urdf_sweep` for ``scene``'s target (its fields but its position and
    weight), or None for the default scene's cup (the sweep a model file carries)."""
    import json

    from ..scene import load_default_scene

    def fields(t):  # its geometry: not where it stands, nor its weight among several targets
        d = t.model_dump(mode="json", exclude_defaults=True)
        d.pop("position", None)
        d.pop("weight", None)
        return d

    mine = fields(scene.target)
    return None if mine == fields(load_default_scene().target) else json.dumps(mine, sort_keys=True)


@cached("blocking.hand._hand_contact", 8, "the open hand's contact test against a target per arm, padding and target")
def _hand_contact(arm_name: str | None, padding: float, target_json: str | None):
    """(the engine's :class:`~ease_of_reach.arm.contact.HandContact` of the open hand against the
    target of :func:`target_scene`, that scene's grasp point (m, world))."""
    from ..arm.contact import HandContact, contact_target
    from ..arm.model import shared_arm

    scene = target_scene(target_json)
    return HandContact(shared_arm(arm_name), *contact_target(scene, padding)), grasp_point(scene)


@cached("blocking.hand.contact_stops", 8, "the contact stop of each direction (17,) per arm, padding and target")
def contact_stops(arm_name: str | None = None, padding: float = 0.01, target_json: str | None = None) -> np.ndarray:
    """The contact stop ``s*`` (m, (17,)) of every direction (the top grasp at roll 0) against the
    default scene's cup (or the target ``target_json``, :func:`target_scene`), as the exact engine
    computes it (:class:`~ease_of_reach.arm.contact.HandContact`)."""
    hc, p = _hand_contact(arm_name, padding, target_json)
    T = grasp_poses(p, 0.0, 0.0, [0.0])
    D = approach_directions()
    return np.array([hc.contact_offset(T[k, 0], D[k]) for k in range(N_DIRECTIONS)])


@cached("blocking.hand.top_contact_stops", 8, "the top grasp's contact stop per bearing bin per arm, padding and target")
def top_contact_stops(arm_name: str | None = None, padding: float = 0.01, target_json: str | None = None) -> np.ndarray:
    """The top grasp's contact stop ``s*`` (m, (TOP_BINS,)) at roll 0 from each bearing bin of
    :data:`TOP_BINS` (as :func:`contact_stops`' last entry, which is bearing 0): the same for a
    cylinder, which looks the same from every bearing; a box target's, per bin, as the engine computes
    it per bearing (its fingers close across the box at another angle)."""
    if target_scene(target_json).target.shape == "cylinder":
        return np.full(TOP_BINS, contact_stops(arm_name, padding, target_json)[TOP])
    hc, p = _hand_contact(arm_name, padding, target_json)
    D = approach_directions()
    out = np.empty(TOP_BINS)
    for b in range(TOP_BINS):
        T = grasp_poses(p, 2 * np.pi * b / TOP_BINS, 0.0, [0.0])
        out[b] = hc.contact_offset(T[TOP, 0], D[TOP])
    return out


def hand_points_ee(arm_name: str | None = None) -> np.ndarray:
    """Hull vertices (n, 3) of the hand's links
    (:func:`~ease_of_reach.arm.opening.hand_geometries_ee`, stacked), grasp frame, m."""
    from ..arm.opening import hand_geometries_ee

    return np.vstack(hand_geometries_ee(arm_name))


def hand_sweeps(standoff: float = 0.10, approach_step: float = 0.01,
                arm: str | None = None, target_json: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The sweeps of every direction, stacked: ``(points (n, 3), direction (n,))``.

    Directions 0–15 as they are; the top grasp (16) once per bearing bin ``b`` of :data:`TOP_BINS`,
    with direction index ``16 + b``. Points relative to the grasp point, world axes, m. The approach
    stops where the open hand touches the default cup, or the target ``target_json`` (the top grasp
    at each bin's own stop: :func:`top_contact_stops`).
    """
    offsets = contact_stops(arm, target_json=target_json)[:, None] + approach_offsets(standoff, approach_step)[None, :]
    P = hand_points_ee(arm)
    out_p, out_d = [], []

    def sweep(T):  # T: (n_offsets, 4, 4) world_T_ee relative to the grasp point
        return np.vstack([P @ t[:3, :3].T + t[:3, 3] for t in T])

    T = grasp_poses(np.zeros(3), 0.0, standoff, offsets)
    for k in range(TOP):
        s = sweep(T[k])
        out_p.append(s)
        out_d.append(np.full(len(s), k))
    top = top_contact_stops(arm, target_json=target_json)[:, None] + approach_offsets(standoff, approach_step)[None, :]
    for b in range(TOP_BINS):
        beta = 2 * np.pi * b / TOP_BINS
        offsets[TOP] = top[b]  # the top grasp's stop from this bearing (a box target's differs)
        s = sweep(grasp_poses(np.zeros(3), beta, standoff, offsets)[TOP])
        out_p.append(s)
        out_d.append(np.full(len(s), TOP + b))
    return np.vstack(out_p), np.concatenate(out_d)


class HandSweep:
    """The sweeps seen from above: per (column, :data:`LATTICE` cell of the plane) the lowest point.

    Obstacles are vertical prisms standing on the table, so the lowest point above an (x, y) is the
    one that meets an obstacle first. Keeping one real point per cell (not the cell's centre)
    never marks a direction blocked that the hull's vertices do not reach; on the 1300 dataset
    samples no direction it marks had a surviving base (at 1 cm; rounding to the cells' centres: 58
    of 2936).

    ``xy`` (m, 2), ``z`` (m,): the points (m, relative to the grasp point), sorted by ``column``
    (m,) int: direction k < 16, or 16 + b for the top grasp seen from bearing bin b. A model file
    carries them (:mod:`~ease_of_reach.blocking.directional`), so an estimate needs neither the URDF
    nor pinocchio.
    """

    def __init__(self, xy: np.ndarray, z: np.ndarray, column: np.ndarray):
        self.xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        self.z = np.asarray(z, dtype=float).reshape(-1)
        self.column = np.asarray(column, dtype=np.int64).reshape(-1)
        n_cols = TOP + TOP_BINS
        if not (len(self.xy) == len(self.z) == len(self.column)) or len(self.column) == 0:
            raise ValueError("xy, z and column must have the same, non-zero length")
        if np.any(np.diff(self.column) < 0) or self.column[0] < 0 or self.column[-1] >= n_cols:
            raise ValueError(f"column must be sorted, in [0, {n_cols})")
        start = np.searchsorted(self.column, np.arange(n_cols))
        end = np.append(start[1:], len(self.column))
        if np.any(end <= start):
            raise ValueError("every column needs at least one point")
        self.index = tuple(np.arange(a, b) for a, b in zip(start, end))
        self._start, self._end = start.astype(np.int64), end.astype(np.int64)
        self.lo = np.array([self.xy[i].min(axis=0) for i in self.index])
        self.hi = np.array([self.xy[i].max(axis=0) for i in self.index])
        self.z_min = np.array([self.z[i].min() for i in self.index])

    @functools.cached_property
    def by_height(self) -> tuple[np.ndarray, np.ndarray]:
        """``(xy, z)``: the points of each column (its slots unchanged) ordered by height, lowest first,
        for the compiled test (:func:`~ease_of_reach.arm.kernels.hand_columns`), which stops a column at
        its first point above an obstacle."""
        order = np.lexsort((self.z, self.column))  # by column, then by z (the columns are sorted already)
        return np.ascontiguousarray(self.xy[order]), np.ascontiguousarray(self.z[order])

    @classmethod
    def from_urdf(cls, standoff: float = 0.10, approach_step: float = 0.01, decimals: int = 4,
                  arm: str | None = None, target_json: str | None = None) -> "HandSweep":
        """From the hulls of arm ``arm`` (a scene's ``arm.name``; :func:`hand_sweeps`, for the default
        cup or the target ``target_json``); coordinates rounded to ``decimals`` (0.1 mm)."""
        pts, d = hand_sweeps(standoff, approach_step, arm, target_json)
        d = np.asarray(d, dtype=np.int64)
        # the lowest point of each (column, lattice x, lattice y), the first of equal ones: one int key,
        # ordered as the triple is, sorted stably (a radix sort), then each run's minimum (a tenth of
        # the time of sorting the 1.4 million points by the triple and the height)
        ij = np.round(pts[:, :2] / LATTICE).astype(np.int64)
        lo = ij.min(axis=0)
        span = ij.max(axis=0) - lo + 1
        key = (d * span[0] + (ij[:, 0] - lo[0])) * span[1] + (ij[:, 1] - lo[1])
        order = np.argsort(key, kind="stable")
        ks, zs = key[order], pts[order, 2]
        starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]])
        lowest = np.flatnonzero(zs == np.repeat(np.minimum.reduceat(zs, starts), np.diff(np.r_[starts, len(ks)])))
        run = np.searchsorted(starts, lowest, side="right") - 1
        pick = order[lowest[np.r_[True, run[1:] != run[:-1]]]]  # sorted by key: by column, x, y
        return cls(np.round(pts[pick, :2], decimals), np.round(pts[pick, 2], decimals), d[pick])


def urdf_sweep(standoff: float = 0.10, approach_step: float = 0.01, arm: str | None = None,
               target_json: str | None = None) -> HandSweep:
    """:meth:`HandSweep.from_urdf`, computed once per process, settings, arm and target (about a
    second; ``target_json`` of :func:`sweep_target_key`, None for the default cup): the same object for
    the same arguments however they are passed."""
    return _urdf_sweep(float(standoff), float(approach_step), arm, target_json)


@cached("blocking.hand._urdf_sweep", 8, "the hand's sweep (its hulls along the approach) per arm, standoff, step and target")
def _urdf_sweep(standoff: float, approach_step: float, arm: str | None, target_json: str | None) -> HandSweep:
    if target_json is None:  # the default cup's: the model file carries it, computed for training alone
        return HandSweep.from_urdf(standoff, approach_step, arm=arm, target_json=target_json)
    path, key = _sweep_file(standoff, approach_step, arm, target_json)
    got = _read_sweep(path, key)
    if got is None:
        got = HandSweep.from_urdf(standoff, approach_step, arm=arm, target_json=target_json)
        _write_sweep(path, key, got)
    return got


#: Version of the sweep files' layout and of what they hold (part of their key): raised with any change of
#: how a sweep is computed (:func:`hand_sweeps`, :meth:`HandSweep.from_urdf`), so that no file of the code
#: before is read. A user arm's mesh files are not hashed (as for the empty maps: after editing them,
#: clear the cache).
SWEEP_FORMAT = 1


def _sweep_file(standoff: float, approach_step: float, arm: str | None, target_json: str):
    """``(path, key)`` of the cached sweep of ``arm`` to the target ``target_json``: ``<cache>/sweep-<hash>.npz``
    (``<cache>``: ``$ERS_CACHE_DIR`` or ``~/.cache/ease_of_reach``), the key what the sweep depends on (the
    arm's identity: its URDF and file, as the empty maps' keys; the libraries' versions; the settings; the
    target's geometry)."""
    import hashlib
    import json

    from ..arm.catalog import describe_arm
    from ..exact.cache import library_versions
    from ..fileio import default_cache_dir

    key = json.dumps({"format": SWEEP_FORMAT, "arm": describe_arm(arm).identity(), "versions": library_versions(),
                      "standoff": standoff, "approach_step": approach_step, "target": target_json}, sort_keys=True)
    return default_cache_dir() / f"sweep-{hashlib.sha256(key.encode()).hexdigest()[:20]}.npz", key


def _read_sweep(path, key: str) -> HandSweep | None:
    """The sweep kept at ``path`` if it is there, readable and of ``key``, else None (then computed again)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            if str(f["key"]) != key:
                return None
            return HandSweep(f["xy"], f["z"], f["column"])
    except (OSError, KeyError, ValueError):
        return None


def _write_sweep(path, key: str, sweep: HandSweep) -> None:
    """Keep ``sweep`` at ``path`` (atomically; a folder that cannot be written is skipped: computed again)."""
    from ..fileio import atomic_paths

    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_paths(path) as (tmp,):
            np.savez(tmp, key=np.array(key), xy=sweep.xy, z=sweep.z, column=sweep.column)
    except OSError:
        pass


def hand_blocked(scene, padding: float = 0.01, standoff: float = 0.10, approach_step: float = 0.01,
                 sweep: HandSweep | None = None, obstacles=None) -> np.ndarray:
    """Which sweeps each obstacle of ``scene`` meets: bool ``(n_obstacles, 16 + TOP_BINS)``.

    Column k < 16 is direction k; column 16 + b the top grasp seen from bearing bin b
    (:func:`top_bin`). Obstacles are inflated by ``padding`` m, as in the exact engine. ``sweep``:
    the sweeps to use (default: :func:`urdf_sweep` of the scene's arm for ``standoff`` and
    ``approach_step``, stopping at the default cup whatever the scene's target: pass
    ``urdf_sweep(..., sweep_target_key(scene))`` for another target, as the estimate does).
    ``obstacles``: these instead of the scene's (each row depends only on its obstacle, the grasp
    point and the table's height).
    """
    from ..arm import kernels

    sw = urdf_sweep(float(standoff), float(approach_step), scene.arm.name) if sweep is None else sweep
    xy, z_low, col, lo, hi, zmin = sw.xy, sw.z, sw.column, sw.lo, sw.hi, sw.z_min
    n_cols = TOP + TOP_BINS
    g = grasp_point(scene)
    dz = g[2] - scene.table.height  # the grasp point's height above the table top
    obstacles = scene.obstacles if obstacles is None else obstacles
    out = np.zeros((len(obstacles), n_cols), dtype=bool)
    for i, o in enumerate(obstacles):
        if o.shape == "mesh":
            out[i] = _mesh_hits(sw, o, g, scene.table.height, padding)
            continue
        rx, ry = o.position[0] - g[0], o.position[1] - g[1]
        if o.shape == "box":
            hx, hy, top = o.size[0] / 2 + padding, o.size[1] / 2 + padding, o.size[2] + padding
            bound = np.hypot(hx, hy)
        else:
            top, bound = o.height + padding, o.radius + padding
        cand = np.nonzero((lo[:, 0] <= rx + bound) & (hi[:, 0] >= rx - bound) & (lo[:, 1] <= ry + bound)
                          & (hi[:, 1] >= ry - bound) & (zmin + dz <= top))[0]
        if len(cand) == 0:
            continue
        c, s = (np.cos(o.yaw), np.sin(o.yaw)) if o.shape == "box" else (1.0, 0.0)
        hx_, hy_ = (hx, hy) if o.shape == "box" else (0.0, 0.0)
        hit = kernels.hand_columns(*sw.by_height, sw._start, sw._end, cand, 0 if o.shape == "box" else 1, rx, ry,
                                   c, s, hx_, hy_, bound * bound, dz, top)
        if hit is not None:  # the same test point by point, each column to its first point that meets it
            out[i, cand[hit]] = True
            continue
        idx = np.concatenate([sw.index[k] for k in cand])
        x, y = xy[idx, 0] - rx, xy[idx, 1] - ry
        if o.shape == "box":
            c, s = np.cos(o.yaw), np.sin(o.yaw)
            inside = (np.abs(c * x + s * y) <= hx) & (np.abs(-s * x + c * y) <= hy)
        else:
            inside = x * x + y * y <= bound * bound
        inside &= z_low[idx] + dz <= top
        out[i, col[idx[inside]]] = True
    return out


def _mesh_hits(sw: HandSweep, o, g: np.ndarray, table_height: float, padding: float) -> np.ndarray:
    """(16 + TOP_BINS,) bool: the sweeps whose points mesh obstacle ``o`` (its convex hull inflated face by
    face by ``padding`` m, as the exact engine checks it) meets, each point read as the column from its
    height up (the sweep keeps each cell's lowest point: :class:`HandSweep`): a point is hit where the
    vertical line through it meets the inflated hull at or above it. ``g``: the grasp point (world, m)."""
    from ..shapes import inflated_pieces

    ((V, planes),) = inflated_pieces(o.file, o.scale, "hull", padding)
    c, s = np.cos(o.yaw), np.sin(o.yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = np.array([o.position[0], o.position[1], table_height]) - g  # the mesh frame in the grasp point's
    n = planes[:, :3] @ R.T
    d = planes[:, 3] - n @ t  # n . x + d <= 0 inside, x relative to the grasp point
    W = V @ R.T + t
    out = np.zeros(TOP + TOP_BINS, dtype=bool)
    lo, hi = sw.lo, sw.hi
    cand = np.nonzero((lo[:, 0] <= W[:, 0].max()) & (hi[:, 0] >= W[:, 0].min()) & (lo[:, 1] <= W[:, 1].max())
                      & (hi[:, 1] >= W[:, 1].min()) & (sw.z_min <= W[:, 2].max()))[0]
    if not len(cand):
        return out
    idx = np.concatenate([sw.index[k] for k in cand])
    lo_w, hi_w = W.min(axis=0), W.max(axis=0)
    P = sw.xy[idx]
    near = ((P[:, 0] >= lo_w[0]) & (P[:, 0] <= hi_w[0]) & (P[:, 1] >= lo_w[1]) & (P[:, 1] <= hi_w[1])
            & (sw.z[idx] <= hi_w[2]))  # the others' columns miss the hull's box
    idx, P = idx[near], P[near]
    if not len(idx):
        return out
    rhs = -d[None, :] - P @ n[:, :2].T  # n_z z <= rhs on the line through each point (k, F)
    nz = n[:, 2]
    up, down, flat = nz > 1e-12, nz < -1e-12, np.abs(nz) <= 1e-12
    top = (rhs[:, up] / nz[up]).min(axis=1) if up.any() else np.full(len(P), np.inf)
    bottom = (rhs[:, down] / nz[down]).max(axis=1) if down.any() else np.full(len(P), -np.inf)
    meets = (rhs[:, flat] >= 0.0).all(axis=1) if flat.any() else np.ones(len(P), dtype=bool)
    meets &= np.maximum(bottom, sw.z[idx]) <= top
    out[sw.column[idx[meets]]] = True
    return out


def top_clear(H_top: np.ndarray, rolls: int = 4) -> np.ndarray:
    """(TOP_BINS,) 1.0 where the top grasp's hand clears every obstacle at some roll, from ``H_top``
    (n_obstacles, TOP_BINS), which obstacle meets the roll-0 sweep at each bearing bin.

    The exact engine tries ``rolls`` rolls (:func:`~ease_of_reach.grasps.top_rolls`), k·π/rolls added to
    the base's bearing, and the top grasp's frame depends only on bearing + roll: roll k at bearing
    bin b is roll 0 at bin b + k·TOP_BINS/(2·rolls). Where that is a whole bin, the roll is read
    there; where it falls between two bins (with 36 bins and 4 rolls, rolls 1 and 3: 4.5 and 13.5
    bins), the roll is clear only if both are. Reading the nearest bin instead (4.5 rounded to 4)
    put roll 1 5° short of its angle: in the validation scene val06 it read a clear bin beside an
    obstacle the engine's roll meets (CHANGELOG.md, "the top grasp's rolls read between the sweep's bins")."""
    clear = 1.0 - np.asarray(H_top, dtype=float).max(axis=0, initial=0.0)  # (TOP_BINS,): roll 0 clear of all
    lo, hi = _roll_index(int(rolls))
    return ((clear[lo] > 0.5) & (clear[hi] > 0.5)).any(axis=0).astype(float)


@cached("blocking.hand._roll_index", 8, "the top grasp's roll index arrays per roll count")
def _roll_index(rolls: int) -> tuple[np.ndarray, np.ndarray]:
    """Two (rolls, TOP_BINS) index arrays: row k of each reads bin b + shift_k (mod TOP_BINS), shift_k
    = k·TOP_BINS/(2·rolls) rounded down and up (the same bin where it is whole)."""
    shifts = np.arange(rolls) * TOP_BINS / (2 * rolls)
    out = []
    for s in (np.floor(shifts + 1e-9), np.ceil(shifts - 1e-9)):
        idx = (np.arange(TOP_BINS)[None, :] + s.astype(int)[:, None]) % TOP_BINS
        idx.flags.writeable = False
        out.append(idx)
    return out[0], out[1]


def top_bin(bearing: np.ndarray) -> np.ndarray:
    """The :data:`TOP_BINS` bin (int array) of bearings (rad) from the cup to the base."""
    b = np.round(np.mod(np.asarray(bearing, dtype=float), 2 * np.pi) / (2 * np.pi / TOP_BINS)).astype(int)
    return b % TOP_BINS
