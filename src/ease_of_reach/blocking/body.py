"""The arm's body at the empty scene's grasps: which (base cell, direction) grasps an obstacle takes away.

For every cell and direction the empty scene reaches, the exact engine keeps the configurations of its
grasp (Eq. 1; :mod:`ease_of_reach.exact.cache`): the pre-grasp, every step of the straight approach,
the contact. In a scene with obstacles it re-checks them, and only where they collide does it look for
another way in (the other IK branches, a new plan). Measured on three validation scenes of the JACO
(docs/BLOCKING.md, "The arm's body at the cached grasps", 2026-12-18): where the cached configurations
collide with an obstacle the engine found another way in 57 times of 3,138 (1.8 %, every one a top
grasp at another roll); where they do not, the direction was ``ok`` in all 3,630 cases. The hand's sweep (:mod:`.hand`) sees only the hand, and the
learned terms see the rest of the arm only on average; this sees the wrist, the forearm and the upper
arm where they are at that base.

So the estimate checks those configurations against each obstacle as the engine does: the arm's
conservative sphere cover (:class:`~ease_of_reach.arm.spheres.SphereCover`) against the padded
obstacle first, then coal on the configurations the spheres cannot prove apart (the verdict is coal's:
the spheres alone called 15 % more grasps blocked than coal on the same scenes). :class:`GraspBodies`
holds the configurations' spheres; :meth:`GraspBodies.blocked` gives one obstacle's mask, kept per
obstacle so that a scene in which one obstacle moved recomputes that one's only. The chance that the
engine finds another way in where the cached grasp is blocked is learned per direction
(``rescue``, :func:`rescue_rates`).

Obstacles are read as the estimate reads them (boxes and cylinders on the table top:
:meth:`~ease_of_reach.scene.Scene.for_estimate`). The cached path home → pre-grasp is not checked (the
measurement above: no direction whose grasp was clear failed). Lengths are metres, angles radians.
"""

from __future__ import annotations

import functools

import numpy as np

from ..grasps import N_DIRECTIONS

#: Largest number of obstacles' masks a :class:`GraspBodies` keeps (:meth:`GraspBodies.blocked`; a few kB
#: each). More than a dataset's samples: training checks every sample's cube twice (the rescue chances,
#: then the plateau's fit), and at 1024 the second pass over 1300 samples found none of them kept.
OBSTACLE_CACHE = 4096


