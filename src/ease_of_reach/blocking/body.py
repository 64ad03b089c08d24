"""The arm's body at the empty scene's grasps: which (base cell, direction) grasps an obstacle takes away.

For every cell and direction the empty scene reaches, the exact engine keeps the configurations of its
grasp (Eq. 1; :mod:`ease_of_reach.exact.cache`): the pre-grasp, every step of the straight approach,
the contact. In a scene with obstacles it re-checks them, and only where they collide does it look for
another way in (the other IK branches, a new plan). Measured on three validation scenes of the JACO
(docs/BLOCKING.md, "The arm's body at the cached grasps"): where the cached configurations
collide with an obstacle the engine found another way in 57 times of 3,138 (1.8 %, every one a top
grasp at another roll); where they do not, the direction was ``ok`` in all 3,630 cases. The hand's sweep (:mod:`.hand`) sees only the hand, and the
learned terms see the rest of the arm only on average; this sees the wrist, the forearm and the upper
arm where they are at that base.

So the estimate checks those configurations against each obstacle as the engine does: the arm's
conservative sphere cover (:class:`~ease_of_reach.arm.spheres.SphereCover`) against the padded
obstacle first, then coal on the configurations the spheres cannot prove apart (the verdict is coal's:
the spheres alone called 15 % more grasps blocked than coal on the same scenes). Between the two,
two bounds of each hull (:class:`~ease_of_reach.arm.spheres.HullBounds`, compiled): a
sphere inside a hull meeting the obstacle is coal's collision, a separating axis of a polytope around
the hull is coal's "apart", and GJK on a solid hull's own vertices decides nearly all the rest; coal
decides what is left (2 configurations of a new scene 7; the masks are coal's alone on every benchmark
scene). The three run as one compiled pass per obstacle
(:func:`~ease_of_reach.arm.kernels.body_codes`), which leaves a grasp at its first sure collision: the
exact engine's own re-check of its cached motions (:mod:`ease_of_reach.arm.recheck`), with the
options of the estimate (:data:`RECHECK`: the approach configurations alone, no path). :class:`GraspBodies`
holds the configurations' spheres; :meth:`GraspBodies.blocked` gives one obstacle's mask, kept per
obstacle so that a scene in which one obstacle moved recomputes that one's only. In a scene's masks
(:meth:`GraspBodies.masks`) an obstacle is checked only at the grasps no other obstacle blocks (the
nearest the cup first): the OR is the same, the work about a third less for 8 new obstacles.

Where the cached grasp is blocked the engine re-evaluates the direction and plans for the next free IK
branches. Those are the second tier (:func:`alternative_grasps`): checked the same
way, only for the pairs whose first-tier grasps are all blocked (:meth:`GraspBodies.masks`). Measured
on two scenes of each shipped arm (docs/BLOCKING.md, "The other IK branches"), every direction the
engine still reached there had one of them clear, and none where all were blocked: a direction counts
where one of its grasps is clear, nothing is learned. And where the obstacles meet every IK
branch of a cell's home configuration (:func:`home_grasps`, :meth:`GraspBodies.homeless`) the engine has
nowhere to start a path from: the cell is 0, in the estimate as in the exact map.

Obstacles are read as :meth:`~ease_of_reach.scene.Scene.body_obstacles` gives them: boxes and
cylinders on the table top, and a mesh as its inflated convex hull, the exact engine's own reading
(a kind-2 probe of the compiled pass, :class:`~ease_of_reach.arm.recheck.Probe`'s ``polytope``). The cached path home → pre-grasp is not checked (the
measurement above: no direction whose grasp was clear failed; the re-check's ``path`` option, measured
in docs/BLOCKING.md, checks it). Lengths are metres, angles radians.
"""

from __future__ import annotations

import functools
import threading

import numpy as np

from ..arm.recheck import CONFIGURATIONS, Motions, RecheckOptions
from ..arm.recheck import place as _place
from ..grasps import N_DIRECTIONS
from ..memo import Memo, cached

#: What the body check re-checks of the cached grasps (:class:`~ease_of_reach.arm.recheck.RecheckOptions`):
#: the approach configurations alone, not the path home -> pre-grasp (measured: docs/BLOCKING.md).
RECHECK = CONFIGURATIONS

