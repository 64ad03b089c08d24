"""The one re-check of cached motions against obstacles: does a motion of the empty scene hit this obstacle.

The exact engine keeps, for every (cell, direction) the empty scene reaches, the motions of its grasp
(Eq. 1): the straight approach's configurations (pre-grasp first, contact last) and the path home →
pre-grasp. In a scene with obstacles both of its users ask whether those motions still miss them:

- the exact engine (:meth:`~ease_of_reach.exact.evaluator.CellEvaluator.recheck`): every ``ok`` record
  of one cell, its approach and path, the motion between consecutive configurations every
  ``max_joint_step``, against all the scene's obstacles;
- the estimate's body check (:class:`~ease_of_reach.blocking.body.GraspBodies`): the cached approach
  configurations alone, at every cell at once, one obstacle at a time, so that each obstacle's
  verdicts can be kept for the next scene.

Both go through :meth:`Recheck.blocked`, the differences being :class:`RecheckOptions` and what the
caller passes (one obstacle's :class:`Probe` or all of them, the motions it wants checked). The tests,
each deciding only what reaches the next, the verdict being coal's:

1. a motion's swept box (:attr:`Motions.box`, when given: :meth:`Recheck.swept_boxes`, which the
   exact engine keeps per cached record) against each obstacle's box;
2. each configuration, in one compiled pass per obstacle (:func:`~ease_of_reach.arm.kernels.body_codes`):
   its box, its spheres (:class:`~ease_of_reach.arm.spheres.SphereCover`), the hulls' bounds
   (:class:`~ease_of_reach.arm.spheres.HullBounds`: a sphere inside a hull meeting the obstacle is a
   collision, a separating axis of a polytope around the hull is "apart", else GJK on a solid hull's
   own vertices with the same margins), then coal on what is left,
   a motion left at its first collision;
3. with ``max_joint_step``, the motion between its configurations: swept spheres
   (:func:`~ease_of_reach.arm.spheres.sweep_bounds`) halved down to pieces of at most ``max_joint_step``
   rad, whose end configurations go to test 2 (the planner's own discrete criterion).

Frames: a probe's obstacles are placed in a frame with the world's axes whose origin is
``Probe.origin`` in the world (the exact engine: the world; the estimate: the cup's x, y and the table
top's z); each motion's arm base is at ``(Motions.base[m], Motions.z)`` in it. Lengths are metres,
angles radians.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RecheckOptions:
    """What of a cached motion :meth:`Recheck.blocked` checks.

    ``max_joint_step``: rad; the motion between consecutive configurations (:attr:`Motions.steps`) is
    checked every ``max_joint_step`` (the exact engine's resolution); None: the configurations alone
    (the estimate's shortcut: the approach's IK steps are ``approach_step``, 1 cm, apart).
    ``initial_step``: rad; the segments are first cut into pieces of at most this before halving (long
    pieces never pass the swept test: their bound grows with their length).
    ``path``: the path home → pre-grasp is part of the motion (the exact engine; the estimate: only the
    approach, measured in docs/BLOCKING.md). The caller builds its :class:`Motions` accordingly
    (:meth:`Motions.of_records`).
    """

    max_joint_step: float | None = None
    initial_step: float = 0.08
    path: bool = False

    def __post_init__(self):
        if self.max_joint_step is not None and not self.max_joint_step > 0:
            raise ValueError(f"max_joint_step must be positive (rad), not {self.max_joint_step}")
        if not self.initial_step > 0:
            raise ValueError(f"initial_step must be positive (rad), not {self.initial_step}")


#: The estimate's body check: the cached approach configurations alone.
CONFIGURATIONS = RecheckOptions()


@dataclass
class Motions:
    """Cached motions to re-check: configurations ``q`` (N, dof), rad, each motion's consecutive
    (``owner`` (N,): the motion of each, 0..M-1); motion ``m``'s arm base at
    ``(base[m, 0], base[m, 1], z)`` in the probes' frame (m); ``steps`` (N,) bool or None: ``q[i] →
    q[i + 1]`` is a straight joint-space segment of the motion (checked with ``max_joint_step``).
    Optional, computed where needed when None: ``C`` (N, S, 3) the sphere centres in the probes' frame,
    ``lo``, ``hi`` (N, 3) each configuration's box; ``box`` (M, 2, 3) each motion's swept box (the
    whole motion's hulls inside it) in the probes' frame; ``placements`` (N, dof + 1, 3, 4) each
    configuration's joint placements in its arm base's frame
    (:func:`~ease_of_reach.arm.kernels.joint_placements`), read by the compiled pass instead of computed."""

    q: np.ndarray
    owner: np.ndarray
    base: np.ndarray
    z: float
    steps: np.ndarray | None = None
    C: np.ndarray | None = None
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None
    box: np.ndarray | None = None
    placements: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.base)

    @classmethod
    def of_records(cls, records, options: RecheckOptions, base_xy, z: float, boxes=None) -> "Motions":
        """The motions of grasp records (each with ``approach`` and, with ``options.path``, ``path``
        (rad)), all with the arm base at ``base_xy`` (2,), ``z`` (m); ``boxes``: each record's swept box
        (M, 2, 3) in that frame, or None."""
        parts, steps, owner = [], [], []
        for m, r in enumerate(records):
            for seq in ([r.approach, r.path] if options.path else [r.approach]):
                seq = np.asarray(seq, dtype=float)
                parts.append(seq)
                s = np.ones(len(seq), dtype=bool)
                s[-1] = False
                steps.append(s)
                owner.append(np.full(len(seq), m, dtype=np.int64))
        dof = parts[0].shape[1] if parts else 0
        return cls(np.vstack(parts) if parts else np.zeros((0, dof)),
                   np.concatenate(owner) if owner else np.zeros(0, np.int64),
                   np.tile(np.asarray(base_xy, dtype=float)[:2], (len(records), 1)), float(z),
                   np.concatenate(steps) if steps else np.zeros(0, bool), box=boxes)


class Probe:
    """One obstacle (or a set of objects tested together) as :class:`Recheck` tests it: ``objects``
    (:class:`~ease_of_reach.arm.collision.EnvObject`, padded as the caller pads them) placed in the
    world; the probes' frame has the world's axes and its origin at world point ``origin`` (3,), m;
    ``box`` (lo (3,), hi (3,)) a bound of the objects in that frame, default their boxes' union. Holds
    their sphere scene, the primitive the hulls' bounds take (None for several objects, a mesh or a
    point cloud) and, made when first needed, coal's checker of the arm (no self-collision) against
    them.

    ``polytope``: one convex polytope (a mesh's inflated hull) is checked by the compiled pass too
    (kind 2, :func:`~ease_of_reach.arm.kernels.polytope_half`: GJK on the arm's hulls against the
    polytope itself, coal on what it leaves), its spheres tested against towers that hold it
    (:func:`~ease_of_reach.shapes.polytope_towers`); without it (or without the compiled kernels) the spheres test the
    polytope's face planes and coal decides every configuration they flag."""

    def __init__(self, recheck: "Recheck", objects, origin=(0.0, 0.0, 0.0), box=None, polytope: bool = False):
        import pinocchio as pin

        from . import kernels
        from .spheres import SphereScene

        self.objects = list(objects)
        self.origin = np.asarray(origin, dtype=float).reshape(3)
        frame = pin.SE3(np.eye(3), self.origin)
        self.spheres = SphereScene.from_objects(self.objects, frame, recheck.cover.joint)
        if box is None:
            b = self.spheres.aabbs()
            box = (b[:, 0].min(axis=0), b[:, 1].max(axis=0)) if len(b) else (np.full(3, np.inf), np.full(3, -np.inf))
        self.lo, self.hi = np.asarray(box[0], dtype=float), np.asarray(box[1], dtype=float)
        self.prim = None
        if len(self.objects) == 1 and not (self.spheres.polytopes or self.spheres.voxel_sets):
            self.prim = recheck.hull_bounds.primitive(self.objects[0], self.frame_T_obj(0))
        elif (polytope and kernels.COMPILED and len(self.objects) == 1 and len(self.spheres.polytopes) == 1
              and getattr(self.objects[0], "polytope", None) is not None):
            T = self.frame_T_obj(0)
            half, towers = self.objects[0].polytope
            self.prim = (kernels.POLYTOPE, T.rotation.copy(), T.translation.copy(), half)
            self.spheres = _placed_towers(towers, T, recheck.cover.joint)
        self._arm = recheck.arm
        self._checker = None

    @functools.cached_property
    def body_obstacle(self):
        """:attr:`prim` and the probe's box as the compiled pass takes them
        (:func:`~ease_of_reach.arm.kernels.obstacle_consts`), made once: a probe is checked by each tier."""
        from .kernels import obstacle_consts

        return obstacle_consts((self.lo, self.hi), self.prim)

    def frame_T_obj(self, i: int):
        """Object ``i``'s placement in the probes' frame."""
        import pinocchio as pin

        return pin.SE3(np.eye(3), -self.origin) * self.objects[i].world_T_obj

    @property
    def checker(self):
        """Coal's test of the arm (no self-collision) against the objects."""
        if self._checker is None:
            from .collision import CollisionChecker

            self._checker = CollisionChecker(self._arm, self.objects, self_collision=False)
        return self._checker

    def meets(self, box: np.ndarray) -> np.ndarray:
        """(M,) whether swept boxes ``box`` (M, 2, 3) meet this probe's box."""
        return np.all((box[:, 0] <= self.hi) & (self.lo <= box[:, 1]), axis=1)


class Recheck:
    """The re-check of one arm's cached motions (:meth:`blocked`): its sphere cover, the hulls' bounds
    and the sweep bounds, built once."""

    def __init__(self, arm, cover=None):
        from .spheres import SphereCover

        self.arm = arm
        self.cover = cover if cover is not None else SphereCover.from_arm(arm)

    @functools.cached_property
    def hull_bounds(self):
        """The arm's hulls' bounds (:class:`~ease_of_reach.arm.spheres.HullBounds`), built once."""
        from .spheres import HullBounds

        return HullBounds.for_arm(self.arm)

    @functools.cached_property
    def hull_group(self) -> np.ndarray:
        """(L,) each hull's group of spheres in :attr:`cover`, -1 where it has none."""
        present = np.unique(self.cover.geom)
        return np.array([int(np.searchsorted(present, g)) if g in present else -1
                         for g in range(len(self.hull_bounds.joint))], dtype=np.int64)

    @functools.cached_property
    def sweep_L(self) -> np.ndarray:
        """The sweep bounds (:func:`~ease_of_reach.arm.spheres.sweep_bounds`), m a radian."""
        from .spheres import sweep_bounds

        return sweep_bounds(self.cover, self.arm.model)

    def swept_boxes(self, motions: Motions, step: float = 0.08) -> np.ndarray:
        """(M, 2, 3) each motion's swept box in the probes' frame, m: a box containing the arm's hulls at
        every configuration and along every step (:attr:`Motions.steps`) of the motion: the spheres at
        the middle of pieces of at most ``step`` rad grown by the sweep bound (as
        :func:`~ease_of_reach.arm.spheres.swept_aabbs`: the same boxes, min and max being exact), in the
        arm base's frame, then moved to the motion's base; for :attr:`Motions.box`. Every motion needs
        a configuration."""
        from .spheres import split_segments

        q, owner = motions.q, motions.owner
        s = np.flatnonzero(motions.steps) if motions.steps is not None else np.zeros(0, dtype=np.int64)
        pa, pb, ids = split_segments(np.vstack([q, q[s]]), np.vstack([q, q[s + 1]]), step)
        own = np.concatenate([owner, owner[s]])[ids]
        C = self.cover.centres(0.5 * (pa + pb))
        R = self.cover.radius[None, :] + (0.5 * np.abs(pb - pa)) @ self.sweep_L
        lo, hi = (C - R[..., None]).min(axis=1), (C + R[..., None]).max(axis=1)  # (pieces, 3)
        order = np.argsort(own, kind="stable")
        starts = np.searchsorted(own[order], np.arange(len(motions)))
        boxes = np.stack([np.minimum.reduceat(lo[order], starts, axis=0), np.maximum.reduceat(hi[order], starts, axis=0)],
                         axis=1)
        return boxes + np.column_stack([motions.base, np.full(len(motions), motions.z)])[:, None, :]

    def probe(self, objects, origin=(0.0, 0.0, 0.0), box=None, polytope: bool = False) -> Probe:
        """A :class:`Probe` of ``objects`` for this arm (``polytope``: as :class:`Probe`'s)."""
        return Probe(self, objects, origin, box, polytope)

    def blocked(self, probes, motions: Motions, options: RecheckOptions = CONFIGURATIONS,
                need: np.ndarray | None = None, swept=None,
                hit_hulls: np.ndarray | None = None) -> np.ndarray:
        """(M,) bool: the motions some probe of ``probes`` meets (coal's verdict), among ``need`` (M,)
        bool (default all; the others are False). Probes are tried in order, each only on the motions
        no probe before it blocks. ``swept``: the sphere scene of every probe's objects for the swept
        test (:class:`~ease_of_reach.arm.spheres.SphereScene` in the probes' frame; default built here),
        read only with ``options.max_joint_step``. ``hit_hulls``: an (M,) int64 array (or None) where
        the compiled pass writes, for each motion it proves blocked, the hull that showed it
        (:func:`~ease_of_reach.arm.kernels.body_codes`; the estimate reads the hand's from it, :meth:`~ease_of_reach.blocking.body.GraspBodies._hand_verdicts`)."""
        M = len(motions)
        out = np.zeros(M, dtype=bool)
        live = np.ones(M, dtype=bool) if need is None else np.asarray(need, dtype=bool)
        if motions.box is not None:
            near = np.zeros(M, dtype=bool)
            for p in probes:
                near |= p.meets(motions.box)
            live = live & near  # a motion whose swept box misses every obstacle's box: clear
        if not live.any():
            return out
        owner = motions.owner
        if len(probes) > 1 and motions.C is None:
            motions = self._with_spheres(motions, np.flatnonzero(live[owner]))  # placed once for every probe
        for k, p in enumerate(probes):
            rows = np.flatnonzero(live[owner] if k == 0 else live[owner] & ~out[owner])
            if not len(rows):
                break
            out |= self.configurations_hit(p, motions, rows, hit_hulls)
        if options.max_joint_step is None or motions.steps is None:
            return out
        seg = np.flatnonzero(motions.steps & live[owner] & ~out[owner])
        if len(seg):
            if swept is None:
                swept = self.sweep_scene(probes)
            out |= self._segments_hit(probes, swept, motions, seg, options)
        return out

    def sweep_scene(self, probes):
        """The sphere scene of every object of ``probes`` (which share one frame), for the swept test."""
        import pinocchio as pin

        from .spheres import SphereScene

        origin = probes[0].origin if probes else np.zeros(3)
        return SphereScene.from_objects([o for p in probes for o in p.objects], pin.SE3(np.eye(3), origin),
                                        self.cover.joint)

    def configurations_hit(self, probe: Probe, motions: Motions, rows: np.ndarray,
                           hit_hulls: np.ndarray | None = None) -> np.ndarray:
        """(M,) bool: the motions whose configurations ``rows`` (indices into ``motions.q``, in runs of
        one motion each) ``probe`` meets at some configuration: coal's verdict on those the spheres and
        the hulls' bounds cannot decide. The compiled pass (:func:`~ease_of_reach.arm.kernels.body_codes`)
        decides what it can (GJK on the solid hulls included); without it (or for a probe that is not one
        box or cylinder) the three tests run one after the other. ``hit_hulls``: as :meth:`blocked`'s."""
        from . import kernels

        M = len(motions)
        q, owner, base, z = motions.q, motions.owner, motions.base, motions.z
        got = None
        if probe.prim is not None:
            got = kernels.body_codes(self.cover.consts, self.hull_bounds.consts, probe.spheres.consts, q, rows, owner,
                                     base, z, None, probe.body_obstacle, M, C=motions.C, lo=motions.lo,
                                     hi=motions.hi, hull_group=self.hull_group, solid=self.hull_bounds.solid_consts,
                                     hit_hulls=hit_hulls, placements=motions.placements)
        if got is not None:
            out, flagged = got
        else:  # the boxes, the spheres, then the hulls' bounds (a sure collision blocks its motion)
            out = np.zeros(M, dtype=bool)
            C, lo, hi = self._placed(motions, rows)
            near = rows[np.all(lo[rows] <= probe.hi, axis=1) & np.all(hi[rows] >= probe.lo, axis=1)]
            flagged = near[_spheres_hit(C, near, probe.spheres, self.cover)]
            if len(flagged) and probe.prim is not None and probe.prim[0] != kernels.POLYTOPE:
                off = np.column_stack([base[owner[flagged]], np.full(len(flagged), z)])
                codes = self.hull_bounds.verdicts(self.cover, q[flagged], off, probe.objects[0], probe.frame_T_obj(0),
                                                  group=owner[flagged])
                out[owner[flagged[codes == kernels.COLLIDES]]] = True
                flagged = flagged[(codes == kernels.UNDECIDED) & ~out[owner[flagged]]]
        if len(flagged) == 0:
            return out
        checker = probe.checker
        current, done = None, -1
        for i, e in zip(flagged.tolist(), owner[flagged].tolist()):  # a motion's configurations are consecutive
            if e == done:
                continue
            xy = (float(base[e, 0]), float(base[e, 1]))
            if xy != current:  # the motions of one cell are consecutive too: one move of the base for them all
                checker.set_base(probe.origin + np.array([xy[0], xy[1], z]))
                current = xy
            if checker.in_collision(q[i]):
                out[e] = True
                done = e
        return out

    def _placed(self, motions: Motions, rows: np.ndarray):
        """``(C, lo, hi)`` of ``motions`` with at least ``rows`` filled: its own where it has them."""
        if motions.C is None or motions.lo is None:
            motions = self._with_spheres(motions, rows)
        return motions.C, motions.lo, motions.hi

    def _with_spheres(self, motions: Motions, rows: np.ndarray) -> Motions:
        """``motions`` with its spheres' centres and boxes placed (:func:`place`) at ``rows`` at least
        (all of them when ``rows`` are most of them; the other rows' are not read)."""
        n, S = len(motions.q), len(self.cover.radius)
        if len(rows) * 4 >= n * 3:
            C, lo, hi = place(self.cover, motions.q, motions.base[motions.owner], motions.z)
        else:
            C, lo, hi = np.zeros((n, S, 3)), np.zeros((n, 3)), np.zeros((n, 3))
            if len(rows):
                C[rows], lo[rows], hi[rows] = place(self.cover, motions.q[rows], motions.base[motions.owner[rows]],
                                                    motions.z)
        return dataclasses.replace(motions, C=C, lo=lo, hi=hi)

    def _segments_hit(self, probes, swept, motions: Motions, seg: np.ndarray, options: RecheckOptions) -> np.ndarray:
        """(M,) bool: the motions one of whose segments ``q[seg[k]] → q[seg[k] + 1]`` meets a probe at a
        configuration every ``max_joint_step``: conservative bisection (swept spheres against ``swept``:
        a piece they prove apart is clear), pieces of at most ``max_joint_step`` rad checked at their
        ends (:meth:`configurations_hit`). A motion is blocked exactly when coal finds a collision at one
        of those configurations (the planner's own discrete criterion, at a resolution at least as
        fine): every test before coal is conservative, so whatever it lets through, the verdict is that
        of the fixed dyadic check points. Once a motion is blocked its other pieces are not tested."""
        from .spheres import split_segments

        M = len(motions)
        blocked = np.zeros(M, dtype=bool)
        a, b, ids = split_segments(motions.q[seg], motions.q[seg + 1], options.initial_step)
        ids = motions.owner[seg][ids]
        L, r0 = self.sweep_L, self.cover.radius
        checked: set[bytes] = set()  # configurations found clear
        while len(ids):
            mid = 0.5 * (a + b)
            r = r0[None, :] + (0.5 * np.abs(b - a)) @ L
            C = self.cover.centres(mid)
            C += np.column_stack([motions.base[ids], np.full(len(ids), motions.z)])[:, None, :]
            hit = swept.maybe_hit(C, r, self.cover)
            a, b, ids, mid = a[hit], b[hit], ids[hit], mid[hit]
            if not len(ids):
                break
            leaf = np.linalg.norm(b - a, axis=1) <= options.max_joint_step
            leaves = np.flatnonzero(leaf & ~blocked[ids])
            if len(leaves):
                Q, own, seen = [], [], set()
                for k in leaves[np.argsort(ids[leaves], kind="stable")].tolist():
                    for q in (a[k], b[k]):
                        key = q.tobytes()
                        if key in checked or (ids[k], key) in seen:
                            continue
                        seen.add((ids[k], key))
                        Q.append(q)
                        own.append(ids[k])
                if Q:
                    leaf_motions = Motions(np.array(Q), np.array(own, dtype=np.int64), motions.base, motions.z)
                    rows = np.arange(len(Q))
                    if len(probes) > 1:
                        leaf_motions = self._with_spheres(leaf_motions, rows)
                    hit_now = np.zeros(M, dtype=bool)
                    for p in probes:
                        live = rows[~hit_now[leaf_motions.owner]]
                        if not len(live):
                            break
                        hit_now |= self.configurations_hit(p, leaf_motions, live)
                    blocked |= hit_now
                    for q, e in zip(Q, own):
                        if not hit_now[e]:
                            checked.add(q.tobytes())
            keep = ~leaf & ~blocked[ids]
            a, b, ids, mid = a[keep], b[keep], ids[keep], mid[keep]
            a, b, ids = np.concatenate([a, mid]), np.concatenate([mid, b]), np.concatenate([ids, ids])
        return blocked


def _placed_towers(towers: tuple[list, list], T, sphere_joint: np.ndarray):
    """A :class:`~ease_of_reach.arm.spheres.SphereScene` of ``towers`` (:func:`~ease_of_reach.shapes.polytope_towers`, in the
    polytope's own frame) placed by ``T`` (pin.SE3: a turn about z and a translation, as a mesh is
    placed), every sphere tested against each."""
    from .spheres import SphereScene

    R, p = np.asarray(T.rotation), np.asarray(T.translation)
    boxes, cylinders = towers
    S = len(sphere_joint)
    z3 = np.zeros((0, 3))
    bR = np.array([R @ b[0] for b in boxes]).reshape(-1, 3, 3)
    bp = np.array([R @ b[1] + p for b in boxes]).reshape(-1, 3) if boxes else z3
    bh = np.array([b[2] for b in boxes]).reshape(-1, 3) if boxes else z3
    cp = np.array([R @ c[0] + p for c in cylinders]).reshape(-1, 3) if cylinders else z3
    return SphereScene(bR, bp, bh, cp, np.array([c[1] for c in cylinders], dtype=float),
                       np.array([c[2] for c in cylinders], dtype=float), np.ones((len(boxes), S), dtype=bool),
                       np.ones((len(cylinders), S), dtype=bool), (), ())


def _spheres_hit(C: np.ndarray, rows: np.ndarray, spheres, cover) -> np.ndarray:
    """(len(rows),) whether the spheres (centres ``C[rows]``, of ``C`` (N, S, 3); ``cover``'s radii) may
    touch the objects of ``spheres`` (a :class:`~ease_of_reach.arm.spheres.SphereScene`): the compiled
    test reads the centres where they are (gathering them first cost as much as the test)."""
    from .kernels import scene_hit_rows

    if spheres.polytopes or spheres.voxel_sets:
        return spheres.maybe_hit(C[rows], cover.radius, cover)
    return scene_hit_rows(spheres.consts, cover.consts, C, rows, cover.radius)


def place(cover, q: np.ndarray, base_xy: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(centres (N, S, 3), lo (N, 3), hi (N, 3))``: the sphere centres of configurations ``q`` (N, dof),
    rad, each with its arm base at ``base_xy`` (N, 2), ``z`` in the probes' frame (m), and each
    configuration's box (:func:`boxes`)."""
    C = cover.centres(q) if len(q) else np.zeros((0, len(cover.radius), 3))
    C += np.column_stack([base_xy, np.full(len(q), z)])[:, None, :]
    return (C, *boxes(C, cover.radius))


def boxes(C: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi), (N, 3) each: the boxes of configurations' spheres (centres C (N, S, 3), radii r (S,), m):
    compiled (:func:`~ease_of_reach.arm.kernels.sphere_boxes`), else one sphere at a time (a reduction
    over the middle axis is 7x slower; the same numbers either way: x ± r rounds the same, min and max
    are exact)."""
    from .kernels import sphere_boxes

    got = sphere_boxes(C, r) if len(C) else None
    if got is not None:
        return got
    lo = np.full((len(C), 3), np.inf)
    hi = np.full((len(C), 3), -np.inf)
    for s, rs in enumerate(r.tolist()):
        np.minimum(lo, C[:, s] - rs, out=lo)
        np.maximum(hi, C[:, s] + rs, out=hi)
    return lo, hi