def _bound(o, padding: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned box (lo (3,), hi (3,)) of obstacle ``o`` inflated by ``padding`` (cup-relative xy)."""
    if o.shape == "box":
        c, s = abs(np.cos(o.yaw)), abs(np.sin(o.yaw))
        hx, hy = o.size[0] / 2 + padding, o.size[1] / 2 + padding
        ex, ey, top = c * hx + s * hy, s * hx + c * hy, o.size[2]
    else:
        ex = ey = o.radius + padding
        top = o.height
    p = np.array([o.position[0], o.position[1], top / 2])
    e = np.array([ex, ey, top / 2 + padding])
    return p - e, p + e


class GraspBodies:
    """The arm's spheres at the empty scene's cached grasps, on a cup-relative grid of bases.

    ``records``: the empty scene's records per cell (:func:`~ease_of_reach.exact.cache.find_empty`) on the
    cells ``x`` (nx,), ``y`` (ny,) (world, m) around a cup at ``cup_xy`` (m), the arm base ``base_z``
    above a table top at ``table_z`` (m). Every ``ok`` record's approach configurations (pre-grasp first,
    contact last) are placed; their spheres are kept cup-relative (x, y) and above the table top (z), so
    that they stand for any scene of the same geometry wherever its cup is.

    ``extra``: more grasps, ``{(direction, iy, ix): [approach configurations, ...]}``: the top grasp's
    other rolls (:func:`top_roll_grasps`). The engine tries every roll of the top grasp, so that an
    obstacle in the cached roll's way leaves the others; measured on three scenes (docs/RESULTS.md),
    every grasp the engine still reached where the cached one was blocked was a top grasp at another
    roll. A (cell, direction) is blocked when every one of its grasps is.
    """

    def __init__(self, arm_name: str | None, records: dict, x: np.ndarray, y: np.ndarray,
                 cup_xy: tuple[float, float], base_z: float, table_z: float, padding: float,
                 extra: dict | None = None):
        from ..arm.model import shared_arm
        from ..arm.spheres import SphereCover
        from ..exact.records import OK

        self.arm_name = arm_name
        self.padding = float(padding)
        self.shape = (N_DIRECTIONS, len(y), len(x))
        self.base_above_table = float(base_z - table_z)
        self.arm = shared_arm(arm_name)
        self.cover = cover = SphereCover.from_arm(self.arm)
        groups: dict = {}  # (direction, iy, ix) -> its group's index
        group, base, Q, owner = [], [], [], []

        def add(key, configs, xy):
            g = groups.setdefault(key, len(groups))
            owner.extend([len(group)] * len(configs))
            Q.append(np.asarray(configs, dtype=float))
            group.append(g)
            base.append(xy)

        for (ix, iy), rows in sorted(records.items()):
            xy = (x[ix] - cup_xy[0], y[iy] - cup_xy[1])
            for r in rows:
                if r.status != OK or r.approach is None or len(r.approach) == 0:
                    continue
                add((r.direction, iy, ix), r.approach, xy)
                for configs in (extra or {}).get((r.direction, iy, ix), ()):
                    add((r.direction, iy, ix), configs, xy)
        #: (G, 3) direction, iy, ix of every (cell, direction) with a cached grasp
        self.pairs = np.array(sorted(groups, key=groups.get), dtype=np.int64).reshape(-1, 3)
        #: (E,) the (cell, direction) of each grasp (a group holds one grasp, or a top grasp's rolls)
        self.group = np.array(group, dtype=np.int64)
        self.n_grasps = np.bincount(self.group, minlength=len(self.pairs))
        #: (E, 2) each grasp's base, cup-relative (m)
        self.base = np.array(base, dtype=float).reshape(-1, 2)
        dof = self.arm.model.nq
        self.q = np.vstack(Q) if Q else np.zeros((0, dof))  # (N, dof) rad
        self.owner = np.array(owner, dtype=np.int64)  # (N,) the grasp of each configuration
        C = cover.centres(self.q) if len(self.q) else np.zeros((0, len(cover.radius), 3))
        C = C + np.column_stack([self.base[self.owner], np.full(len(self.q), self.base_above_table)])[:, None, :]
        self.centres = C  # (N, S, 3): x, y cup-relative, z above the table top (m)
        r = cover.radius
        self.lo = (C - r[None, :, None]).min(axis=1)  # (N, 3) each configuration's box
        self.hi = (C + r[None, :, None]).max(axis=1)
        self._cache: dict = {}

    def __len__(self) -> int:
        return len(self.pairs)

    @functools.cached_property
    def _table_scene(self):
        """The training geometry with no obstacle (the cup at the origin), for :meth:`_blocked`."""
        from ..scene import scene_from_dict
        from .training_scene import training_scene_dict

        return scene_from_dict(training_scene_dict(arm=self.arm_name))

    def blocked(self, o, cup_xy=(0.0, 0.0)) -> np.ndarray:
        """(E,) bool: the grasps that obstacle ``o`` (a box or a cylinder standing on the table top;
        ``cup_xy``: the scene's cup, m) collides with at some configuration of the approach, coal's verdict
        on the configurations the spheres cannot prove apart. :meth:`mask` of the OR over a scene's
        obstacles is what they leave."""
        rel = o.model_copy(update={"position": (o.position[0] - cup_xy[0], o.position[1] - cup_xy[1])})
        key = rel.model_dump_json()
        got = self._cache.get(key)
        if got is None:
            got = self._blocked(rel)
            if len(self._cache) >= OBSTACLE_CACHE:
                self._cache.clear()
            self._cache[key] = got
        return got

    def mask(self, blocked: np.ndarray) -> np.ndarray:
        """(17, ny, nx) bool: the (cell, direction) pairs every grasp of which is ``blocked`` (E,)."""
        out = np.zeros(self.shape, dtype=bool)
        full = np.bincount(self.group[blocked], minlength=len(self.pairs)) == self.n_grasps
        p = self.pairs[full]
        out[p[:, 0], p[:, 1], p[:, 2]] = True
        return out

    def _blocked(self, o) -> np.ndarray:
        out = np.zeros(len(self.group), dtype=bool)
        lo, hi = _bound(o, self.padding)
        near = np.flatnonzero(np.all(self.lo <= hi, axis=1) & np.all(self.hi >= lo, axis=1))
        if len(near) == 0:
            return out
        import pinocchio as pin

        from ..arm.collision import CollisionChecker, env_objects
        from ..arm.spheres import SphereScene

        # the obstacle in a scene whose cup is at the origin (``o`` is cup-relative), padded as the engine pads
        # it; not validated again (that scene's cup is the training one: a valid scene's obstacle may overlap
        # it, e.g. next to a thinner target, or a point cloud's box around the cup)
        scene = self._table_scene.model_copy(update={"obstacles": [o]})
        objects = [obj for obj in env_objects(scene, self.padding) if obj.kind == "obstacle"]
        table_z = scene.table.height
        # the spheres first (the engine's compiled prefilter; the frame of the centres: cup-relative x, y,
        # z above the table top), then coal on the configurations they cannot prove apart
        spheres = SphereScene.from_objects(objects, pin.SE3(np.eye(3), np.array([0.0, 0.0, table_z])), self.cover.joint)
        flagged = near[spheres.maybe_hit(self.centres[near], self.cover.radius, self.cover)]
        if len(flagged) == 0:
            return out
        checker = CollisionChecker(self.arm, objects, self_collision=False)
        z = table_z + self.base_above_table
        current, done = -1, -1
        for i, e in zip(flagged.tolist(), self.owner[flagged].tolist()):  # a grasp's configurations are consecutive
            if e == done:
                continue
            if e != current:
                b = self.base[e]
                checker.set_base(np.array([b[0], b[1], z]))
                current = e
            if checker.in_collision(self.q[i]):
                out[e] = True
                done = e
        return out


#: Version of the rolls' ``.npz`` layout (:func:`top_roll_grasps`).
ROLLS_FORMAT = 1


def rolls_file_name(key: str) -> str:
    """The cache file of the top grasp's rolls of the empty map of ``key`` (:func:`~ease_of_reach.exact.cache.empty_key`)."""
    return f"rolls-{key}-v{ROLLS_FORMAT}.npz"


def top_roll_grasps(scene, options, records: dict) -> dict:
    """``{(16, iy, ix): [configurations (steps, dof), ...]}``: at every cell of ``scene`` (an empty scene)
    where the top grasp is ``ok`` in ``records``, the approach of each roll that passes the engine's first
    three checks (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches`; rad). Computed
    once (about a second for the JACO's 20 x 20 grid) and kept as ``.npz`` (no objects) next to the empty
    map: in the package's folder for the shipped arms' default grid, else in the user cache."""
    from pathlib import Path

    from ..exact.cache import default_cache_dir, empty_key, packaged_empty_dir
    from ..exact.records import OK
    from ..fileio import atomic_paths

    key = empty_key(scene, options, 0)
    name = rolls_file_name(key)
    top = N_DIRECTIONS - 1
    for folder in (Path(str(packaged_empty_dir())), default_cache_dir()):
        try:
            with np.load(folder / name, allow_pickle=False) as z:
                if str(z["key"]) != key:
                    continue
                cell, q, index = z["cell"], z["q"], z["index"]
        except (OSError, KeyError, ValueError):
            continue
        out: dict = {}
        for (iy, ix), (a, n) in zip(cell.tolist(), index.tolist()):
            out.setdefault((top, iy, ix), []).append(q[a:a + n])
        return out
    cells = sorted((iy, ix) for (ix, iy), rows in records.items() for r in rows if r.direction == top and r.status == OK)
    rows, dof = compute_top_rolls(scene, options, cells)
    out: dict = {}
    for (iy, ix), configs in rows:
        out.setdefault((top, iy, ix), []).append(configs)
    q = np.vstack([c for _, c in rows]) if rows else np.zeros((0, dof))
    index = np.cumsum([0] + [len(c) for _, c in rows])[:-1]
    folder = default_cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with atomic_paths(folder / name) as (tmp,):
            np.savez_compressed(tmp, key=np.array(key), cell=np.array([c for c, _ in rows], dtype=np.int64).reshape(-1, 2),
                                q=q, index=np.column_stack([index, [len(c) for _, c in rows]]).astype(np.int64).reshape(-1, 2))
    except OSError:  # a read-only cache: computed again next time
        pass
    return out


def compute_top_rolls(scene, options, cells) -> tuple[list, int]:
    """The top grasp's free approaches (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches`)
    at ``cells`` ((iy, ix) of ``scene``'s grid): ``([((iy, ix), configurations), ...], dof)``."""
    from ..exact.evaluator import CellEvaluator

    ev = CellEvaluator(scene, options)
    try:
        x, y = scene.grid_xy()
        rows = [((iy, ix), configs) for iy, ix in cells
                for configs in ev.free_approaches(np.array([x[ix], y[iy], scene.base_height]), N_DIRECTIONS - 1)]
    finally:
        ev.close()
    return rows, ev.arm.model.nq


def rescue_rates(blocked: np.ndarray, rescued: np.ndarray, prior: float = 1.0) -> np.ndarray:
    """(17,) per direction, the chance that the exact engine still reaches a direction whose cached grasp
    an obstacle blocks: ``rescued`` / (``blocked`` + ``prior``), counts (17,) summed over a dataset's cells
    (``blocked``: feasible in the empty scene, not already removed by the hand's sweep or the base's
    footprint, and the cached grasp blocked; ``rescued``: of those, feasible with the obstacle). The
    ``prior`` pseudo-cells of 0 keep a direction seldom blocked from a chance it has not shown."""
    blocked = np.asarray(blocked, dtype=float)
    return np.asarray(rescued, dtype=float) / (blocked + float(prior))