#: Largest number of obstacles' masks a :class:`GraspBodies` keeps (:meth:`GraspBodies.blocked`; with the
#: alternatives, the homes and the hand's verdicts about 26 kB each for the JACO, so at most about 106 MB). More than a
#: dataset's samples (1300 for the JACO), so that a pass over a dataset finds every sample's kept.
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
    obstacle in the cached roll's way leaves the others; measured on three scenes (docs/BLOCKING.md),
    every grasp the engine still reached where the cached one was blocked was a top grasp at another
    roll. A (cell, direction) is blocked when every one of its grasps is.

    ``alternatives``: the second tier, ``{(direction, iy, ix): [approach configurations, ...]}``: the
    other IK branches the engine would fall back on (:func:`alternative_grasps`). Their spheres are placed
    only where they are needed, for the pairs whose first-tier grasps are all blocked (:meth:`masks`).

    ``homes``: ``{(iy, ix): [home configuration (1, dof), ...]}``, every collision-free IK branch of each
    cell's home (:func:`home_grasps`): where obstacles meet every one the engine has nowhere to start a
    path from and the cell is 0 (:meth:`homeless`).
    """

    def __init__(self, arm_name: str | None, records: dict, x: np.ndarray, y: np.ndarray,
                 cup_xy: tuple[float, float], base_z: float, table_z: float, padding: float,
                 extra: dict | None = None, alternatives: dict | None = None, homes: dict | None = None,
                 recheck: RecheckOptions | None = None):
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
        self._paths: list = []  # (grasp, the cached path home -> pre-grasp (k, dof)) of each cached grasp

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
                self._paths.append((len(group) - 1, r.path))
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
        # (N, S, 3): x, y cup-relative, z above the table top (m); (N, 3) each configuration's box
        self.centres, self.lo, self.hi = _place(cover, self.q, self.base[self.owner], self.base_above_table)
        #: what of the cached grasps the re-check checks (:data:`RECHECK`: the approach configurations alone)
        self.recheck_options = RECHECK if recheck is None else recheck
        #: its cache (:class:`~ease_of_reach.memo.Memo`): each obstacle's verdicts (:meth:`_entry`) and probe
        #: (:meth:`_probe`), by the obstacle's JSON, the least recently used evicted first
        self.memo = Memo({"obstacle": OBSTACLE_CACHE, "probe": PROBES}, name="body check")
        # one check at a time per bodies (the viewer's thread and the caller's may share a model): the
        # obstacles' cache entries, the alternatives' placement and the sphere buffer are shared state
        self._lock = threading.RLock()
        self._last_keys: tuple | None = None  # (obstacles, cup, relative, keys) of :meth:`_entries`' last list
        #: the cells' home branches (:class:`_Homes`), None without ``homes``
        self.homes = _Homes(self, homes, x, y, cup_xy) if homes else None
        #: the second tier (:class:`_Alternatives`), None without ``alternatives``
        self.alternatives = None
        if alternatives:
            index = {tuple(int(v) for v in p): i for i, p in enumerate(self.pairs)}
            items = [(index[key], np.asarray(c, dtype=float)) for key, configs in sorted(alternatives.items())
                     if key in index for c in configs if len(c)]
            if items:
                self.alternatives = _Alternatives(self, items)

    def __len__(self) -> int:
        return len(self.pairs)

    @functools.cached_property
    def _table_scene(self):
        """The training geometry with no obstacle (the cup at the origin), for :func:`_probe_of`."""
        from ..scene import scene_from_dict
        from .training_scene import training_scene_dict

        return scene_from_dict(training_scene_dict(arm=self.arm_name))

    def blocked(self, o, cup_xy=(0.0, 0.0)) -> np.ndarray:
        """(E,) bool: the grasps that obstacle ``o`` (a box or a cylinder standing on the table top;
        ``cup_xy``: the scene's cup, m) collides with at some configuration of the approach, coal's verdict
        on the configurations the spheres cannot prove apart. :meth:`mask` of the OR over a scene's
        obstacles is what they leave."""
        with self._lock:
            (rel,), (key,), (entry,) = self._entries([o], cup_xy)
            self._check_first(entry, rel, np.ones(len(self.group), dtype=bool), key)
            return entry[0]

    def mask(self, blocked: np.ndarray) -> np.ndarray:
        """(17, ny, nx) bool: the (cell, direction) pairs every grasp of which is ``blocked`` (E,)."""
        return self._grid(np.bincount(self.group[blocked], minlength=len(self.pairs)) == self.n_grasps)

    def _grid(self, full: np.ndarray) -> np.ndarray:
        """(17, ny, nx) bool: True at the pairs where ``full`` (one per pair) is."""
        out = np.zeros(self.shape, dtype=bool)
        p = self.pairs[full]
        out[p[:, 0], p[:, 1], p[:, 2]] = True
        return out

    def masks(self, obstacles, cup_xy=(0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
        """``(first, every)``, (17, ny, nx) bool each: ``first`` the (cell, direction) pairs every
        first-tier grasp of which (the cached grasp, the top grasp's rolls) some obstacle of
        ``obstacles`` meets (:meth:`mask` of the OR of :meth:`blocked`); ``every`` ⊆ ``first`` those whose
        alternatives (:attr:`alternatives`: the other IK branches) some obstacle meets as well, each
        alternative checked only for the pairs in ``first`` (``every`` is ``first`` without
        alternatives). ``cup_xy``: the scene's cup (m)."""
        with self._lock:
            return self._masks(obstacles, cup_xy)

    def _masks(self, obstacles, cup_xy) -> tuple[np.ndarray, np.ndarray]:
        rels, keys, entries = self._entries(obstacles, cup_xy)
        E = np.zeros(len(self.group), dtype=bool)
        for entry in entries:
            E |= entry[0]  # what each obstacle is known to block
        # a grasp one obstacle blocks needs no other's verdict: each obstacle checks only the grasps no
        # obstacle before it blocks, the nearest the cup first (they block the most)
        for i in _nearest_first(obstacles, cup_xy):
            need = ~E & ~entries[i][4]
            if need.any():
                self._check_first(entries[i], rels[i], need, keys[i])
                E |= entries[i][0]
        full = np.bincount(self.group[E], minlength=len(self.pairs)) == self.n_grasps
        first = self._grid(full)
        alt = self.alternatives
        if alt is None or not full.any():
            return first, first
        cand = np.flatnonzero(full[alt.group])  # the alternatives of the blocked pairs
        self._hand_verdicts(entries, cand)
        hit = np.zeros(len(alt.group), dtype=bool)
        for entry in entries:  # what the obstacles are known to meet needs no other obstacle's verdict
            hit[cand] |= entry[2][cand]
        cand = cand[~hit[cand]]
        # each alternative first against the obstacles that block its pair's first-tier grasps (another IK
        # branch to the same grasp pose: nearly always blocked by the same obstacle), then against the rest
        for i, entry in enumerate(entries):
            if not len(cand):
                break
            blocks = np.zeros(len(self.pairs), dtype=bool)
            blocks[self.group[entry[0]]] = True
            need = cand[blocks[alt.group[cand]] & ~entry[1][cand]]
            if len(need):
                entry[2][need] = alt.hits(rels[i], need, keys[i])
                entry[1][need] = True
                hit[need] |= entry[2][need]
                cand = cand[~hit[cand]]
        # the obstacles whose verdicts are known for most of them first: what they already meet needs no
        # other obstacle's verdict (in the viewer, the obstacle just moved is checked last, on what is left)
        order = sorted(range(len(entries)), key=lambda i: -int(entries[i][1][cand].sum()))
        for i in order:
            if not len(cand):
                break
            entry = entries[i]
            need = cand[~entry[1][cand]]
            if len(need):
                entry[2][need] = alt.hits(rels[i], need, keys[i])
                entry[1][need] = True
            hit[cand] |= entry[2][cand]
            cand = cand[~hit[cand]]  # an alternative one obstacle meets needs no other's verdict
        every = full & (np.bincount(alt.group[hit], minlength=len(self.pairs)) == alt.n_grasps)
        return first, self._grid(every)

    def _hand_verdicts(self, entries: list, cand: np.ndarray) -> None:
        """Fill the obstacles' verdicts (``entries``, :meth:`_entry`) of the alternatives ``cand`` that the
        hand decides: the hand (every geometry on the arm's last joint) is where the grasp's pose puts it,
        whichever IK branch reaches that pose, so an alternative whose hand takes the poses of a
        first-tier grasp of its pair, step for step (:meth:`_Alternatives.twins`), is blocked by an
        obstacle that a hand hull of that grasp surely meets at one of them (an inner sphere, or GJK:
        an overlap of more than 1e-5 m, which a difference of 1e-9 m in the hand's place keeps). The
        verdicts are those the check would give; most alternatives of a blocked pair need no check."""
        alt = self.alternatives
        if not len(cand) or not self._hand_hull.any() or not len(self._hand_spheres) or self.recheck_options.path:
            return  # (with the path re-checked, a first-tier collision may lie on its path, not at a grasp pose)
        twin = alt.twins(cand)
        for entry in entries:
            todo = ~entry[1][cand] & (twin >= 0)
            if not todo.any():
                continue
            a = cand[todo][entry[6][twin[todo]]]
            entry[2][a] = True
            entry[1][a] = True

    @functools.cached_property
    def _hand_spheres(self) -> np.ndarray:
        """The cover's spheres on the arm's last joint, if three of them are not on one line (their places
        then fix the hand's pose), else none (no alternative is read from the hand)."""
        hand = np.flatnonzero(np.asarray(self.cover.joint) == self.arm.model.njoints - 1)
        c = np.asarray(self.cover.centre)[hand]
        if len(hand) < 3 or np.linalg.matrix_rank(c - c.mean(axis=0), tol=1e-4) < 2:
            return np.zeros(0, dtype=np.int64)
        return hand

    @functools.cached_property
    def _first_hand(self) -> np.ndarray:
        """(N, len(:attr:`_hand_spheres`), 3): the hand's sphere centres at the first tier's configurations
        (cup-relative, m), one dense copy for the alternatives' twins (:meth:`_Alternatives.twins`)."""
        return np.ascontiguousarray(self.centres[:, self._hand_spheres])

    @functools.cached_property
    def _hand_hull(self) -> np.ndarray:
        """(L,) bool: the hulls on the arm's last joint (the hand: placed by the grasp pose alone)."""
        return np.asarray(self.recheck.hull_bounds.joint) == self.arm.model.njoints - 1

    def homeless(self, obstacles, cup_xy=(0.0, 0.0)) -> np.ndarray:
        """(ny, nx) bool: the cells where ``obstacles`` meet every home branch (:attr:`homes`; all False
        without them). The exact engine makes every direction there ``in_collision``."""
        with self._lock:
            return self._homeless(obstacles, cup_xy)

    def _homeless(self, obstacles, cup_xy) -> np.ndarray:
        out = np.zeros(self.shape[1:], dtype=bool)
        h = self.homes
        if h is None or not len(obstacles):
            return out
        rels, keys, entries = self._entries(obstacles, cup_xy)
        hit = np.zeros(len(h.q), dtype=bool)
        for entry in entries:
            hit |= entry[3]
        for i in _nearest_first(obstacles, cup_xy):  # as the grasps (:meth:`_masks`)
            e = entries[i]
            need = np.flatnonzero(~hit & ~e[5])
            if len(need):
                probe = self._probe(rels[i], keys[i])
                e[3][need] = _motions_hit(self.recheck, probe, h.motions, need, need)
                e[5][need] = True
                hit |= e[3]
        dead = np.bincount(h.cell[hit], minlength=len(h.cells)) == h.n_homes
        c = h.cells[dead]
        out[c[:, 0], c[:, 1]] = True
        return out

    @staticmethod
    def _relative(o, cup_xy):
        return o.model_copy(update={"position": (o.position[0] - cup_xy[0], o.position[1] - cup_xy[1])})

    def _entries(self, obstacles, cup_xy) -> tuple[list, list, list]:
        """``(relative, keys, entries)`` of ``obstacles``: each cup-relative (:meth:`_relative`), its JSON
        (the memo's key) and its cache entry (:meth:`_entry`), each made once per call; the relative
        obstacles and keys of the last tuple of obstacles given are reused for the same tuple object and
        cup (the estimate asks :meth:`masks` and :meth:`homeless` of one tuple in turn)."""
        cup = (float(cup_xy[0]), float(cup_xy[1]))
        last = self._last_keys
        if last is not None and last[0] is obstacles and last[1] == cup:
            rels, keys = last[2], last[3]
        else:
            rels = [self._relative(o, cup) for o in obstacles]
            keys = [r.model_dump_json() for r in rels]
            # kept for a tuple alone (a list may change in place between the calls; frozen obstacles do not)
            self._last_keys = (obstacles, cup, rels, keys) if isinstance(obstacles, tuple) else None
        return rels, keys, [self._entry(k) for k in keys]

    def _entry(self, key: str) -> list:
        """The cache entry of the cup-relative obstacle whose JSON is ``key`` (:meth:`_entries`), filled as
        verdicts are needed: [first-tier verdicts (E,), which
        alternatives are checked (A,), their verdicts (A,), the home branches' verdicts (H,) or None, which
        first-tier grasps are checked (E,), which home branches are checked (H,) or None, the first-tier
        grasps a hand hull surely meets (E,; :meth:`_hand_verdicts`)]. A verdict is
        True only where checked: a grasp that another obstacle of the scene blocks is not checked against
        this one until a scene without that obstacle needs it (the same masks, less work)."""
        got = self.memo.peek("obstacle", key)
        if got is None:
            n = 0 if self.alternatives is None else len(self.alternatives.group)
            E, h = len(self.group), self.homes
            got = [np.zeros(E, dtype=bool), np.zeros(n, dtype=bool), np.zeros(n, dtype=bool),
                   None if h is None else np.zeros(len(h.q), dtype=bool), np.zeros(E, dtype=bool),
                   None if h is None else np.zeros(len(h.q), dtype=bool), np.zeros(E, dtype=bool)]
            self.memo.put("obstacle", key, got)
        return got

    def _check_first(self, entry: list, rel, need: np.ndarray, key: str | None = None) -> None:
        """Fill ``entry``'s first-tier verdicts (:meth:`_entry`) of the grasps ``need`` (E,) bool, against
        cup-relative obstacle ``rel`` (``key``: its JSON, if known), where not yet checked."""
        need = need & ~entry[4]
        if need.any():
            hull = np.full(len(self.group), -1, dtype=np.int64)  # the hull of each sure collision found now
            probe = self._probe(rel, key)
            if self.recheck_options == CONFIGURATIONS:
                grasps = np.flatnonzero(need)
                entry[0][need] = _motions_hit(self.recheck, probe, self.motions, grasps,
                                              _runs(self._first_start[grasps], self._first_count[grasps]), hull)
            else:  # the path too: the re-check's own motions and segments
                entry[0][need] = self.recheck.blocked([probe], self.motions, self.recheck_options, need,
                                                      hit_hulls=hull)[need]
            entry[6] |= (hull >= 0) & self._hand_hull[np.maximum(hull, 0)]
            entry[4][need] = True

    @functools.cached_property
    def _first_start(self) -> np.ndarray:
        """(E,) each first-tier grasp's first configuration (its configurations are consecutive)."""
        return np.searchsorted(self.owner, np.arange(len(self.group)))

    @functools.cached_property
    def _first_count(self) -> np.ndarray:
        """(E,) each first-tier grasp's number of configurations."""
        return np.bincount(self.owner, minlength=len(self.group))

    @functools.cached_property
    def recheck(self):
        """The arm's re-check of cached motions (:class:`~ease_of_reach.arm.recheck.Recheck`), on this
        cover; its hulls' bounds built once."""
        from ..arm.recheck import Recheck

        return Recheck(self.arm, self.cover)

    @functools.cached_property
    def motions(self):
        """The first tier's grasps as :class:`~ease_of_reach.arm.recheck.Motions` (each grasp a motion of
        its approach configurations, cup-relative, their spheres placed); with the options' ``path``,
        each cached grasp's path home -> pre-grasp follows its approach (its segments checked every
        ``max_joint_step``; the rolls have no cached path)."""
        from ..arm.kernels import joint_placements

        z = self.base_above_table
        if not (self.recheck_options.path and self._paths):
            return Motions(self.q, self.owner, self.base, z, C=self.centres, lo=self.lo, hi=self.hi,
                           placements=joint_placements(self.cover.consts, self.q))
        starts = np.searchsorted(self.owner, np.arange(len(self.group) + 1))  # each grasp's rows
        path = {e: np.asarray(p, dtype=float) for e, p in self._paths if p is not None and len(p)}
        parts = []  # (q, owner, steps, centres, lo, hi) of each run: a grasp's approach, then its path
        for e in range(len(self.group)):
            a, b = starts[e], starts[e + 1]
            parts.append((self.q[a:b], self.owner[a:b], np.zeros(b - a, dtype=bool), self.centres[a:b], self.lo[a:b],
                          self.hi[a:b]))
            if e in path:
                p = path[e]
                placed = _place(self.cover, p, np.tile(self.base[e], (len(p), 1)), z)
                parts.append((p, np.full(len(p), e, dtype=np.int64), np.r_[np.ones(len(p) - 1, dtype=bool), False],
                              *placed))
        q, own, steps, C, lo, hi = (np.concatenate(col) for col in zip(*parts))
        return Motions(q, own, self.base, z, steps, C, lo, hi)

    def _probe(self, o, key: str | None = None):
        """Cup-relative obstacle ``o``'s :class:`~ease_of_reach.arm.recheck.Probe` (:func:`_probe_of`; the
        last :data:`PROBES` are kept; ``key``: ``o``'s JSON, if known)."""
        return self.memo.get("probe", o.model_dump_json() if key is None else key, lambda: _probe_of(self, o))


class _Homes:
    """The home branches of :class:`GraspBodies`' cells (``homes``: ``{(iy, ix): [configurations (1, dof)]}``),
    their spheres placed once, cup-relative like the grasps'."""

    def __init__(self, bodies: GraspBodies, homes: dict, x, y, cup_xy):
        from ..arm.kernels import joint_placements

        cells = sorted(homes)
        #: (C, 2) iy, ix of each cell with a home branch
        self.cells = np.array(cells, dtype=np.int64).reshape(-1, 2)
        rows = [(k, np.asarray(c, dtype=float).reshape(-1, bodies.arm.model.nq)) for k, key in enumerate(cells)
                for c in homes[key]]
        self.q = np.vstack([c for _, c in rows]) if rows else np.zeros((0, bodies.arm.model.nq))
        self.cell = np.concatenate([[k] * len(c) for k, c in rows]).astype(np.int64) if rows else np.zeros(0, np.int64)
        self.n_homes = np.bincount(self.cell, minlength=len(cells))
        xy = np.column_stack([np.asarray(x)[self.cells[:, 1]] - cup_xy[0], np.asarray(y)[self.cells[:, 0]] - cup_xy[1]])
        self.base = xy[self.cell]  # (H, 2) each branch's base, cup-relative (m)
        self.centres, self.lo, self.hi = _place(bodies.cover, self.q, self.base, bodies.base_above_table)
        self.owner = np.arange(len(self.q))  # one configuration a branch
        self.motions = Motions(self.q, self.owner, self.base, bodies.base_above_table, C=self.centres, lo=self.lo,
                               hi=self.hi, placements=joint_placements(bodies.cover.consts, self.q))  # each branch a
        # motion of one configuration


class _Alternatives:
    """The second tier of :class:`GraspBodies`: grasps ``items`` [(pair index, configurations (steps, dof),
    rad), ...], each configuration's spheres placed the first time one of its grasps is checked (most
    are never needed: only the pairs whose first-tier grasps are all blocked are, and most of those take
    their verdict from the hand). What is placed is stored densely, in the order it is placed (a grasp's
    configurations in consecutive slots): its configurations, their sphere centres (8 bytes x 3 a sphere),
    boxes and joint placements (:func:`~ease_of_reach.arm.kernels.joint_placements`, which the compiled
    pass reads instead of computing them at every check: 672 bytes a configuration of the JACO). The
    arrays' memory is taken only as slots are written, so a process pays for the configurations it
    places (about 1.6 kB each for the JACO; at most 170 MB for its 106,689 configurations, if every one
    is placed), not for the pages around them, which fresh memory on this machine makes costly."""

    def __init__(self, bodies: GraspBodies, items: list):
        self.bodies = bodies
        self.group = np.array([g for g, _ in items], dtype=np.int64)  # (A,) each grasp's pair
        self.n_grasps = np.bincount(self.group, minlength=len(bodies.pairs))
        pair_base = np.zeros((len(bodies.pairs), 2))
        pair_base[bodies.group] = bodies.base
        self.base = pair_base[self.group]  # (A, 2) the pair's base, cup-relative (m)
        self.q = np.vstack([c for _, c in items])  # (M, dof) rad
        n = np.array([len(c) for _, c in items], dtype=np.int64)
        self.start = np.concatenate([[0], np.cumsum(n)[:-1]])  # (A,) each grasp's first configuration
        self.count = n
        self.owner = np.repeat(np.arange(len(items)), n)
        self.placed = np.zeros(len(items), dtype=bool)
        self.slot = np.full(len(items), -1, dtype=np.int64)  # (A,) each placed grasp's first slot
        self.used = 0  # slots written
        self._store: tuple | None = None  # (q, owner, centres, lo, hi, placements or None), M slots each
        self._twin: np.ndarray | None = None  # (A,) :meth:`twins`, -2 where not looked for yet
        self._at: np.ndarray | None = None  # (M,) :meth:`_hand_centres`' rows
        self._motions: tuple | None = None  # (slots used, :meth:`motions`) of the last call

    def rows(self, grasps: np.ndarray) -> np.ndarray:
        """The configurations' indices of ``grasps`` (in order, into :attr:`q`)."""
        return _runs(self.start[grasps], self.count[grasps])

    def slots(self, grasps: np.ndarray) -> np.ndarray:
        """The slots of the placed ``grasps``' configurations (in order, into :meth:`motions`' arrays)."""
        return _runs(self.slot[grasps], self.count[grasps])

    def place(self, grasps: np.ndarray) -> None:
        """Place every configuration of ``grasps`` not placed yet: its sphere centres (cup-relative x, y,
        z above the table top, m), box and joint placements, in the next free slots."""
        from ..arm.kernels import joint_placements

        b = self.bodies
        todo = grasps[~self.placed[grasps]]
        if not len(todo):
            return
        if self._store is None:
            M, S = len(self.q), len(b.cover.radius)
            self._store = (np.empty_like(self.q), np.empty(M, dtype=np.int64), np.empty((M, S, 3)),
                           np.empty((M, 3)), np.empty((M, 3)), None)
        rows = self.rows(todo)
        at = slice(self.used, self.used + len(rows))
        q, owner, C, lo, hi, placements = self._store
        q[at], owner[at] = self.q[rows], self.owner[rows]
        C[at], lo[at], hi[at] = _place(b.cover, self.q[rows], self.base[self.owner[rows]], b.base_above_table)
        placed = joint_placements(b.cover.consts, self.q[rows])
        if placed is not None:
            if placements is None:
                placements = np.empty((len(self.q), *placed.shape[1:]))
                self._store = (q, owner, C, lo, hi, placements)
            placements[at] = placed
        self.slot[todo] = self.used + np.cumsum(self.count[todo]) - self.count[todo]
        self.used += len(rows)
        self.placed[todo] = True

    def motions(self, grasps: np.ndarray) -> Motions:
        """The placed configurations as :class:`~ease_of_reach.arm.recheck.Motions`, ``grasps`` placed
        first (:meth:`place`); their rows are :meth:`slots`. Views of the slots written (never written
        again), the same object until more are placed: the compiled pass then knows their addresses."""
        self.place(grasps)
        if self._motions is not None and self._motions[0] == self.used:
            return self._motions[1]
        q, owner, C, lo, hi, placements = self._store
        n = self.used
        m = Motions(q[:n], owner[:n], self.base, self.bodies.base_above_table, C=C[:n], lo=lo[:n], hi=hi[:n],
                    placements=None if placements is None else placements[:n])
        self._motions = (n, m)
        return m

    def centres(self, grasps: np.ndarray) -> np.ndarray:
        """(R, S, 3) the sphere centres of the configurations of ``grasps`` (cup-relative x, y, z above the
        table top, m), in the order of :meth:`rows`, placed (:meth:`place`) where not yet."""
        self.place(grasps)
        return self._store[2][self.slots(grasps)]

    def twins(self, grasps: np.ndarray) -> np.ndarray:
        """(len(grasps),) each alternative's first-tier grasp of its pair whose hand poses it takes step
        for step (the same number of steps, the hand's spheres within 1e-9 m at each), else -1; found
        once per alternative (its hand's spheres placed, :meth:`_hand_centres`) and kept."""
        b = self.bodies
        if self._twin is None:
            self._twin = np.full(len(self.group), -2, dtype=np.int64)  # -2: not looked for yet
            self._fstart = np.searchsorted(b.owner, np.arange(len(b.group)))  # each first-tier grasp's first row
            self._fcount = np.bincount(b.owner, minlength=len(b.group))
            # kth[k][p]: pair p's k-th first-tier grasp, -1 where it has fewer
            order = np.argsort(b.group, kind="stable")
            rank = np.arange(len(order)) - np.searchsorted(b.group[order], b.group[order])
            self._kth = np.full((int(rank.max(initial=-1)) + 1, len(b.pairs)), -1, dtype=np.int64)
            self._kth[rank, b.group[order]] = order
        todo = grasps[self._twin[grasps] == -2]
        hand = b._hand_spheres
        for c in range(0, len(todo), 1024):  # a chunk at a time: its arrays a few MB, their memory reused
            self._find_twins(todo[c:c + 1024], hand)
        return self._twin[grasps]

    def _find_twins(self, todo: np.ndarray, hand: np.ndarray) -> None:
        """:meth:`twins` of the alternatives ``todo``, none looked for yet (``hand``: the hand's spheres)."""
        b = self.bodies
        C, at = self._hand_centres(todo, hand)
        self._twin[todo] = -1
        left = todo
        for k in range(len(self._kth)):  # each pair's k-th first-tier grasp, all at once
            e = self._kth[k][self.group[left]]
            ok = e >= 0
            ok[ok] = self._fcount[e[ok]] == self.count[left[ok]]
            if ok.any():
                a, e_ok = left[ok], e[ok]
                n = self.count[a]
                step = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
                mine = C[at[np.repeat(self.start[a], n) + step]]  # the hand's spheres alone
                theirs = b._first_hand[np.repeat(self._fstart[e_ok], n) + step]
                diff = np.abs(mine - theirs).reshape(len(step), -1).max(axis=1)
                same = np.maximum.reduceat(diff, np.cumsum(n) - n) < 1e-9 if len(step) else np.zeros(0, bool)
                self._twin[a[same]] = e_ok[same]
            left = left[self._twin[left] < 0]
            if not len(left):
                break

    def _hand_centres(self, grasps: np.ndarray, hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(C, at)``: the centres (R, len(hand), 3) of the spheres ``hand`` at the configurations of
        ``grasps`` (cup-relative, m: the numbers :meth:`centres` places), row ``at[i]`` of C configuration
        ``i``'s (for the configurations of ``grasps``; the others' entries are stale). Placed a few thousand configurations at a time and not kept: most
        alternatives take their verdict from the hand (:meth:`GraspBodies._hand_verdicts`) and are never
        checked, so their whole spheres and joint placements (1.6 kB a JACO configuration, written into
        fresh memory) are placed only when a check needs them."""
        b = self.bodies
        rows = self.rows(grasps)
        at = np.full(len(self.q), -1, dtype=np.int64) if self._at is None else self._at
        self._at = at  # kept: written at ``rows`` only, read there only
        at[rows] = np.arange(len(rows))
        C = np.empty((len(rows), len(hand), 3))
        for k in range(0, len(rows), 4096):  # (placed a few thousand at a time: less fresh memory)
            r = rows[k:k + 4096]
            C[k:k + 4096] = _place(b.cover, self.q[r], self.base[self.owner[r]], b.base_above_table)[0][:, hand]
        return C, at

    def hits(self, o, grasps: np.ndarray, key: str | None = None) -> np.ndarray:
        """(len(grasps),) bool: which of ``grasps`` cup-relative obstacle ``o`` (``key``: its JSON, if known)
        meets (as :meth:`GraspBodies.blocked`)."""
        b = self.bodies
        motions = self.motions(grasps)
        return _motions_hit(b.recheck, b._probe(o, key), motions, grasps, self.slots(grasps))


def _runs(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """The indices ``start[k] .. start[k] + count[k]`` of every k, in order (the rows of some motions)."""
    n = np.asarray(count, dtype=np.int64)
    return np.repeat(np.asarray(start, dtype=np.int64) - (np.cumsum(n) - n), n) + np.arange(int(n.sum()))


def _motions_hit(recheck, probe, motions: Motions, grasps: np.ndarray, rows: np.ndarray,
                 hit_hulls: np.ndarray | None = None) -> np.ndarray:
    """(len(grasps),) bool: which of the motions ``grasps`` (sorted indices) ``probe`` meets at one of their
    configurations ``rows`` (all of theirs, in runs of one motion each): the re-check's test of the
    configurations (:meth:`~ease_of_reach.arm.recheck.Recheck.configurations_hit`, what
    :meth:`~ease_of_reach.arm.recheck.Recheck.blocked` does with :data:`CONFIGURATIONS` and one probe),
    without a pass over every motion's configurations to find those rows."""
    if not len(grasps):
        return np.zeros(0, dtype=bool)
    return recheck.configurations_hit(probe, motions, rows, hit_hulls)[grasps]


def _nearest_first(obstacles, cup_xy) -> list[int]:
    """The indices of ``obstacles`` by the horizontal distance of their centres from the cup ``cup_xy`` (m)."""
    return sorted(range(len(obstacles)), key=lambda i: float(np.hypot(obstacles[i].position[0] - cup_xy[0],
                                                                       obstacles[i].position[1] - cup_xy[1])))


def _probe_of(b: GraspBodies, o):
    """Cup-relative obstacle ``o`` as the re-check tests it (:class:`~ease_of_reach.arm.recheck.Probe`):
    its objects in a scene whose cup is at the origin (padded as the engine pads them), in the frame of
    the cup (x, y) and the table top (z), bounded by its padded box (:func:`_bound`)."""
    from ..arm.collision import env_objects

    # not validated again (that scene's cup is the training one: a valid scene's obstacle may overlap
    # it, e.g. next to a thinner target, or a point cloud's box around the cup)
    scene = b._table_scene.model_copy(update={"obstacles": [o]})
    objects = [obj for obj in env_objects(scene, b.padding) if obj.kind == "obstacle"]
    if o.shape == "mesh":  # its inflated hull (the exact engine's), bounded by its own vertices' box
        return b.recheck.probe(objects, (0.0, 0.0, scene.table.height), polytope=True)
    return b.recheck.probe(objects, (0.0, 0.0, scene.table.height), _bound(o, b.padding))


#: How many obstacles' probes a :class:`GraspBodies` keeps (the last used): a scene's obstacle is
#: checked by each tier in turn.
PROBES = 32


#: Version of the rolls' ``.npz`` layout (:func:`top_roll_grasps`).
ROLLS_FORMAT = 1

#: Version of the alternatives' ``.npz`` (:func:`alternative_grasps`): its layout and which branches it
#: keeps (:data:`BRANCH_TOLERANCE`).
BRANCHES_FORMAT = 2


def rolls_file_name(key: str) -> str:
    """The cache file of the top grasp's rolls of the empty map of ``key`` (:func:`~ease_of_reach.exact.cache.empty_key`)."""
    return f"rolls-{key}-v{ROLLS_FORMAT}.npz"


def branches_file_name(key: str) -> str:
    """The cache file of the other IK branches (:func:`alternative_grasps`) of the empty map of ``key``."""
    return f"branches-{key}-v{BRANCHES_FORMAT}.npz"


def _read_grasps(name: str, key: str, field: str) -> dict | None:
    """``{key: [configurations, ...]}`` from grasp file ``name`` of empty map ``key`` (``field``: "cell"
    (iy, ix) rows, the top grasp's, keyed (16, iy, ix); "pair" (direction, iy, ix) rows; "home" (iy, ix)
    rows): the package's copy, else the user cache's; None where neither holds it."""
    from pathlib import Path

    from ..exact.cache import default_cache_dir, packaged_empty_dir
    from ..fileio import load_checked_npz

    for folder in (Path(str(packaged_empty_dir())), default_cache_dir()):
        z = load_checked_npz(folder / name)  # checksummed; a damaged file: computed again
        try:
            if z is None or str(z["key"]) != key:
                continue
            keys, q, index = z[field], z["q"], z["index"]
            if not _grasps_consistent(keys, q, index):
                continue
        except (KeyError, ValueError, TypeError):
            continue
        out: dict = {}
        for k, (a, n) in zip(keys.tolist(), index.tolist()):
            out.setdefault((N_DIRECTIONS - 1, *k) if field == "cell" else tuple(k), []).append(q[a:a + n])
        return out
    return None


def _write_grasps(name: str, key: str, field: str, rows: list, dof: int) -> None:
    """Keep ``rows`` [(key tuple, configurations), ...] in the user cache as ``name`` (atomically, with
    its checksum; a read-only cache: one line of warning, computed again next time)."""
    from ..exact.cache import default_cache_dir, write_cache_npz

    q = np.vstack([c for _, c in rows]) if rows else np.zeros((0, dof))
    n = [len(c) for _, c in rows]
    index = np.column_stack([np.cumsum([0] + n)[:-1], n]).astype(np.int64).reshape(-1, 2)
    width = 3 if field == "pair" else 2
    write_cache_npz(default_cache_dir() / name, key=np.array(key),
                    **{field: np.array([k for k, _ in rows], dtype=np.int64).reshape(-1, width)}, q=q, index=index)


def _grasps_consistent(keys: np.ndarray, q: np.ndarray, index: np.ndarray) -> bool:
    """Whether a grasp file's rows fit together (each row's slice inside ``q``)."""
    if keys.ndim != 2 or q.ndim != 2 or index.shape != (len(keys), 2):
        return False
    return bool(np.all(index >= 0) and np.all(index.sum(axis=1) <= len(q))) if len(index) else True


def top_roll_grasps(scene, options, records: dict, progress: bool = False) -> dict:
    """``{(16, iy, ix): [configurations (steps, dof), ...]}``: at every cell of ``scene`` (an empty scene)
    where the top grasp is ``ok`` in ``records``, the approach of each roll that passes the engine's first
    three checks (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches`; rad). Computed
    once (about a second for the JACO's 20 x 20 grid, 20 s for the xArm7's numerical IK; ``progress``: a
    bar on stderr) and kept as ``.npz`` (no objects) next to the empty map: in the package's folder for
    the shipped arms' default grid, else in the user cache."""
    from ..exact.cache import empty_key
    from ..exact.records import OK

    key = empty_key(scene, options, 0)
    got = _read_grasps(rolls_file_name(key), key, "cell")
    if got is not None:
        return got
    top = N_DIRECTIONS - 1
    cells = sorted((iy, ix) for (ix, iy), rows in records.items() for r in rows if r.direction == top and r.status == OK)
    # the cells' home branches (home_grasps) in the same pass where they are not kept yet: both start from
    # each cell's home, and the pass runs on every core (the main process did both, one after the other)
    homes = None if _read_grasps(homes_file_name(key), key, "home") is not None else _home_cells(records)
    rows, home_rows, dof = _rolls_and_homes(scene, options, cells, homes or [], _all_cores(), progress)
    _write_grasps(rolls_file_name(key), key, "cell", rows, dof)
    if homes is not None:
        _write_grasps(homes_file_name(key), key, "home", home_rows, dof)
    out: dict = {}
    for (iy, ix), configs in rows:
        out.setdefault((top, iy, ix), []).append(configs)
    return out


def compute_top_rolls(scene, options, cells, workers: int = 1, progress: bool = False) -> tuple[list, int]:
    """The top grasp's free approaches (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches`)
    at ``cells`` ((iy, ix) of ``scene``'s grid): ``([((iy, ix), configurations), ...], dof)``, the same
    whatever ``workers`` (processes); ``progress``: a bar on stderr."""
    rows, _, dof = _rolls_and_homes(scene, options, cells, [], workers, progress)
    return rows, dof


def _on_terminal(progress: bool) -> bool:
    """Whether to draw a progress bar: asked for (``progress``) and stderr a terminal (on a pipe or a log
    file the line said before the work is enough; a bar there is thousands of carriage returns)."""
    import sys

    return bool(progress) and sys.stderr.isatty()


def _all_cores() -> int:
    """This machine's cores (the worker processes of a new empty map's grasp files)."""
    import os

    return os.cpu_count() or 1


#: Fewest cells worth the worker processes in :func:`_rolls_and_homes` (a small grid's are done here).
PARALLEL_CELLS = 64


def _home_cells(records: dict) -> list:
    """The (iy, ix) of the cells with an ``ok`` record, in (iy, ix) order (:func:`compute_homes`)."""
    from ..exact.records import OK

    return sorted((iy, ix) for (ix, iy), recs in records.items() if any(r.status == OK for r in recs))


def _rolls_and_homes(scene, options, roll_cells, home_cells, workers: int = 1,
                     progress: bool = False) -> tuple[list, list, int]:
    """``(rolls, homes, dof)``: the rows of :func:`compute_top_rolls` at ``roll_cells`` and of
    :func:`compute_homes` at ``home_cells`` ((iy, ix) each), in one pass over their cells (on ``workers``
    processes where there are :data:`PARALLEL_CELLS` or more; a cell's rows depend on the cell alone, so
    they are the same, in the same order); ``progress``: a bar on stderr."""
    from ..arm.model import shared_arm
    from ..exact.engine import evaluator_for
    from ..exact.evaluator import CellEvaluator
    from ..exact.executor import Executor, Progress, Work

    x, y = scene.grid_xy()
    want_roll, want_home = set(roll_cells), set(home_cells)
    tasks = [(iy, ix, [float(x[ix]), float(y[iy]), float(scene.base_height)], (iy, ix) in want_roll,
              (iy, ix) in want_home) for iy, ix in sorted(want_roll | want_home)]
    dof = shared_arm(scene.arm.name).model.nq
    bar = Progress("the top grasp's rolls, the homes", unit="cell") if _on_terminal(progress) else None
    if workers > 1 and len(tasks) >= PARALLEL_CELLS:
        work = Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _rolls_homes_of_cell,
                    CellEvaluator.close)
        with Executor(workers, keep_workers=True) as ex:
            per_cell = ex.map(work, tasks, bar)
    else:
        ev = CellEvaluator(scene, options)
        shown = bar.bar(len(tasks)) if bar is not None else None
        try:
            per_cell = []
            for t_ in tasks:
                per_cell.append(_rolls_homes_of_cell(ev, t_))
                if shown is not None:
                    shown.update(1)
        finally:
            ev.close()
            if shown is not None:
                shown.close()
    rolls = [((iy, ix), c) for (iy, ix, *_), (r, _) in zip(tasks, per_cell) for c in r]
    homes = [((iy, ix), q[None, :]) for (iy, ix, *_), (_, h) in zip(tasks, per_cell) for q in h]
    return rolls, homes, dof


def _rolls_homes_of_cell(ev, task) -> tuple[list, list]:
    """One cell of :func:`_rolls_and_homes`: its top grasp's free approaches and its free home branches."""
    iy, ix, p, roll, home = task
    p = np.asarray(p, dtype=float)
    return (ev.free_approaches(p, N_DIRECTIONS - 1) if roll else [], ev.home_branches(p) if home else [])


def alternative_grasps(scene, options, records: dict, first: dict | None = None, progress: bool = False,
                       workers: int = 1) -> dict:
    """``{(direction, iy, ix): [configurations (steps, dof), ...]}``: at every (cell, direction) of
    ``scene`` (an empty scene) that is ``ok`` in ``records``, every other grasp that passes the engine's
    first three checks: each IK branch of each column (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.free_approaches`
    with ``all_branches``), in the order the engine tries them, without the first tier's (the cached grasp,
    ``first``: the top grasp's rolls, :func:`top_roll_grasps`). Where an obstacle blocks the cached grasp
    the engine re-evaluates the direction and plans for the first free branches; measured on two scenes
    of each shipped arm (docs/BLOCKING.md, "The other IK branches"), every direction it still reached
    there had one of these clear. Computed once per empty map (15–30 s of one core for a 20 x 20 grid,
    spread over ``workers`` processes; ``progress``: say so on stderr) and kept as ``.npz`` (no objects)
    like the rolls."""
    import sys

    from ..exact.cache import cache_writable, empty_key

    key = empty_key(scene, options, 0)
    got = _read_grasps(branches_file_name(key), key, "pair")
    if got is not None:
        return got
    if progress:
        print(f"ers: the estimate checks the arm's other IK branches at the empty map's grasps: computing "
              f"them once ({scene.grid.cells} x {scene.grid.cells} bases, {_branches_time(scene, workers)}), "
              + ("then cached" if cache_writable() else "not kept (the cache folder cannot be written)"),
              file=sys.stderr)
    rows, dof = compute_alternatives(scene, options, records, first, workers=workers, progress=progress)
    _write_grasps(branches_file_name(key), key, "pair", rows, dof)
    out: dict = {}
    for k, configs in rows:
        out.setdefault(k, []).append(configs)
    return out


def _branches_time(scene, workers: int) -> str:
    """How long :func:`compute_alternatives` takes on ``scene``'s grid, in words: measured on 2 cores for
    a 20 x 20 grid, about 30 CPU-s for an analytical arm (the JACO), 80 for a searched redundant joint
    (the Panda), minutes for a numerical IK (the xArm7); scaled by the cells and ``workers``."""
    from ..arm.catalog import describe_arm

    spec = describe_arm(scene.arm.name).spec
    if spec.ik.solver == "numeric":
        return "minutes with a numerical IK"
    cpu = (80.0 if spec.redundancy is not None else 30.0) * scene.grid.cells ** 2 / 400
    return f"about {max(1, round(cpu / max(1, min(workers, 4))))} s"


def _alternatives_tasks(scene, records: dict, first: dict | None, cells=None) -> list:
    """One task a cell with an ``ok`` record, in (iy, ix) order: ``(iy, ix, base (3,), [(direction,
    [known configurations, ...]), ...])``, the known ones the first tier's (the cached grasp, ``first``)."""
    from ..exact.records import OK

    x, y = scene.grid_xy()
    want = None if cells is None else set(cells)
    tasks = []
    for (ix, iy), recs in sorted(records.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        if want is not None and (iy, ix) not in want:
            continue
        pairs = [(r.direction, [np.asarray(c, dtype=float)
                                for c in [r.approach, *(first or {}).get((r.direction, iy, ix), ())]])
                 for r in recs if r.status == OK and r.approach is not None and len(r.approach) > 0]
        if pairs:
            tasks.append((iy, ix, [float(x[ix]), float(y[iy]), float(scene.base_height)], pairs))
    return tasks


#: Two grasps of one (cell, direction) closer than this in joint space (the largest |Δq| over the joints
#: and the approach's configurations, rad) are one for the second tier: of such near copies only the first
#: the engine tries is kept (:func:`_alternatives_of_cell`). A searched redundant joint (the Panda's joint 7,
#: ``redundancy`` in the arm file) gives each IK branch again at neighbouring values of that joint: 35 a
#: grasp on the Panda's default grid, where joint 7 locked at four values gives 2.6; distinct branches
#: are further apart (none of the JACO's is dropped). Measured: docs/MODEL.md, "The Panda's joint 7".
BRANCH_TOLERANCE = 0.5


def _alternatives_of_cell(ev, task) -> list:
    """The rows of :func:`compute_alternatives` at one cell (a task of :func:`_alternatives_tasks`), from
    evaluator ``ev``: every free approach of every IK branch, in the engine's order, but the known ones and
    those within :data:`BRANCH_TOLERANCE` of a known or kept one."""
    iy, ix, p, pairs = task
    rows = []
    # the cell's directions from one IK solve (the same grasps as one free_approaches call each), the
    # known grasps left out before their approach is checked again (they passed it in the empty map), and
    # the near copies too (``within``: they would be dropped below whatever their approach)
    every = ev.free_approaches_of(np.asarray(p, dtype=float), [d for d, _ in pairs], all_branches=True,
                                  known=[known for _, known in pairs], within=BRANCH_TOLERANCE)
    for (direction, known), found in zip(pairs, every):
        kept = list(known)
        for configs in found:
            if not any(len(c) == len(configs) and np.abs(c - configs).max() <= BRANCH_TOLERANCE for c in kept):
                rows.append(((direction, iy, ix), configs))
                kept.append(configs)
    return rows


def compute_alternatives(scene, options, records: dict, first: dict | None = None,
                         cells=None, workers: int = 1, progress: bool = False) -> tuple[list, int]:
    """The rows of :func:`alternative_grasps` (at ``cells``, (iy, ix); default every cell of ``records``):
    ``([((direction, iy, ix), configurations), ...], dof)``, in (iy, ix) order whatever ``workers``
    (processes; a cell's rows depend on the cell alone, so the rows are the same); ``progress``: a bar
    on stderr."""
    from ..arm.model import shared_arm
    from ..exact.engine import evaluator_for
    from ..exact.evaluator import CellEvaluator
    from ..exact.executor import Executor, Progress, Work

    tasks = _alternatives_tasks(scene, records, first, cells)
    dof = shared_arm(scene.arm.name).model.nq
    if workers > 1 and len(tasks) > 1:
        work = Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _alternatives_of_cell,
                    CellEvaluator.close)
        with Executor(workers, keep_workers=True) as ex:
            per_cell = ex.map(work, tasks, Progress("other IK branches", unit="cell") if _on_terminal(progress) else None)
        return [row for rows in per_cell for row in rows], dof
    ev = CellEvaluator(scene, options)
    try:
        bar = Progress("other IK branches", unit="cell").bar(len(tasks)) if _on_terminal(progress) else None
        rows = []
        for task in tasks:
            rows += _alternatives_of_cell(ev, task)
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        return rows, dof
    finally:
        ev.close()


def empty_map_with_grasps(scene, options, alternatives: bool = True, workers: int | None = None,
                          progress: bool = False) -> bool:
    """Compute the exact empty map of ``scene`` (an empty scene) and its grasp files (the top grasp's
    rolls, :func:`top_roll_grasps`; the cells' home branches, :func:`home_grasps`; with ``alternatives``
    the other IK branches, :func:`alternative_grasps`) in one pass over its cells and keep them in the
    user cache, where neither the package nor the cache holds the map: whether it computed them.

    Each worker does a cell's grasp files right after the cell's map, from the same IK answers and home
    (kept in the process, :meth:`~ease_of_reach.exact.evaluator.CellEvaluator._solve_columns`): in passes
    of their own a cell's IK was solved again wherever the other worker had evaluated it for the map (on
    two workers, half the cells). The same records and rows as the map
    (:func:`~ease_of_reach.exact.engine.empty_records`) and the three functions compute one after the
    other: a cell's rows depend on the cell alone. ``workers``: local processes (default: every core);
    ``progress``: say so on stderr (a bar where it is a terminal)."""
    import os
    import sys
    from pathlib import Path

    from ..arm.catalog import describe_arm
    from ..exact.cache import cache_writable, default_cache_dir, empty_file_name, empty_key, packaged_empty_dir, save_empty
    from ..exact.engine import _fill_unreachable, evaluator_for, own_executor
    from ..exact.evaluator import CellEvaluator, cell_tasks
    from ..exact.executor import Progress, Work

    key = empty_key(scene, options, 0)
    name = empty_file_name(key)
    if any((Path(str(d)) / name).is_file() for d in (packaged_empty_dir(), default_cache_dir())):
        return False  # the map is cached: its grasp files are read or computed as before
    if not cache_writable():
        return False  # nothing could be kept for the passes after it to read: they compute as before
    if progress:
        from ..arm.model import get_arm

        numeric = get_arm(scene.arm.name).ik_choice[0] == "numerical"  # about 300 times EAIK's a pose
        print(f"ers: the estimate starts from the exact empty-scene map of this target and mount "
              f"({scene.grid.cells} x {scene.grid.cells} bases) and the arm's grasps there: computing them "
              f"once ({'a minute or two on two cores' if numeric else 'seconds'}), then cached in "
              f"{default_cache_dir()}", file=sys.stderr)
    x, y = scene.grid_xy()
    cells = cell_tasks(scene, options, x, y, 0, None)
    n = scene.grid.cells
    quarter = bool(getattr(options, "quarter_turns", False)) and quarter_turnable(scene)
    first, homes = cells, None
    if quarter:  # one quadrant computed, its cells turned into the others where the engine's homes agree
        first, homes = _quarter_plan(scene, options, cells)
    tasks = [(t, bool(alternatives)) for t in first]
    work = Work(evaluator_for, (scene.to_dict(), options.to_dict(), scene.file_hashes()), _cell_and_grasps,
                CellEvaluator.close)
    bar = Progress("empty scene", unit="cell") if _on_terminal(progress) else None
    recs, per_cell, pending = {}, {}, {}
    reachable = {(c.ix, c.iy) for c in cells}
    with own_executor(None, workers or os.cpu_count() or 1) as ex:
        for _, (ix, iy, rows, got) in ex.imap(work, tasks, bar):
            recs[(ix, iy)] = rows
            per_cell[(iy, ix)] = got
            if homes is not None:
                _add_turned(recs, per_cell, ix, iy, rows, got, homes, reachable, n, pending)
        # the cells no turn gave (their home or the source's on a joint limit, or another branch), and the
        # other IK branches of those turned whose branches wrap at a limit of the first joint
        rest = [(t, bool(alternatives)) for t in cells if (t.ix, t.iy) not in recs]
        rest += [(t, True, recs[(t.ix, t.iy)], *pending[(t.ix, t.iy)]) for t in cells if (t.ix, t.iy) in pending]
        if rest:
            for _, (ix, iy, rows, got) in ex.imap(work, rest, bar):
                recs[(ix, iy)] = rows
                per_cell[(iy, ix)] = got
    recs = _fill_unreachable(recs, scene.grid.cells, scene)
    dof = describe_arm(scene.arm.name).dof
    save_empty(default_cache_dir() / name, scene.grid.cells, recs, key, dof)
    cells = sorted(per_cell)  # (iy, ix): the rows' order of the passes of their own
    _write_grasps(rolls_file_name(key), key, "cell", [(c, q) for c in cells for q in per_cell[c][0]], dof)
    _write_grasps(homes_file_name(key), key, "home", [(c, q[None, :]) for c in cells for q in per_cell[c][1]], dof)
    if alternatives:
        _write_grasps(branches_file_name(key), key, "pair", [row for c in cells for row in per_cell[c][2]], dof)
    return True


def _cell_and_grasps(ev, task) -> tuple:
    """One cell of :func:`empty_map_with_grasps`: ``(ix, iy, records, (rolls, homes, alternatives))``, the
    engine's records of the cell (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.evaluate_task`), then
    where one is ``ok`` its rows of :func:`_rolls_homes_of_cell` and (with ``alternatives``)
    :func:`_alternatives_of_cell`, from the same inputs as their own passes give them. A task
    ``(cell, True, records, rolls, homes)`` (a cell turned from another, :func:`_add_turned`): its other IK
    branches alone, from those."""
    from ..exact.records import OK

    cell, alternatives, *known = task
    iy, ix = cell.iy, cell.ix
    p = [float(cell.x), float(cell.y), float(ev.scene.base_height)]
    if known:
        rows, rolls, homes_ = known
    else:
        rows = ev.evaluate_task(cell)
        if not any(r.status == OK for r in rows):
            return cell.ix, cell.iy, rows, ([], [], [])
        top_ok = any(r.direction == N_DIRECTIONS - 1 and r.status == OK for r in rows)
        rolls, homes_ = _rolls_homes_of_cell(ev, (iy, ix, p, top_ok, True))
    alts = []
    if alternatives:
        first = {(N_DIRECTIONS - 1, iy, ix): rolls} if rolls else {}
        pairs = [(r.direction, [np.asarray(c, dtype=float)
                                for c in [r.approach, *first.get((r.direction, iy, ix), ())]])
                 for r in rows if r.status == OK and r.approach is not None and len(r.approach) > 0]
        if pairs:
            alts = _alternatives_of_cell(ev, (iy, ix, p, pairs))
    return cell.ix, cell.iy, rows, (rolls, homes_, alts)


def quarter_turnable(scene) -> bool:
    """Whether the empty scene ``scene`` and its arm turn alike under a quarter turn about its target, so
    that :func:`empty_map_with_grasps` may compute one quadrant of its cells and turn it into the others
    (:class:`~ease_of_reach.exact.records.ExactOptions`' ``quarter_turns``): an upright cylinder on the table
    plane (no slab, whose edges would turn with it), the grid centred on it with an even number of cells,
    and an arm whose first joint turns the whole arm about the base's vertical (:func:`first_joint_turns`).
    Each turned cell is still checked against the engine's own home there (:func:`_add_turned`)."""
    g = scene.grid
    centred = g.center is None or np.allclose(g.center, scene.target.position, atol=1e-12)
    return (scene.target.shape == "cylinder" and not scene.table_is_slab and centred and g.cells % 2 == 0
            and first_joint_turns(scene.arm.name))


@cached("blocking.body.first_joint_turns", 16, "whether an arm's first joint turns the whole arm, per arm name")
def first_joint_turns(arm_name: str | None) -> bool:
    """Whether turning the arm's first joint by π/2 (either way) turns every joint's placement by a quarter
    turn about the base's vertical through its origin (checked at three configurations, to 1e-9), and its
    range holds a whole turn and more: then the arm at a base turned about the target is the arm at the
    base with its first joint turned (the JACO; not the Panda, whose first joint stops short)."""
    import pinocchio as pin

    from ..arm.model import shared_arm

    arm = shared_arm(arm_name)
    model = arm.model
    lo, hi = np.asarray(arm.lower, dtype=float), np.asarray(arm.upper, dtype=float)
    if model.nq < 1 or model.nq != model.nv or not (hi[0] - lo[0] > 2.5 * np.pi):
        return False
    data = model.createData()
    Rz = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rng = np.random.default_rng(0)
    qs = []
    for _ in range(3):
        q = rng.uniform(np.maximum(lo, -np.pi), np.minimum(hi, np.pi))
        q[0] = 0.0
        qs.append(q)

    def turns(sign: float) -> bool:  # the first joint's axis may point up or down
        for q in qs:
            pin.forwardKinematics(model, data, q)
            before = [(M.rotation.copy(), M.translation.copy()) for M in data.oMi[1:]]
            q2 = q.copy()
            q2[0] += sign * 0.5 * np.pi
            pin.forwardKinematics(model, data, q2)
            for (R, t), M in zip(before, data.oMi[1:]):
                if not (np.allclose(Rz @ R, M.rotation, atol=1e-9) and np.allclose(Rz @ t, M.translation, atol=1e-9)):
                    return False
        return True

    return turns(1.0) or turns(-1.0)


def _quarter_plan(scene, options, cells) -> tuple[list, dict]:
    """``(first, homes)``: the cells :func:`empty_map_with_grasps` computes first with quarter turns (the
    quadrant about the target with the fewest cells whose home is near a limit of the first joint), and
    the engine's home at every cell (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.home`, the first
    free branch, None where none is free), from one evaluator in this process (0.1 s for 400 cells)."""
    from ..exact.evaluator import CellEvaluator

    ev = CellEvaluator(scene, options)
    try:
        homes = {(c.ix, c.iy): ev.home(np.array([c.x, c.y, scene.base_height], dtype=float)) for c in cells}
        lo, hi = (np.asarray(v, dtype=float) for v in (ev.arm.lower, ev.arm.upper))
    finally:
        ev.close()
    n = scene.grid.cells
    quads = [[c for c in cells if (c.ix >= n // 2) == qx and (c.iy >= n // 2) == qy] for qx in (True, False)
             for qy in (True, False)]
    first = min(quads, key=lambda q: sum(not _turnable_home(homes[(c.ix, c.iy)], lo, hi) for c in q))
    cx, cy = (float(v) for v in scene.target.position[:2])
    distance = {(c.ix, c.iy): float(np.hypot(c.x - cx, c.y - cy)) for c in cells}
    return first, {**homes, "limits": (lo, hi), "distance": distance}


def _turnable_home(h, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Whether a cell whose home is ``h`` (rad, or None) answers as its turns do: a free home whose first
    joint's half-turn window (the IK's values nearest home, the planning range) lies inside its limits.
    Where it meets a limit the arm has fewer grasps there than a turned cell (the JACO's first joint
    stops at ±2π): such a cell is computed, never turned to or from."""
    return h is not None and h[0] - np.pi >= lo[0] - 1e-12 and h[0] + np.pi <= hi[0] + 1e-12


#: Bases nearer the target than this (m) are computed, never turned to or from (:func:`_add_turned`): the
#: arm's base link does not turn with its first joint, and it is not quite round (the JACO's: its
#: hull's quarter turn leaves it by up to 8 mm), so near the cup, where the arm folds back towards it and
#: the target stands beside it, a turned cell's answers can differ from the engine's (an 8 x 8 grid
#: 0.14 m apart: 4 of 1,088 (cell, direction) pairs, every one at bases 0.10-0.22 m from the cup).
TURN_MIN_DISTANCE = 0.30


def _add_turned(recs: dict, per_cell: dict, ix: int, iy: int, rows: list, got: tuple, homes: dict,
                reachable: set, n: int, pending: dict) -> None:
    """Add to ``recs`` ({(ix, iy): records}) and ``per_cell`` ({(iy, ix): (rolls, homes, alternatives)})
    the three quarter turns of cell (ix, iy)'s answers (:func:`empty_map_with_grasps` with quarter turns):
    the cell turned about the target (the base at (x, y) to (−y, x)), each direction to its turned one
    (:func:`~ease_of_reach.grasps.quarter_turn_permutation`), every configuration with its first joint
    turned by the difference of the engine's homes (``homes``: {(ix, iy): the first free branch}, and
    each cell's distance from the target). A turn is added only from a cell at least
    :data:`TURN_MIN_DISTANCE` from the target whose home is turnable (:func:`_turnable_home`) to a cell
    the engine would compute (``reachable``) whose home differs from it in the first joint alone, by a
    whole number of quarter turns (to 1e-7 rad). Where that home's half-turn window meets a limit of the
    first joint, only as :func:`_turned_within` says, and then its records, rolls and homes alone: its
    other IK branches are computed there by the engine (:func:`_cell_and_grasps`; ``pending``:
    {(ix, iy): (rolls, homes)}, filled here). The others are left for the engine."""
    from ..exact.records import NO_PATH, GraspRecord
    from ..grasps import quarter_turn_permutation

    lo, hi = homes["limits"]
    h0 = homes.get((ix, iy))
    if not _turnable_home(h0, lo, hi) or homes["distance"][(ix, iy)] < TURN_MIN_DISTANCE:
        return
    perm = quarter_turn_permutation()
    rolls, home_rows, alts = got
    planned = any(r.status == NO_PATH for r in rows)
    d_of, jx, jy = np.arange(len(perm)), ix, iy
    for _ in range(3):
        jx, jy = n - 1 - jy, jx  # (ix, iy) -> (n - 1 - iy, ix): the base at (x, y) to (-y, x)
        d_of = perm[d_of]
        hk = homes.get((jx, jy))
        if (jx, jy) not in reachable or hk is None:
            continue
        clipped = not _turnable_home(hk, lo, hi)
        if clipped and planned:
            continue  # a branch the engine could not plan to might wrap there and take a straight line
        shift = float(hk[0] - h0[0])
        turns = shift / (0.5 * np.pi)
        if not (np.allclose(hk[1:], h0[1:], atol=1e-7) and abs(turns - round(turns)) < 1e-7):
            continue

        def turn(q, shift=shift):
            if q is None:
                return None
            q = np.array(q, dtype=float, copy=True)
            q[..., 0] += shift
            return q

        if clipped and not _turned_within([q for r in rows for q in (r.q, r.path, r.approach, r.grasp_q)]
                                          + list(rolls), turn, lo[0], hi[0]):
            continue
        recs[(jx, jy)] = sorted((GraspRecord(jx, jy, int(d_of[r.direction]), r.status, turn(r.q), turn(r.path),
                                             turn(r.approach), turn(r.grasp_q)) for r in rows),
                                key=lambda r: r.direction)
        turned = ([turn(c) for c in rolls], [_into_first_joint_limits(turn(c), lo[0], hi[0]) for c in home_rows])
        if clipped:  # its other IK branches computed there
            pending[(jx, jy)] = turned
        else:
            per_cell[(jy, jx)] = (*turned, [((int(d_of[d]), jy, jx), turn(c)) for (d, _iy, _ix), c in alts])


def _turned_within(configurations: list, turn, lo: float, hi: float) -> bool:
    """Whether every one of ``configurations`` (each (..., dof) rad, or None), turned (``turn``), keeps its
    first joint within [``lo``, ``hi``] (rad). A cell whose home's half-turn window meets a limit of the
    first joint has the IK branches of the cell it is turned from, those beyond the limit wrapped a whole
    turn back, more than π from its home: tried after every other. Where its records and rolls stay within
    the limits, and no record of the cell turned needed a plan it could not find (which a wrapped branch
    might take a straight line to), they are that cell's turned. Its other IK branches are not: a branch
    the turned cell dropped as a near copy of a grasp (:data:`BRANCH_TOLERANCE`) is a whole turn from it
    once wrapped, and kept (computed there)."""
    def inside(q) -> bool:
        return q is None or bool(np.all((np.asarray(q)[..., 0] >= lo - 1e-12) & (np.asarray(q)[..., 0] <= hi + 1e-12)))

    return all(inside(turn(q)) for q in configurations)


def _into_first_joint_limits(q: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``q`` (..., dof), rad, with a first joint beyond [``lo``, ``hi``] moved a whole turn back into them
    (a home branch turned: the engine's IK gives the same placement of the arm within the limits)."""
    q = np.array(q, dtype=float, copy=True)
    q[..., 0] = np.where(q[..., 0] > hi + 1e-12, q[..., 0] - 2 * np.pi, q[..., 0])
    q[..., 0] = np.where(q[..., 0] < lo - 1e-12, q[..., 0] + 2 * np.pi, q[..., 0])
    return q


#: Version of the home branches' ``.npz`` layout (:func:`home_grasps`).
HOMES_FORMAT = 1


def homes_file_name(key: str) -> str:
    """The cache file of the cells' home branches (:func:`home_grasps`) of the empty map of ``key``."""
    return f"homes-{key}-v{HOMES_FORMAT}.npz"


def home_grasps(scene, options, records: dict) -> dict:
    """``{(iy, ix): [configuration (1, dof), ...]}``: at every cell of ``scene`` (an empty scene) with an
    ``ok`` record, every collision-free IK branch of its home
    (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.home_branches`; rad). Computed once per empty
    map (about a second for 20 x 20) and kept as ``.npz`` (no objects) like the rolls."""
    from ..exact.cache import empty_key

    key = empty_key(scene, options, 0)
    got = _read_grasps(homes_file_name(key), key, "home")
    if got is not None:
        return got
    rows, dof = compute_homes(scene, options, records, _all_cores())
    _write_grasps(homes_file_name(key), key, "home", rows, dof)
    out: dict = {}
    for k, q in rows:
        out.setdefault(k, []).append(q)
    return out


def compute_homes(scene, options, records: dict, workers: int = 1) -> tuple[list, int]:
    """The rows of :func:`home_grasps`: ``([((iy, ix), configuration (1, dof)), ...], dof)``, the same
    whatever ``workers`` (processes)."""
    _, rows, dof = _rolls_and_homes(scene, options, [], _home_cells(records), workers)
    return rows, dof
