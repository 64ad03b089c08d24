"""The per-cell evaluator: the four checks of the 17 approach directions at one arm base.

:class:`CellEvaluator` holds one scene's collision checkers and planner (one per worker process);
:meth:`~CellEvaluator.evaluate` runs the checks from scratch, :meth:`~CellEvaluator.recheck` reuses a
cell's empty-scene records (Eq. 1). :func:`cell_tasks` lists the cells of a grid worth evaluating.
The method and its determinism: :mod:`ease_of_reach.exact`. Lengths are metres, angles radians.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from typing import Iterable, NamedTuple

import coal
import numpy as np

from ..arm.collision import CollisionChecker, EnvObject, env_objects
from ..arm.kernels import follow_approaches
from ..arm.contact import HandContact, contact_target
from ..arm.model import ArmModel, get_arm, shared_arm
from ..arm.recheck import Motions, Recheck, RecheckOptions
from ..arm.spheres import ConfigSpheres, PairProofs, SphereCover
from ..grasps import N_DIRECTIONS, approach_directions, approach_offsets, grasp_point, grasp_poses, top_rolls
from ..arm.opening import fits, hand_opening, target_width
from ..planning import Planner
from .records import APPROACH_BLOCKED, IN_COLLISION, NO_PATH, OK, UNREACHABLE, ExactOptions, GraspRecord
from ..memo import Memo, cached


def task_seed(seed: int, ix: int, iy: int, k: int, attempt: int, roll: int = 0) -> int:
    """Seed of one planning query, independent of worker count and evaluation order (``roll``: the
    top grasp's roll index; roll 0 keeps the seeds of the single-roll engine)."""
    ss = np.random.SeedSequence([int(seed) & 0xFFFFFFFF, ix, iy, k, attempt] + ([roll] if roll else []))
    return int(ss.generate_state(1)[0])


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@cached("exact.evaluator.bisection_order", 1024, "OMPL's bisection order of n states per n")
def bisection_order(n: int) -> np.ndarray:
    """The indices 0..n-1 of n states along a motion in OMPL's bisection order (the middle of the
    range first, then the middles of both halves, breadth first)."""
    order = np.empty(n, dtype=np.int64)
    queue, k, head = [(0, n - 1)], 0, 0
    while head < len(queue):
        lo, hi = queue[head]
        head += 1
        mid = (lo + hi) // 2
        order[k] = mid
        k += 1
        if lo < mid:
            queue.append((lo, mid - 1))
        if hi > mid:
            queue.append((mid + 1, hi))
    order.flags.writeable = False
    return order


class CellTask(NamedTuple):
    """One cell to evaluate: grid indices, base position (m), seed, and its empty-scene records (or None)."""

    ix: int
    iy: int
    x: float
    y: float
    seed: int
    cached: list[GraspRecord] | None


#: Per arm identity: [configurations given to the swept test, proven free by it] in this process
#: (:meth:`CellEvaluator._swept_useful`; one entry an arm loaded, two ints each).
_SWEPT_TALLIES: dict[str, list[int]] = {}


def _listed_collide(checker: CollisionChecker, q: np.ndarray, count: int, ids: np.ndarray,
                    approach: bool = False) -> bool:
    """Coal's verdict on ``q`` given the sphere prefilter's list for it
    (:meth:`~ease_of_reach.arm.spheres.ConfigSpheres.maybe_hit_pairs`): ``count`` -1, the whole test;
    0, free (every pair proven apart); else the narrow phase on ``ids[:count]`` alone."""
    if count < 0:
        return checker.in_collision(q, approach=approach)
    return count > 0 and checker.pairs_collide(q, ids[:count].tolist(), approach=approach)


def _nearest_home(q: np.ndarray, branches, home: np.ndarray) -> list:
    """``branches`` (indices into ``q`` (branches, dof), rad) by their joint-space distance from ``home``,
    nearest first, ties in their order: the order the engine tries them in. Each distance is
    ``np.linalg.norm``'s of a vector (``sqrt(d.dot(d))``), without its wrapper."""
    sqrt = math.sqrt
    keyed = []
    for b in branches:
        d = q[b] - home
        keyed.append((sqrt(d.dot(d)), b))
    keyed.sort(key=lambda kb: kb[0])  # stable: ties keep the branches' order
    return [b for _, b in keyed]


class _Stacks:
    """Approaches (arrays, rad) grouped by shape and stacked, to tell in one pass whether an approach is
    within a distance of one of them: :meth:`CellEvaluator._is_known` and :meth:`CellEvaluator._is_near`
    for many arrays at once, with the same verdicts (the largest |Δq| is exact whatever the order)."""

    __slots__ = ("items", "_stacked")

    def __init__(self, items):
        self.items = list(items)
        self._stacked: dict | None = None

    def add(self, a: np.ndarray) -> None:
        """Add approach ``a``."""
        self.items.append(a)
        self._stacked = None

    def within(self, configs: np.ndarray, tol: float, same_shape: bool = False) -> bool:
        """Whether one of the approaches is within ``tol`` rad of ``configs`` (every |Δq| of the joints and
        steps at most ``tol``), among those of its shape (``same_shape``: :meth:`CellEvaluator._is_known`)
        or its length (:meth:`CellEvaluator._is_near`; one of another shape but that length is compared
        on its own, as there)."""
        if not self.items:
            return False
        if self._stacked is None:
            groups: dict = {}
            for a in self.items:
                groups.setdefault(a.shape, []).append(a)
            self._stacked = {shape: np.stack(g) for shape, g in groups.items()}
        S = self._stacked.get(configs.shape)
        if S is not None:
            d = np.abs(S - configs)
            if bool(((d <= tol).all(axis=tuple(range(1, d.ndim)))).any() if same_shape
                    else (d.reshape(len(d), -1).max(axis=1) <= tol).any()):
                return True
        if same_shape:
            return False
        return any(shape != configs.shape and len(shape) and shape[0] == len(configs)
                   and any(np.abs(a - configs).max() <= tol for a in S)
                   for shape, S in self._stacked.items())


class CellEvaluator:
    """Evaluates the 17 directions at any base position of one scene (one per worker process)."""

    def __init__(self, scene, options: ExactOptions = ExactOptions(), arm: ArmModel | None = None):
        self.scene = scene
        self.options = options
        self.arm = arm if arm is not None else shared_arm(scene.arm.name)
        self.ik = self.arm.arm.ik()
        self.home_q = self.arm.arm.home_q  # the IK's reference for joints that wrap (rad)
        objects = env_objects(scene, options.padding)
        # The contact stop and the approach's target rule (:mod:`ease_of_reach.arm.contact`).
        bare, padded, world_T_target = contact_target(scene, options.padding)
        self.contact = HandContact(self.arm, bare, padded, world_T_target)
        fingers = [g for g, f in zip(self.contact.geoms, self.contact.fingers) if f]
        contact_obj = EnvObject("target_contact", "target_contact", bare, world_T_target)
        self.checker = CollisionChecker(self.arm, objects, contact=(contact_obj, fingers))
        # For re-checking cached empty-scene motions: the obstacles alone (self, table and cup were
        # already checked in the empty scene), one probe each, in the world frame (:mod:`..arm.recheck`).
        self.obstacle_objects = [o for o in objects if o.kind == "obstacle"]
        self.cover = SphereCover.from_arm(self.arm)
        self.objects = objects
        self.rechecker = Recheck(self.arm, self.cover)
        self.sweep_L = self.rechecker.sweep_L
        self.recheck_options = RecheckOptions(max_joint_step=options.max_joint_step, path=True)
        self.obstacle_probes = [self.rechecker.probe([o]) for o in self.obstacle_objects]
        self.obstacles_probe = self.rechecker.probe(self.obstacle_objects)  # all of them: the home, the sweeps
        # The spheres as a prefilter of the straight-segment checks (verdicts stay coal's).
        self.config_spheres = ConfigSpheres(self.cover, self.checker)
        self._pair_proofs: PairProofs | None = None  # the flagged pairs' proofs before coal: on first use
        self.set_base(np.array([0.0, 0.0, scene.base_height]))
        self.planner = Planner(self.checker.is_valid, self.arm.lower, self.arm.upper, options.planner(), self._all_free)
        self._planner_home: np.ndarray | None = None
        self.p_grasp_world = grasp_point(scene)
        self.approach_offsets = approach_offsets(options.standoff, options.approach_step)
        # The IK columns of a cell: directions 0..15, then the top grasp once per roll.
        self.rolls = top_rolls(max(1, options.top_rolls))
        self.columns = [(k, 0) for k in range(N_DIRECTIONS - 1)] + [(N_DIRECTIONS - 1, r) for r in range(len(self.rolls))]
        self._stops: dict = {}
        #: its cache (:class:`~ease_of_reach.memo.Memo`): each base's home IK, branch order and verdicts
        #: (:meth:`home`), by the base's bytes
        self.memo = Memo({"home": self.HOMES_KEPT}, name="exact evaluator")
        self.opening = hand_opening(scene.arm.name)  # m, between the open finger tips
        self._bearing = 0.0
        # configurations given to the swept test and proven free by it, per arm and process: an evaluator
        # of the next stage or fine-map round (a new one on the same worker) does not try it again
        self._swept_tally = _SWEPT_TALLIES.setdefault(getattr(getattr(self.arm, "arm", None), "identity_sha256", None)
                                                      or str(id(self.arm)), [0, 0])

    # -- geometry ------------------------------------------------------------------------------------
    def set_base(self, p_base_world: np.ndarray) -> None:
        """Put the arm base at ``p_base_world`` (m) for every checker of this evaluator."""
        self.checker.set_base(p_base_world)
        if hasattr(self, "config_spheres"):
            self.config_spheres.set_base()
        if getattr(self, "_pair_proofs", None) is not None:
            self._pair_proofs.set_base()

    @property
    def pair_proofs(self) -> PairProofs:
        """The checker's flagged pairs proven apart before coal (:class:`~ease_of_reach.arm.spheres.PairProofs`,
        on the arm's hull bounds), built on first use."""
        if self._pair_proofs is None:
            self._pair_proofs = PairProofs(self.rechecker.hull_bounds, self.cover, self.checker)
        return self._pair_proofs

    def base_world(self, x: float, y: float) -> np.ndarray:
        """World position (m) of the arm base at grid cell centre (x, y)."""
        return np.array([x, y, self.scene.base_height])

    def contact_stop(self, k: int, bearing: float, roll: int = 0) -> float:
        """The contact offset ``s*`` (m) of direction ``k`` (roll index ``roll`` for the top grasp) at a
        base seen from the cup at ``bearing``: how far before the axis pose the open hand first
        touches the target (:class:`~ease_of_reach.arm.contact.HandContact`). Computed once per
        direction (the side directions and, for a cylinder target, the top's rolls do not depend on
        the base)."""
        top = k == N_DIRECTIONS - 1
        symmetric = isinstance(self.contact.target, coal.Cylinder)
        key = (k, roll, None if (not top or symmetric) else round(float(bearing), 12))
        s = self._stops.get(key)
        if s is None:
            # From the key only (a cylinder about the grasp point's vertical: bearing 0 stands for
            # every bearing), so that the stop does not depend on which base asked first.
            b = 0.0 if key[2] is None else key[2]
            T = grasp_poses(self.p_grasp_world, b, 0.0, [0.0], top_roll=self.rolls[roll])[k, 0]
            s = self.contact.contact_offset(T, approach_directions()[k])
            self._stops[key] = s
        return s

    def column_poses(self, p_base_world: np.ndarray, columns: Iterable[int] | None = None) -> np.ndarray:
        """``world_T_ee`` (n_columns, n_steps, 4, 4) of every IK column (:attr:`columns`) along its
        approach: the pre-grasp (``standoff`` before the contact pose) first, the contact pose last.
        ``columns``: only these column indices are filled (the others stay zero)."""
        bearing = self.bearing_to_base(p_base_world)
        out = np.zeros((len(self.columns), len(self.approach_offsets), 4, 4))
        by_roll = {}
        wanted = range(len(self.columns)) if columns is None else columns
        for c in wanted:
            k, r = self.columns[c]
            if r not in by_roll:
                offs = np.array([self.contact_stop(kk, bearing, r) if (kk == N_DIRECTIONS - 1 or r == 0) else 0.0
                                 for kk in range(N_DIRECTIONS)])
                by_roll[r] = grasp_poses(self.p_grasp_world, bearing, self.options.standoff,
                                         offs[:, None] + self.approach_offsets[None, :], top_roll=self.rolls[r])
            out[c] = by_roll[r][k]
        return out

    def bearing_to_base(self, p_base_world: np.ndarray) -> float:
        """Azimuth (rad) of the base seen from the cup."""
        d = p_base_world[:2] - self.p_grasp_world[:2]
        return float(np.arctan2(d[1], d[0]))

    def home(self, p_base_world: np.ndarray, every: bool = False):
        """The home configuration at this base: the hand pointing down at the arm's ``home.ee_xyz``
        (default: the options' ``home_ee_xyz``) in the base frame turned toward the cup (rolled by the arm's ``home.ee_roll``), so that the map is invariant
        under rotations about the cup; of its IK branches, the collision-free one nearest the arm's
        ``home.prefer_q`` (the JACO: the upper arm nearest vertical). None if every branch collides
        (e.g. an obstacle on the base). ``every``: the list of every collision-free branch in that order
        (:meth:`home_branches`).
        """
        if not np.array_equal(self.checker.world_T_base.translation, p_base_world):
            self.set_base(p_base_world)
        key = np.asarray(p_base_world, dtype=float).tobytes()
        held = self.memo.get("home", key, lambda: self._home_solutions(p_base_world))
        q_h, ok_h, order, free = held
        for b in order:  # the branches in order, each verdict computed once and kept
            if ok_h[b] and b not in free:
                free[b] = not self.checker.in_collision(q_h[b])
            if not every and ok_h[b] and free[b]:
                return q_h[b].copy()
        if every:
            return [q_h[b].copy() for b in order if ok_h[b] and free[b]]
        return None

    #: bases whose home IK and branch verdicts an evaluator keeps (:meth:`home`)
    HOMES_KEPT = 64

    def _home_solutions(self, p_base_world: np.ndarray) -> tuple:
        """``(q (branches, dof), ok (branches,), order, {})``: the IK of the home pose at this base (kept
        with the IK's other answers, :meth:`_solve_columns`) and its branches in the order :meth:`home`
        tries them (the dict: each branch's collision verdict, filled as asked). A
        function of the base alone (the scene's checkers are fixed), so kept per base: the body
        check's preparation asks for a cell's home once per direction."""
        T = self.home_pose(p_base_world)
        q_h, ok_h = self._solve_columns(T[None, None], self.home_q)  # kept with the IK's other answers
        q_h, ok_h = q_h[0, 0], ok_h[0, 0]
        prefer, weights = self.arm.arm.home_preference
        order = np.argsort((weights * np.abs(q_h - prefer)).sum(axis=1))
        return q_h, ok_h, [int(b) for b in order], {}

    def home_pose(self, p_base_world: np.ndarray) -> np.ndarray:
        """``base_T_ee`` (4, 4) of the home configuration at base ``p_base_world`` (m, world): the hand
        pointing down at the arm's ``home.ee_xyz`` (default the options' ``home_ee_xyz``) in the base
        frame turned toward the cup, rolled by the arm's ``home.ee_roll`` (:meth:`home`)."""
        d = self.p_grasp_world[:2] - p_base_world[:2]
        yaw = float(np.arctan2(d[1], d[0]))
        Rz = _rz(yaw)
        T = np.eye(4)
        R_down = np.column_stack([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        roll = self.arm.arm.spec.home.ee_roll
        if roll:
            R_down = _rz(roll) @ R_down
        T[:3, :3] = Rz @ R_down
        xyz = self.arm.arm.spec.home.ee_xyz
        T[:3, 3] = Rz @ np.asarray(self.options.home_ee_xyz if xyz is None else xyz)
        return T

    def home_configurations(self, p_bases_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(q (n, branches, dof), ok (n, branches))``, rad: every IK branch of the home pose
        (:meth:`home_pose`) at each base of ``p_bases_world`` (n, 3), m, world, before any collision
        test: the answers :meth:`home` tries (the same solve of the same poses: each pose is solved on
        its own), all bases in one batch and not kept (thousands of bases between the cells would crowd
        the IK's kept answers). :meth:`home` is None at a base where each ``ok`` branch collides."""
        P = np.asarray(p_bases_world, dtype=float).reshape(-1, 3)
        if not len(P):
            dof = len(self.home_q)
            return np.zeros((0, 0, dof)), np.zeros((0, 0), dtype=bool)
        T = np.stack([self.home_pose(p) for p in P])
        # as _column_answers solves a column of one pose
        chained = getattr(self.ik, "redundancy", None) is not None or getattr(self.ik, "chains", False)
        sol = self.ik.solve(T, q_ref=self.home_q, **({"chain": 1} if chained else {}))
        return sol.q, sol.ok

    def home_branches(self, p_base_world: np.ndarray) -> list[np.ndarray]:
        """Every collision-free IK branch of the home pose at this base (rad), in the order :meth:`home`
        tries them (the first is its answer; none: it returns None). Where an obstacle meets every one
        the engine has nowhere to start a path from and the base is 0 (:mod:`~ease_of_reach.blocking.body`)."""
        return self.home(p_base_world, every=True)

    # -- the four checks -------------------------------------------------------------------------------
    def approach_configs(self, sol_q: np.ndarray, sol_ok: np.ndarray, k: int, b: int) -> np.ndarray | None:
        """Configurations along the approach of direction k, following branch b (None if it breaks):
        compiled where the kernels are (:func:`~ease_of_reach.arm.kernels.follow_approaches`, the same
        distances and choices), else in NumPy."""
        # NumPy's row norm as ``np.linalg.norm(axis=-1)`` computes it (``sqrt(add.reduce(d * d))``), without
        # its wrapper: the same distances and choices in less time
        Qk, OKk = sol_q[k], sol_ok[k]
        got = follow_approaches(Qk, OKk, [b], self.options.max_approach_joint_step)  # compiled: the same
        if got is not None:
            return None if got is False or not got[1][0] else got[0][0]
        q_prev = Qk[0, b]
        out = [q_prev]
        limit = self.options.max_approach_joint_step
        sqrt, reduce = np.sqrt, np.add.reduce
        for s in range(1, Qk.shape[0]):
            cand = OKk[s].nonzero()[0]  # the step's candidate branches alone, in their order
            if not len(cand):
                return None
            Qs = Qk[s, cand]
            d = Qs - q_prev
            dist = sqrt(reduce(d * d, axis=-1))
            j = int(dist.argmin())
            if dist[j] > limit:
                return None
            q_prev = Qs[j]
            out.append(q_prev)
        return np.array(out)

    def approach_configs_of(self, sol_q: np.ndarray, sol_ok: np.ndarray, k: int, branches) -> list:
        """:meth:`approach_configs` of each branch of ``branches`` (column k), all followed at once: the
        same configurations (the same distances, each row's norm computed as NumPy's ``norm`` computes
        it, and the same choices), or None where a branch's approach breaks. Compiled where the kernels
        are (:func:`~ease_of_reach.arm.kernels.follow_approaches`), else in NumPy (the twin)."""
        b = np.asarray(branches, dtype=np.int64)
        if len(b) == 0:
            return []
        got = follow_approaches(sol_q[k], sol_ok[k], b, self.options.max_approach_joint_step)  # compiled: the same
        if got is not None:
            if got is False:
                return [None] * len(b)
            Q, alive = got
            return [Q[i] if alive[i] else None for i in range(len(b))]
        q_prev = sol_q[k, 0, b]  # (B, dof)
        out = [q_prev]
        alive = np.ones(len(b), dtype=bool)
        limit = self.options.max_approach_joint_step
        rows = np.arange(len(b))
        for s in range(1, sol_q.shape[1]):
            # the distances to the step's candidate branches alone, in their order (the others are never
            # chosen: a redundant arm's searched joint makes most of its hundreds of branches none)
            cand = sol_ok[k, s].nonzero()[0]
            if not len(cand):
                return [None] * len(b)
            Qs = sol_q[k, s, cand]
            d = Qs[None, :, :] - q_prev[:, None, :]  # (B, candidates, dof)
            dist = np.sqrt(np.add.reduce(d * d, axis=-1))
            j = np.argmin(dist, axis=1)
            alive &= ~(dist[rows, j] > limit)
            q_prev = Qs[j]
            out.append(q_prev)
        Q = np.stack(out, axis=1)  # (B, steps, dof)
        return [Q[i] if alive[i] else None for i in range(len(b))]

    def approach_free(self, configs: np.ndarray) -> bool:
        """The straight approach (all but the pre-grasp itself), at its IK steps and every
        ``max_joint_step`` between them, collides with nothing under the approach's rule: the
        fingers may touch the unpadded target, every other link keeps out of the padded one
        (:meth:`~ease_of_reach.arm.collision.CollisionChecker.in_collision` with ``approach``)."""
        return self._all_free(self._approach_points(configs), approach=True)

    def _approach_points(self, configs: np.ndarray) -> np.ndarray:
        """The configurations :meth:`approach_free` checks, in its order: for each step a → b of
        ``configs``, b, then :meth:`_segment_points` (a, b); computed for all steps at once with the
        same arithmetic (the same norms, ``linspace``'s ``i·(1/n)``), so the same points bit for bit."""
        A, B = configs[:-1], configs[1:]
        D = B - A
        step = self.options.max_joint_step
        n = np.array([max(1, math.ceil(math.sqrt(d.dot(d)) / step)) for d in D], dtype=np.int64)
        owner = np.repeat(np.arange(len(D)), n)  # n rows a step: its end and its n - 1 interior points
        first = np.cumsum(n) - n  # where each step's rows start
        j = np.arange(len(owner)) - first[owner]  # 0: the step's end b, then 1..n-1 its interior
        out = np.empty((len(owner), configs.shape[1]))
        end = j == 0
        out[end] = B
        k = owner[~end]
        t = j[~end].astype(float) * (1.0 / n[k])
        out[~end] = A[k] + t[:, None] * D[k]
        return out

    def _segment_points(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """The configurations (n, dof) at which the segment a → b is checked: every ``max_joint_step``,
        ends excluded."""
        d = b - a
        # ``np.linalg.norm`` of a vector is ``sqrt(d.dot(d))`` and ``np.linspace(0, 1, n + 1)[1:-1]`` is
        # ``i·(1/n)``: the same points bit for bit, without the wrappers
        n = max(1, math.ceil(math.sqrt(d.dot(d)) / self.options.max_joint_step))
        t = np.arange(1, n, dtype=float) * (1.0 / n)
        return a + t[:, None] * d

    def _all_free(self, Q: np.ndarray, approach: bool = False) -> bool:
        """No configuration of ``Q`` (the states along a motion, in order) collides: first the swept
        spheres prove runs of consecutive configurations free at once
        (:meth:`~ease_of_reach.arm.spheres.ConfigSpheres.unresolved`; each configuration they prove
        free its own spheres prove free too); those left, one by one, the spheres and then coal on what
        they cannot prove (the verdict is coal's: :class:`~ease_of_reach.arm.spheres.ConfigSpheres`), in
        bisection order (the middle first, as OMPL's validator: a blocked motion is found blocked after
        fewer checks; the verdict does not depend on the order). The swept test is left out under the
        approach's rule: an approach ends at the target, where the padded target the spheres test meets
        the fingers, so most runs are halved down to the smallest (measured: it cost the approaches
        more than it saved)."""
        n = len(Q)
        if n == 0:
            return True
        if n >= self.SWEPT_MIN and not approach and self._swept_useful():
            # runs of them proven free at once by swept spheres: the rest tested one by one as before
            rest = self.config_spheres.unresolved(Q)
            if rest is not None:
                Q = Q[rest]
                self._swept_tally[0] += n
                self._swept_tally[1] += n - len(Q)
                n = len(Q)
                if n == 0:
                    return True
        order = bisection_order(n)
        start, size = 0, 8
        checker = self.checker
        while start < n:  # in chunks of growing size: a blocked motion stops early, spheres included
            chunk = order[start:start + size]
            Qc = Q[chunk]
            flagged = self.config_spheres.maybe_hit_pairs(Qc, approach=approach, proofs=self.pair_proofs)
            if flagged is None:
                for q in Qc[self.config_spheres.maybe_hit(Qc)]:
                    if checker.in_collision(q, approach=approach):
                        return False
            else:
                # coal checks only the pairs neither the spheres nor the hulls (PairProofs, in the same
                # compiled call) prove apart: the same verdict, every other pair is apart; only the
                # configurations with a pair left reach Python
                _, count, ids = flagged
                for k in np.flatnonzero(count).tolist():
                    if _listed_collide(checker, Qc[k], int(count[k]), ids[k], approach):
                        return False
            start, size = start + size, size * 4
        return True

    def _swept_useful(self) -> bool:
        """Whether :meth:`_all_free` still gives chains to the swept test: not once this process has seen
        :attr:`SWEPT_TRIAL` configurations of the arm and proven fewer than :attr:`SWEPT_FLOOR` of them free (an arm
        whose spheres flag every configuration, as the Panda's self pairs link 2–4, 3–5 and 5–7 do: the
        swept runs would be work for nothing). Which configurations are tested one by one never
        changes a verdict."""
        seen, proven = self._swept_tally
        return seen < self.SWEPT_TRIAL or proven >= self.SWEPT_FLOOR * seen

    #: configurations the swept test is tried on before :meth:`_swept_useful` judges it, and the share
    #: of them it must prove free to be kept
    SWEPT_TRIAL, SWEPT_FLOOR = 20000, 0.05

    #: the fewest configurations :meth:`_all_free` gives the swept test
    #: (:meth:`~ease_of_reach.arm.spheres.ConfigSpheres.unresolved`) before testing them one by one
    SWEPT_MIN = 4

    def segment_free(self, a: np.ndarray, b: np.ndarray, approach: bool = False) -> bool:
        """The straight joint-space segment a → b (ends excluded) is collision-free every ``max_joint_step``
        (``approach``: under the approach's target rule).

        The spheres prove most of its configurations free at once (about 86 % of those of an empty
        map's straight lines, measured); coal checks the rest.
        """
        return self._all_free(self._segment_points(a, b), approach)

    def solve_cell(self, p_base_world: np.ndarray, home: np.ndarray | None = None,
                   directions: Iterable[int] | None = None, first_roll: bool = False):
        """IK of the pre-grasp and every approach step down to the contact pose of every column
        (:attr:`columns`: directions 0..15, then the top grasp's rolls; column k is direction k for
        k < 16, column 16 the top grasp's roll 0): (q, ok) arrays. A column whose pre-grasp no branch
        reaches has its approach steps unsolved (not ``ok``; the direction is unreachable there).

        Wide joints take the value nearest ``home`` (default: the arm's home reference).
        ``directions``: solve only their columns; the others are left unsolved (``ok`` False). Each
        pose's IK is independent of the others in the batch, so a subset gives the same answers.
        ``first_roll``: the top grasp's other rolls are left unsolved too (:meth:`solve_column` solves
        one when it is needed: where the first roll is ``ok``, never)."""
        shape = (len(self.columns), len(self.approach_offsets))
        if directions is None:
            cols = list(range(len(self.columns)))
        else:
            ks = set(directions)
            cols = [c for c, (k, _) in enumerate(self.columns) if k in ks]
        if first_roll:
            cols = [c for c in cols if self.columns[c][1] == 0]
        if not cols:  # as before: nothing to stack
            self._solve_columns(self._base_poses(p_base_world, cols), self.home_q if home is None else home)
        # each column's answer copied once into the cell's arrays (not stacked first: a Panda cell's are 7 MB)
        pairs = self._column_answers(self._base_poses(p_base_world, cols), self.home_q if home is None else home)
        nb = pairs[0][1].shape[-1]
        q = np.zeros((*shape, nb, self.arm.model.nq))
        ok = np.zeros((*shape, nb), dtype=bool)
        for c, (qc, okc) in zip(cols, pairs):
            q[c] = qc
            ok[c] = okc
        return q, ok

    def _base_poses(self, p_base_world: np.ndarray, cols: list) -> np.ndarray:
        """``base_T_ee`` (len(cols), steps, 4, 4) of columns ``cols`` along their approach, the arm base at
        ``p_base_world`` (m): :meth:`column_poses`, moved to the base frame."""
        T_base = self.column_poses(p_base_world, cols)[cols]
        T_base[..., :3, 3] -= p_base_world
        return T_base

    def solve_column(self, sol_q: np.ndarray, sol_ok: np.ndarray, c: int, p_base_world: np.ndarray,
                     home: np.ndarray | None = None) -> None:
        """Solve column ``c`` of a :meth:`solve_cell` answer ``(sol_q, sol_ok)`` left unsolved there, in
        place: the same answer as solving it with the others (each pose is solved on its own)."""
        q, ok = self._solve_columns(self._base_poses(p_base_world, [c]), self.home_q if home is None else home)
        sol_q[c], sol_ok[c] = q[0], ok[0]

    def reach_count(self, p_base_world: np.ndarray) -> int:
        """An upper bound on this base's CDGT: how many directions :meth:`reach_directions` gives. The
        tighter the bound, the fewer cells :func:`~ease_of_reach.exact.engine.empty_cdgt_max` evaluates."""
        return len(self.reach_directions(p_base_world))

    def reach_directions(self, p_base_world: np.ndarray) -> list[int]:
        """The directions (sorted) that have a column (the top grasp: a roll) whose target fits the open
        hand and some IK branch of which reaches the pre-grasp collision-free, at base ``p_base_world``
        (m, world; with the home as :meth:`evaluate` takes it; none where the home collides).
        :meth:`evaluate` calls a direction ``ok`` only through such a column and branch (else
        ``unreachable``, ``approach_blocked`` or ``in_collision``), so every other direction is exactly
        not ``ok`` there: a bound of a cell's directions from the pre-grasps' IK (a tenth of the cell's
        poses, from the same poses as :meth:`solve_cell`) and a collision test of each reached pre-grasp,
        at a fifth of the engine's time (the JACO's bottle: 1.5 ms a fine cell against 7.6 ms, one core);
        the fine map computed where it is read screens with it (:class:`~ease_of_reach.estimate.LazyFineMap`)."""
        self.set_base(p_base_world)
        home = self.home(p_base_world)
        if home is None:
            return []
        # the top grasp's rolls are about this base's bearing, as evaluate() reads them (target_fits: a
        # box's width along the closing axis turns with it), not the bearing of the base evaluated last
        self._bearing = self.bearing_to_base(p_base_world)
        # the pre-grasps alone: a searched redundant joint's values are chosen at the pre-grasp, so its
        # branches there are those of the whole chain (the same sets on the Panda's default grid)
        sol = self.ik.solve(self._base_poses(p_base_world, list(range(len(self.columns))))[:, 0], q_ref=home)
        # every candidate pre-grasp (a column whose target fits, each reached branch) through the sphere
        # prefilter at once: coal's verdict, coal called only on the pairs the spheres cannot prove apart
        cand = [(c, b) for c, (k, roll) in enumerate(self.columns) if sol.ok[c].any() and self.target_fits(k, roll)
                for b in np.flatnonzero(sol.ok[c]).tolist()]
        free = self._pre_grasps_free(np.array([sol.q[c, b] for c, b in cand]).reshape(len(cand), sol.q.shape[-1]))
        counted: set[int] = set()
        for j, (c, _) in enumerate(cand):  # a direction counted needs no verdict on its other branches
            k = self.columns[c][0]
            if k not in counted and free(j):
                counted.add(k)
        return sorted(int(k) for k in counted)

    def _pre_grasps_free(self, Q: np.ndarray):
        """``free(j) -> bool``: whether configuration ``Q[j]`` (of ``Q`` (N, dof), rad) is collision-free
        (:meth:`~ease_of_reach.arm.collision.CollisionChecker.in_collision`'s verdict): the spheres' proof
        where they give one (all of ``Q`` in one call), else coal on the pairs they leave, when asked."""
        checker = self.checker
        flagged = self.config_spheres.maybe_hit_pairs(Q, proofs=self.pair_proofs) if len(Q) else None
        if flagged is None:
            return lambda j: not checker.in_collision(Q[j])
        _, count, ids = flagged
        return lambda j: not _listed_collide(checker, Q[j], int(count[j]), ids[j])

    #: bytes of IK answers a process keeps for one loaded arm (:meth:`_solve_columns`), all its evaluators together
    IK_MEMO_BYTES = 96 * 2 ** 20

    def _solve_columns(self, T_base: np.ndarray, q_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """IK of columns of poses ``T_base`` (c, steps, 4, 4), base frame, with reference ``q_ref``
        (rad): (q (c, steps, branches, dof), ok (c, steps, branches)), :meth:`_column_answers` stacked."""
        pairs = self._column_answers(T_base, q_ref)
        return np.stack([a for a, _ in pairs]), np.stack([b for _, b in pairs])

    def _column_answers(self, T_base: np.ndarray, q_ref: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """IK of columns of poses ``T_base`` (c, steps, 4, 4), base frame, with reference ``q_ref``
        (rad): each column's (q (steps, branches, dof), ok (steps, branches)), the kept arrays themselves
        (read them, or copy them to change them).

        A column's answer depends only on its poses and the reference (each pose is solved on its own,
        so a batch's answers are those of its poses alone), not on the scene's obstacles, so it is kept
        with the arm, for the process: every sample of a dataset asks again for the columns of the same
        grid cells with the same home, and the re-planned directions of one map for their cells' (the
        kept answer is the computed one, bit for bit). At most :attr:`IK_MEMO_BYTES` of answers an arm
        (:func:`_ik_memo`), the least recently used evicted first."""
        memo = _ik_memo(self.arm, self.IK_MEMO_BYTES)
        tail = np.ascontiguousarray(q_ref, dtype=float).tobytes() + np.float64(self.ik.tol).tobytes()
        keys = [np.ascontiguousarray(T).tobytes() + tail for T in T_base]
        pairs = [memo.peek("columns", k) for k in keys]
        miss = [i for i, got in enumerate(pairs) if got is None]
        if miss:
            steps = T_base.shape[1]
            # a searched redundant joint: each column's approach at the values its pre-grasp's search chose;
            # the numerical IK: each approach step from the step before it (NumericIK.solve)
            chained = getattr(self.ik, "redundancy", None) is not None or getattr(self.ik, "chains", False)
            if chained or steps == 1:
                chain = {"chain": steps} if chained else {}
                sol = self.ik.solve(T_base[miss].reshape(-1, 4, 4), q_ref=q_ref, **chain)
                nb = sol.ok.shape[-1]
                qm = sol.q.reshape(len(miss), steps, nb, -1)
                okm = sol.ok.reshape(len(miss), steps, nb)
            else:
                # the pre-grasps first: a column no branch reaches there is unreachable whatever its
                # approach (nothing reads its steps; they are left NaN, not ok), so its steps are not
                # solved (in an empty map more than half the columns; each pose is solved on its own)
                pre = self.ik.solve(T_base[miss, 0], q_ref=q_ref)
                nb = pre.ok.shape[-1]
                qm = np.full((len(miss), steps, nb, pre.q.shape[-1]), np.nan)
                okm = np.zeros((len(miss), steps, nb), dtype=bool)
                qm[:, 0], okm[:, 0] = pre.q, pre.ok
                reach = np.flatnonzero(pre.ok.any(axis=-1))
                if len(reach):
                    rest = self.ik.solve(T_base[np.asarray(miss)[reach], 1:].reshape(-1, 4, 4), q_ref=q_ref)
                    qm[reach, 1:] = rest.q.reshape(len(reach), steps - 1, nb, -1)
                    okm[reach, 1:] = rest.ok.reshape(len(reach), steps - 1, nb)
            for j, i in enumerate(miss):
                pairs[i] = (qm[j], okm[j])
                memo.put("columns", keys[i], pairs[i])
        return pairs

    def evaluate(self, ix: int, iy: int, p_base_world: np.ndarray, seed: int,
                 directions: Iterable[int] | None = None, home: np.ndarray | None = None) -> list[GraspRecord]:
        """Evaluate ``directions`` (default all 17) from scratch at this base."""
        self.set_base(p_base_world)
        ks = list(range(N_DIRECTIONS)) if directions is None else list(directions)
        home = self.home(p_base_world) if home is None else home
        self._bearing = self.bearing_to_base(p_base_world)
        # the top grasp's other rolls are solved only if the first is not ok (in the fine map's cells, most
        # often it is: three rolls' IK saved)
        sol_q, sol_ok = self.solve_cell(p_base_world, home, ks, first_roll=True)
        records = []
        for k in ks:
            records.append(self._evaluate_direction(ix, iy, k, sol_q, sol_ok, home, seed, p_base_world))
        return records

    def _evaluate_direction(self, ix, iy, k, sol_q, sol_ok, home, seed, p_base_world=None) -> GraspRecord:
        """Direction k: its columns (the top grasp's rolls in turn; ok at the first roll that is),
        else the furthest status any roll reached. A base whose home collides (``home`` None) makes
        every direction reachable by IK ``in_collision``. ``p_base_world`` (m): the base, where the rolls
        after the first are left unsolved in ``sol_q``, ``sol_ok`` (:meth:`solve_cell`'s ``first_roll``):
        each is solved before it is tried."""
        status = UNREACHABLE
        for c, (kk, r) in enumerate(self.columns):
            if kk != k:
                continue
            if r > 0 and p_base_world is not None:
                self.solve_column(sol_q, sol_ok, c, p_base_world, home)
            rec = self._evaluate_column(ix, iy, k, c, r, sol_q, sol_ok, home, seed)
            if rec.status == OK:
                return rec
            status = rec.status if status == UNREACHABLE else max(status, rec.status)
        return GraspRecord(ix, iy, k, status)

    def target_fits(self, k: int, roll: int = 0, bearing: float | None = None) -> bool:
        """Whether the target fits between the open fingers in direction ``k`` (the top grasp: at roll
        index ``roll`` from the base's ``bearing``, rad): its width along the closing axis is at most the
        hand's opening (:func:`ease_of_reach.arm.opening.fits`: touching both fingers at once is allowed)."""
        if k < N_DIRECTIONS - 1:
            a = (k % 8) * np.pi / 4
        else:
            a = (self._bearing if bearing is None else bearing) + self.rolls[roll]
        return fits(target_width(self.scene.target, np.array([-np.sin(a), np.cos(a)])), self.opening)

    def _evaluate_column(self, ix, iy, k, c, roll, sol_q, sol_ok, home, seed) -> GraspRecord:
        branches = np.nonzero(sol_ok[c, 0])[0]
        if len(branches) == 0:
            return GraspRecord(ix, iy, k, UNREACHABLE)
        if home is None:
            return GraspRecord(ix, iy, k, IN_COLLISION)  # nowhere to start a path from
        if not self.target_fits(k, roll):
            return GraspRecord(ix, iy, k, APPROACH_BLOCKED)  # the open fingers would land on the target
        branches = _nearest_home(sol_q[c, 0], branches, home)
        status = IN_COLLISION
        attempts = 0
        for b in branches:
            q_pre = sol_q[c, 0, b]
            if self.checker.in_collision(q_pre):
                continue
            status = max(status, APPROACH_BLOCKED)
            configs = self.approach_configs(sol_q, sol_ok, c, b)
            if configs is None or not self.approach_free(configs):
                continue
            status = NO_PATH
            if attempts >= self.options.max_plan_attempts:
                continue
            if self.options.straight_line_first and self.segment_free(home, q_pre):
                return GraspRecord(ix, iy, k, OK, q_pre.copy(), np.array([home, q_pre]), configs, configs[-1].copy())
            path = self._planner_for(home).plan(home, q_pre, seed=task_seed(seed, ix, iy, k, attempts, roll))
            attempts += 1
            if path is not None:
                return GraspRecord(ix, iy, k, OK, q_pre.copy(), path, configs, configs[-1].copy())
        return GraspRecord(ix, iy, k, status)

    def free_approaches(self, p_base_world: np.ndarray, k: int, all_branches: bool = False) -> list[np.ndarray]:
        """Direction ``k``'s grasps at this base that pass the engine's first three checks (IK, a
        collision-free pre-grasp, a free straight approach; not the path): for each of its columns (the
        top grasp: each roll), the approach configurations (pre-grasp first, contact last, rad) of the
        branch :meth:`_evaluate_column` would plan for first; columns with none are left out. Empty where
        the home collides. ``all_branches``: every such branch of every column, in the order
        :meth:`_evaluate_column` tries them (column by column). The grasps a re-evaluation could fall
        back on where the cached one is blocked (:mod:`~ease_of_reach.blocking.body`)."""
        return self.free_approaches_of(p_base_world, [k], all_branches)[0]

    def free_approaches_of(self, p_base_world: np.ndarray, directions, all_branches: bool = False,
                           known: list | None = None, within: float | None = None) -> list[list]:
        """:meth:`free_approaches` of each direction of ``directions`` at this base, in that order, from one
        IK solve of their columns (each pose is solved on its own: the same grasps). ``known`` (with
        ``all_branches``): for each direction, approaches (steps, dof) to leave out, not checked again (a
        branch whose configurations are one of them within 1e-9 rad: the empty map's grasps). ``within``
        (rad, with ``all_branches``): leave out, before its approach is checked, a branch within that of
        a known approach or of one kept before it (the largest |Δq| over the joints and the steps, the
        same length): of near copies only the first the engine tries that passes is kept, as if every
        branch were checked and the near copies dropped afterwards."""
        ks = [int(k) for k in directions]
        self.set_base(p_base_world)
        home = self.home(p_base_world)
        if home is None or not ks:
            return [[] for _ in ks]
        self._bearing = self.bearing_to_base(p_base_world)
        sol_q, sol_ok = self.solve_cell(p_base_world, home, ks)
        known = known or [()] * len(ks)
        return [self._free_of(k, sol_q, sol_ok, home, all_branches, kn, within) for k, kn in zip(ks, known)]

    @staticmethod
    def _is_known(configs: np.ndarray, known) -> bool:
        """Whether ``configs`` is one of ``known`` within 1e-9 rad (``np.allclose`` with ``rtol=0``)."""
        return any(c.shape == configs.shape and bool((np.abs(c - configs) <= 1e-9).all()) for c in known)

    @staticmethod
    def _is_near(configs: np.ndarray, kept, within: float) -> bool:
        """Whether ``configs`` is within ``within`` rad of one of ``kept`` (of the same length: the largest
        |Δq| over the joints and the steps)."""
        return any(len(c) == len(configs) and np.abs(c - configs).max() <= within for c in kept)

    def _free_of(self, k: int, sol_q, sol_ok, home, all_branches: bool, known=(),
                 within: float | None = None) -> list[np.ndarray]:
        out = []
        # the known approaches and the kept ones stacked by shape: each branch compared with all of them in
        # one pass (the same verdicts as _is_known and _is_near, which compare them one by one)
        known_near = _Stacks(known)
        kept_near = _Stacks(())
        for c, (kk, roll) in enumerate(self.columns):
            if kk != k or not self.target_fits(k, roll):
                continue
            branches = _nearest_home(sol_q[c, 0], np.nonzero(sol_ok[c, 0])[0], home)
            if all_branches:  # every branch's approach is needed: followed together (each on its own)
                approaches = self.approach_configs_of(sol_q, sol_ok, c, branches)
            for i, b in enumerate(branches):
                if all_branches:
                    # a branch is kept when its approach holds, is neither known nor a near copy, and its
                    # pre-grasp and approach are free: the cheap tests first (the same branches kept, as
                    # ``out`` grows by the kept ones alone; the Panda's near copies skip the coal call)
                    configs = approaches[i]
                    if configs is None:
                        continue
                    if len(known) and known_near.within(configs, 1e-9, same_shape=True):
                        continue  # left out, and its approach checked already
                    if within is not None and (known_near.within(configs, within)
                                               or kept_near.within(configs, within)):
                        continue  # a near copy: dropped whatever its approach, so not checked
                    if self.checker.in_collision(sol_q[c, 0, b]):
                        continue
                elif self.checker.in_collision(sol_q[c, 0, b]):
                    continue
                else:
                    configs = self.approach_configs(sol_q, sol_ok, c, b)
                if configs is not None and self.approach_free(configs):
                    out.append(configs)
                    kept_near.add(configs)
                    if not all_branches:
                        break
        return out

    def planning_bounds(self, home: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joint bounds (rad) of the planning space: the URDF limits, with the wide joints (range > 2π)
        narrowed to ``continuous_window`` around ``home`` (IK returns their values nearest home)."""
        lo, hi = self.arm.lower.copy(), self.arm.upper.copy()
        w = self.options.continuous_window
        if w > 0:
            wide = (hi - lo) > w
            lo[wide] = np.maximum(lo[wide], home[wide] - w / 2)
            hi[wide] = np.minimum(hi[wide], home[wide] + w / 2)
        return lo, hi

    def _planner_for(self, home: np.ndarray) -> Planner:
        if self._planner_home is None or not np.array_equal(self._planner_home, home):
            self.planner.close()
            lo, hi = self.planning_bounds(home)
            self.planner = Planner(self.checker.is_valid, lo, hi, self.options.planner(), self._all_free)
            self._planner_home = home.copy()
        return self.planner

    def recheck(self, ix: int, iy: int, p_base_world: np.ndarray, cached: list[GraspRecord], seed: int) -> list[GraspRecord]:
        """Evaluate a cell given its empty-scene records (Eq. 1): failures stay, surviving paths are reused.

        A cached ``ok`` survives when its pre-grasp, its whole approach up to ``grasp_q`` and its path
        (both at ``max_joint_step`` resolution) stay clear of the obstacles; the rest is evaluated from
        scratch. If the cached home collides with an obstacle and no other home branch is free, every
        cached ``ok`` becomes ``in_collision`` (as :meth:`evaluate` says of a base without a home).
        The cached home (every path's first configuration) is the home here too unless an obstacle
        touches it: the branches :meth:`home` tried before it collided in the empty scene already.
        """
        self.set_base(p_base_world)
        p = np.asarray(p_base_world, dtype=float)
        oks = [r for r in cached if r.status == OK]
        home_here, verdict = None, {}
        if oks:
            cached_home = oks[0].path[0]
            home_test = self.obstacles_probe.checker  # coal against every obstacle: one configuration
            home_test.set_base(p)
            if not home_test.in_collision(cached_home):
                home_here = cached_home
                same = [i for i, r in enumerate(cached) if r.status == OK and np.array_equal(r.path[0], cached_home)]
                verdict = dict(zip(same, self._recheck_motions([cached[i] for i in same], p).tolist()))
            else:
                home_here = self.home(p_base_world)  # an obstacle meets the cached home
        out: list[GraspRecord | None] = [None] * len(cached)
        redo = []
        for i, rec in enumerate(cached):
            if rec.status != OK:
                out[i] = GraspRecord(ix, iy, rec.direction, rec.status)
            elif home_here is None:
                out[i] = GraspRecord(ix, iy, rec.direction, IN_COLLISION)  # every home branch collides
            elif verdict.get(i, True):
                redo.append(i)  # another home here, or an obstacle meets the motions: evaluate afresh
            else:
                out[i] = GraspRecord(ix, iy, rec.direction, OK, rec.q, rec.path, rec.approach, rec.grasp_q)
        if redo:
            redo.sort()
            fresh = self.evaluate(ix, iy, p_base_world, seed, [cached[i].direction for i in redo], home=home_here)
            for i, rec in zip(redo, fresh):
                out[i] = rec
        return out  # type: ignore[return-value]

    def _recheck_motions(self, records: list[GraspRecord], p: np.ndarray) -> np.ndarray:
        """(len(records),) bool: whether an obstacle meets each record's motions (its approach and path,
        every ``max_joint_step``), the arm base at ``p`` (world, m):
        :meth:`~ease_of_reach.arm.recheck.Recheck.blocked` with one probe an obstacle."""
        motions = Motions.of_records(records, self.recheck_options, p[:2], p[2])
        self._swept_boxes(records, motions)
        motions.box = np.array([r._swept_box for r in records]).reshape(len(records), 2, 3) + p  # base frame -> world
        return self.rechecker.blocked(self.obstacle_probes, motions, self.recheck_options,
                                      swept=self.obstacles_probe.spheres)

    def _swept_boxes(self, records: list[GraspRecord], motions: Motions) -> None:
        """Keep on each record the swept box of its approach and path (base frame, m:
        :meth:`~ease_of_reach.arm.recheck.Recheck.swept_boxes` of ``motions``, the records' motions),
        computed in one batch where one has none yet. The box depends only on the (cached) motion, so
        it is kept per record object (a dataset re-checks the same records against many obstacles)."""
        if all(getattr(r, "_swept_box", None) is not None for r in records):
            return
        at_base = dataclasses.replace(motions, base=np.zeros_like(motions.base), z=0.0)
        for r, box in zip(records, self.rechecker.swept_boxes(at_base)):
            object.__setattr__(r, "_swept_box", box)

    def evaluate_task(self, task: CellTask) -> list[GraspRecord]:
        """The records of one task: from scratch, or re-checked from its cached empty-scene records."""
        p = self.base_world(task.x, task.y)
        if task.cached is None:
            return self.evaluate(task.ix, task.iy, p, task.seed)
        return self.recheck(task.ix, task.iy, p, task.cached, task.seed)

    def close(self) -> None:
        """Release OMPL objects."""
        self.planner.close()


#: Each loaded arm's IK answers (:meth:`CellEvaluator._solve_columns`) by the arm's id, for the process:
#: dropped with the arm (before its id can be another's).
_IK_MEMOS: dict[int, Memo] = {}


def _ik_memo(arm, max_bytes: int) -> Memo:
    """The :class:`~ease_of_reach.memo.Memo` of ``arm``'s (a loaded arm's) IK answers, kind ``"columns"``:
    at most ``max_bytes`` of arrays (the key's bytes are not counted)."""
    got = _IK_MEMOS.get(id(arm))
    if got is None:
        got = _IK_MEMOS[id(arm)] = Memo({"columns": 10 ** 9}, max_bytes={"columns": max_bytes},
                                        name=f"exact engine IK ({arm.arm.name})")
        weakref.finalize(arm, _IK_MEMOS.pop, id(arm), None)
    got.max_bytes["columns"] = int(max_bytes)  # the caller's bound, read at the next entry kept
    return got


def forget_ik(arm) -> None:
    """Drop ``arm``'s kept IK answers (:func:`_ik_memo`): the next evaluator solves again."""
    got = _IK_MEMOS.get(id(arm))
    if got is not None:
        got.clear()


def reach_bound(ik, standoff: float) -> float:
    """An upper bound (m) on the distance from the IK's ``reach_centre`` to a reachable grasp point."""
    return float(ik.reach_radius + standoff + 1e-3)


def under_table_records(ix: int, iy: int) -> list[GraspRecord]:
    """The records of a base inside the footprint of a table slab (:meth:`~ease_of_reach.scene.Scene.base_under_table`):
    every direction ``in_collision``: the wheelchair, and so the arm base, stays outside the table."""
    return [GraspRecord(ix, iy, k, IN_COLLISION) for k in range(N_DIRECTIONS)]


def cell_tasks(scene, options: ExactOptions, x, y, seed: int, cached: dict | None) -> list[CellTask]:
    """One task per cell that might reach the cup (others are unreachable without IK); with the empty
    scene's records ``cached`` ({(ix, iy): records}), none for the cells where nothing was ``ok`` (Eq. 1)."""
    ik = get_arm(scene.arm.name).ik()
    bound = reach_bound(ik, options.standoff)
    p_grasp = grasp_point(scene)
    tasks = []
    X, Y = np.meshgrid(x, y)
    under = scene.base_under_table(np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    for iy, yy in enumerate(y):
        for ix, xx in enumerate(x):
            if under[iy, ix]:
                continue  # the base would stand under a table slab: in_collision (under_table_records)
            centre = np.array([xx, yy, scene.base_height]) + ik.reach_centre
            if np.linalg.norm(p_grasp - centre) > bound:
                continue
            rows = None
            if cached is not None:
                rows = cached[(ix, iy)]
                if all(r.status != OK for r in rows):
                    continue  # Eq. 1: nothing to re-check
            tasks.append(CellTask(ix, iy, float(xx), float(yy), int(seed), rows))
    return tasks

