"""Analytical inverse kinematics of a 6-DOF revolute arm (or a 7-DOF one with a locked joint) from EAIK.

EAIK (PyPI ``eaik``, BSD-3) solves the product-of-exponentials map in closed form by subproblem
decomposition for every arm whose geometry allows it (intersecting or parallel axes, a spherical
wrist, ...). Its robot is built here from pinocchio's screw axes at q = 0 (no URDF loader): H, the
joint axes, and P, the offsets between the joint origins and on to the end-effector frame, all in the
arm base frame, plus the end-effector rotation at q = 0. EAIK returns up to 8 solutions a pose with
angles in [-π, π] and ignores joint limits: :class:`ArmIK` shifts them into the limits, keeps only
those its own forward kinematics verifies (EAIK's least-squares flag is not used: at the reach
boundary a flagged solution can be exact, elsewhere it is off by centimetres) and pads them to a fixed
number of branches. Lengths are metres, angles radians; poses are ``base_T_ee`` (end-effector in the
arm base frame).

A 7-DOF arm has one joint more than the closed form solves. Either it is locked at a few values (each
its own 8 branches; a grasp whose only free values of that joint lie between them is missed) or it is
searched (:class:`Redundancy`): the six others are solved at a sweep of the redundant joint over its
whole range, ``step`` apart, and between two adjacent sweep values where the solution set changes
(a solution appears or vanishes, or enters or leaves a joint's limits) the interval is bisected down to
``refine``, and every bisection value with a solution within the limits there is kept as well. A
window of the redundant joint where some branch is within its limits is then found when it is wider
than ``step`` or lies between sweep values whose solution sets differ (the narrow windows at a joint
limit or at the edge of the reach). The values of its ``include`` are in the sweep too (the
Panda's: the four it once locked), so the search finds every branch a lock at them found; docs/MODEL.md
measures what the search still misses against a dense sweep. The search is deterministic: the values
depend only on the pose.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import eaik.pybindings.EAIK as eaik
import numpy as np
import pinocchio as pin

from ..errors import ErsError
from .kernels import chain_consts, chain_ends, ik_rows, ik_rows_consts
from .rotation import rotations

_TWO_PI = 2.0 * np.pi
#: rad: a solution this close beyond a joint limit is taken, clamped onto the limit (the UR5's wrist 3 at
#: EAIK's ±π, 3.6e-9 rad beyond the URDF's ±3.14159265); the clamp moves the hand by at most about 1e-6 m,
#: and every solution is verified by forward kinematics after it.
LIMIT_TOLERANCE = 1e-6
#: Branches per EAIK robot: at most 8 solutions a pose for a decomposable 6R arm.
_PER_ROBOT = 8
#: Row order of EAIK's 8 solutions per kinematic family, when it returns all 8: branch b is EAIK's
#: row ORDER[b]. For the JACO's family this is the order of a closed-form JACO solver (elbow,
#: shoulder, wrist signs), measured on every generic reachable pose (docs/research/EAIK.md): the branch
#: indices, and the ties they break, of the shipped empty maps and models.
_ROW_ORDER = {"6R-SPHERICAL_SECOND_TWO_PARALLEL": (5, 4, 1, 0, 7, 6, 3, 2)}
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


class IkError(ErsError):
    """The arm cannot be solved analytically: wrong joint count or type, or no known decomposition."""


def _axis_chain(points: np.ndarray, axes: np.ndarray, ee0: np.ndarray | None, iters: int = 200) -> np.ndarray:
    """One point c_j on each joint axis j (at q = 0, (dof, 3) m) making |c_1 c_2| + ... + |c_dof ee0| short
    (``ee0`` None: the sum ends at c_dof, a point of the last axis).

    Joint j turns every later axis and the end effector about axis j, so each of these distances is the
    same at every q, and by the triangle inequality their sum bounds |EE origin - c_1| (or |c_dof - c_1|:
    c_dof moves with the end effector, and the last joint does not move it). Any points give a bound;
    the sum is convex in their positions along the axes and is reduced by iteratively reweighted least
    squares from the joint origins.
    """
    n = len(points)
    # Segment k = c_{k+1} - c_k (k < n - 1) and ee0 - c_{n-1}: b + A t, t_j the shift of c_j along axis j.
    m = n if ee0 is not None else n - 1
    b = np.diff(points, axis=0) if ee0 is None else np.vstack([np.diff(points, axis=0), ee0 - points[-1]])
    A = np.zeros((m, 3, n))
    for k in range(m):
        A[k, :, k] = -axes[k]
        if k + 1 < n:
            A[k, :, k + 1] = axes[k + 1]
    t = np.zeros(n)
    for _ in range(iters):
        w = 1.0 / np.sqrt(np.maximum(np.linalg.norm(b + A @ t, axis=1), 1e-9))[:, None]
        t = np.linalg.lstsq((w[:, :, None] * A).reshape(3 * m, n), -(w * b).ravel(), rcond=None)[0]
    return points + t[:, None] * axes


@dataclass(frozen=True)
class IkSolutions:
    """All IK branches for n poses: ``q`` (n, n_branches, dof) radians and ``ok`` (n, n_branches)
    within limits and verified; ``q`` of a branch that is not ``ok`` means nothing (may be NaN)."""

    q: np.ndarray
    ok: np.ndarray


@dataclass(frozen=True)
class Redundancy:
    """The search over a 7-DOF arm's redundant joint (module docstring): ``joint`` (index from 0) swept over
    its limits at most ``step`` rad apart (both limits included) and at every value of ``include`` (rad,
    within the limits: e.g. the values an older arm file locked, so that the search finds every IK branch
    they found), and intervals where the solution set changes bisected down to ``refine`` rad; at
    most ``max_refined`` bisection values kept a pose chain (default: as many as the sweep has values)."""

    joint: int
    step: float
    refine: float
    max_refined: int | None = None
    include: tuple[float, ...] = ()


def sweep_values(lo: float, hi: float, n: int, include: Sequence[float] = ()) -> np.ndarray:
    """The sweep of a searched redundant joint (rad, increasing): ``n + 1`` values evenly from ``lo`` to
    ``hi`` and the values of ``include`` (within the limits), each exactly; an even value within 1e-9 rad
    of an included one is replaced by it (no two values closer than that)."""
    even = np.linspace(lo, hi, n + 1)
    inc = np.unique(np.asarray(include, dtype=float))
    if len(inc):
        even = even[np.abs(even[:, None] - inc[None]).min(axis=1) > 1e-9]
    return np.sort(np.concatenate([even, inc]))


def zero_pose_screws(model: pin.Model, ee_frame_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(axes, points, base_T_ee0)`` of a chain of revolute joints at q = 0, base frame: (dof, 3) unit
    joint axes, (dof, 3) points on them (the joints' origins, m), and the end-effector frame's pose
    (4, 4): the screws both IKs (:class:`ArmIK`, :class:`~ease_of_reach.arm.numeric_ik.NumericIK`) build on."""
    data = model.createData()
    q0 = np.zeros(model.nq)
    pin.computeJointJacobians(model, data, q0)
    pin.framesForwardKinematics(model, data, q0)
    H = data.J[3:, [model.idx_vs[i] for i in range(1, model.njoints)]]
    axes = (H / np.linalg.norm(H, axis=0)).T.copy()
    points = np.array([data.oMi[i].translation for i in range(1, model.njoints)])
    return axes, points, data.oMf[ee_frame_id].homogeneous.copy()


class ArmIK:
    """Analytical IK (EAIK) of an arm's pinocchio model, every solution verified by forward kinematics."""

    def __init__(self, model: pin.Model, ee_frame_id: int, locked: Sequence[tuple[int, Sequence[float]]] = (),
                 tol: float = 1e-6, redundancy: Redundancy | None = None):
        """``model``: the arm's actuated joints only (revolute, nq = nv); ``locked``: (joint index from 0,
        values in rad) of the joints a 7-DOF arm keeps fixed, each combination of values its own set of
        8 branches; ``tol``: metres and radians, the largest FK residual a returned solution may have;
        ``redundancy``: the joint searched instead of locked (:class:`Redundancy`)."""
        self.model = model
        self.ee_frame_id = ee_frame_id
        self.tol = tol
        self.dof = model.nv
        names = [model.names[i] for i in range(1, model.njoints)]
        where = f"IK of {model.name!r}"
        for i in range(1, model.njoints):
            if model.joints[i].shortname() not in _REVOLUTE:
                raise IkError(f"{where}: joint {model.names[i]!r} is {model.joints[i].shortname()}, only revolute "
                              "joints can be solved (load continuous joints as revolute)")
        self.lower = np.array(model.lowerPositionLimit)
        self.upper = np.array(model.upperPositionLimit)
        locked = [(int(j), [float(v) for v in values]) for j, values in locked]
        for j, values in locked:
            if not 0 <= j < self.dof or not values:
                raise IkError(f"{where}: locked joint index {j} is not one of its {self.dof} joints or has no value")
            bad = [v for v in values if not self.lower[j] <= v <= self.upper[j]]
            if bad:
                raise IkError(f"{where}: locked value {bad[0]} rad of joint {names[j]!r} is outside its limits "
                              f"[{self.lower[j]:.4f}, {self.upper[j]:.4f}]")
        if len({j for j, _ in locked}) != len(locked):
            raise IkError(f"{where}: a joint is locked twice (give all its values in one entry)")
        self.redundancy = redundancy
        searched = []
        if redundancy is not None:
            r = redundancy
            if not 0 <= r.joint < self.dof:
                raise IkError(f"{where}: redundant joint index {r.joint} is not one of its {self.dof} joints")
            if r.joint in {j for j, _ in locked}:
                raise IkError(f"{where}: joint {names[r.joint]!r} is both locked and searched")
            if not (r.step > 0 and 0 < r.refine <= r.step):
                raise IkError(f"{where}: the redundant joint's step ({r.step}) and refine ({r.refine}) must be "
                              "positive, refine at most step")
            bad = [v for v in r.include if not self.lower[r.joint] <= v <= self.upper[r.joint]]
            if bad:
                raise IkError(f"{where}: included value {bad[0]} rad of the redundant joint {names[r.joint]!r} is "
                              f"outside its limits [{self.lower[r.joint]:.4f}, {self.upper[r.joint]:.4f}]")
            searched = [r.joint]
        if self.dof - len(locked) - len(searched) != 6:
            also = f" and {len(searched)} searched" if searched else ""
            raise IkError(f"{where}: {self.dof} joints with {len(locked)} locked{also} leave "
                          f"{self.dof - len(locked) - len(searched)} to solve; the analytical IK needs exactly 6 "
                          "(lock joints of a 7-DOF arm, or search one: redundancy)")
        #: (dof, 3) unit joint axes and (dof, 3) joint origins at q = 0, base frame; base_T_ee at q = 0.
        self.axes, self.points, self.base_T_ee0 = zero_pose_screws(model, ee_frame_id)
        self._chain = chain_consts(self.axes, self.points, self.base_T_ee0)  # :meth:`fk`'s, compiled
        # :meth:`_verified`'s limits, compiled (the joints wrapped nearest a reference: :meth:`_into_limits`)
        self._limits = ik_rows_consts(self.lower, self.upper, (self.upper - self.lower) >= _TWO_PI - 1e-9)
        ee0 = self.base_T_ee0[:3, 3]
        P = np.column_stack([self.points[0], *np.diff(self.points, axis=0), ee0 - self.points[-1]])
        combos = list(itertools.product(*[[(j, v) for v in values] for j, values in locked]))
        self._P = P
        self._robots = []
        for fixed in combos:
            lock = ", ".join(f"{names[j]}={v:g}" for j, v in fixed) or "none"
            if redundancy is not None:  # the searched joint at 0 (its value enters the pose: _poses_at)
                fixed = tuple(sorted([*fixed, (redundancy.joint, 0.0)]))
                lock += f", {names[redundancy.joint]} searched"
            try:
                robot = eaik.Robot(self.axes.T.copy(), P, self.base_T_ee0[:3, :3].copy(), list(fixed), True)
            except RuntimeError as e:
                raise IkError(f"{where}: EAIK rejects joints {', '.join(names)} (locked: {lock}): "
                              f"{' '.join(str(e).split())}") from None
            if not robot.has_known_decomposition():
                raise IkError(f"{where}: EAIK knows no analytical decomposition of joints {', '.join(names)} "
                              f"(locked: {lock}; kinematic family {robot.get_kinematic_family()})")
            self._robots.append(robot)
        self._fixed = combos
        self._row_branch = [self._branch_of_row(r.get_kinematic_family()) for r in self._robots]
        if redundancy is not None:
            j = redundancy.joint
            lo_j, hi_j = float(self.lower[j]), float(self.upper[j])
            n = max(1, int(np.ceil((hi_j - lo_j) / redundancy.step - 1e-9)))
            #: The sweep of the redundant joint (rad), increasing: both limits and n - 1 values evenly
            #: between, and the values of ``include`` (one within 1e-9 rad of a sweep value replaces it).
            self.sweep = sweep_values(lo_j, hi_j, n, redundancy.include)
            self.max_refined = len(self.sweep) if redundancy.max_refined is None else int(redundancy.max_refined)
            self._slots = len(self.sweep) + self.max_refined
            self._value_robots: dict[tuple[int, float], object] = {}
        else:
            self.sweep = None
            self._slots = 1
        self.n_branches = _PER_ROBOT * len(combos) * self._slots
        c = _axis_chain(self.points, self.axes, ee0)
        #: A point of axis 1 (base frame, m): no joint moves it.
        self.reach_centre = c[0]
        #: An upper bound (m) on |EE origin - reach_centre| over all q (see :func:`_axis_chain`).
        self.reach_radius = float(np.linalg.norm(np.diff(np.vstack([c, ee0]), axis=0), axis=1).sum())
        if redundancy is not None:
            # A point of the last axis, in the end effector's frame (no joint moves it there), its bound
            # from a point of axis 1 and that point (m): a pose that puts it farther has no solution at
            # any q, so the searched joint need not be swept there (:meth:`_reachable`).
            c_last = _axis_chain(self.points, self.axes, None)
            self._last_point_ee = np.linalg.solve(self.base_T_ee0, np.r_[c_last[-1], 1.0])
            self._last_centre = c_last[0]
            self._last_reach = float(np.linalg.norm(np.diff(c_last, axis=0), axis=1).sum()) + 1e-6

    @staticmethod
    def _branch_of_row(family: str) -> np.ndarray:
        """Branch index of each of EAIK's 8 rows when it returns 8 (:data:`_ROW_ORDER`, else its order)."""
        order = _ROW_ORDER.get(family, tuple(range(_PER_ROBOT)))
        return np.argsort(order)

    # -- forward kinematics (vectorised product of exponentials), for verification ------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """``base_T_ee`` for configurations ``q`` (n, dof) rad -> (n, 4, 4), m: compiled where the kernels
        are (:func:`~ease_of_reach.arm.kernels.chain_ends`, a fifth of the IK's time in NumPy), else the
        same product in NumPy (equal to rounding)."""
        q = np.atleast_2d(q)
        out = chain_ends(self._chain, q)
        if out is not None:
            return out
        n = q.shape[0]
        T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        for j in range(self.dof):
            R = rotations(self.axes[j], q[:, j])
            r = self.points[j]
            G = np.zeros((n, 4, 4))
            G[:, :3, :3] = R
            G[:, :3, 3] = r - R @ r
            G[:, 3, 3] = 1.0
            T = T @ G
        return T @ self.base_T_ee0

    # -- inverse kinematics -------------------------------------------------------------------------
    def solve(self, base_T_ee: np.ndarray, q_ref: np.ndarray | None = None, chain: int = 1) -> IkSolutions:
        """All branches for poses ``base_T_ee`` ((4, 4) or (n, 4, 4)).

        Joints whose range is at least 2π are shifted by multiples of 2π to the value nearest ``q_ref``
        ((dof,) rad; default: the middle of the limits); the others are wrapped into their limits or
        marked not ``ok``. ``chain``: with a searched redundant joint, the poses come in runs of
        ``chain`` (an approach, its pre-grasp first) and each run is solved at the values its first pose's
        search chose, so that a branch follows the run at one value of that joint; without one it is
        ignored.
        """
        T = np.ascontiguousarray(base_T_ee, dtype=float)
        if T.ndim == 2:
            T = T[None]
        if self.redundancy is not None:
            return self._solve_searched(T, q_ref, chain)
        n = T.shape[0]
        q_all = np.full((n, self.n_branches, self.dof), np.nan)
        for c, (robot, fixed, row_branch) in enumerate(zip(self._robots, self._fixed, self._row_branch)):
            rows = [s.Q for s in robot.calculate_IK_batched(T, 1)]
            counts = np.fromiter(map(len, rows), dtype=int, count=n)
            if counts.max(initial=0) > _PER_ROBOT:
                raise RuntimeError(f"EAIK returned {counts.max()} solutions for one pose (at most {_PER_ROBOT} expected)")
            if not counts.any():
                continue
            pose = np.repeat(np.arange(n), counts)
            row = np.arange(len(pose)) - np.repeat(np.cumsum(counts) - counts, counts)
            branch = np.where(counts[pose] == _PER_ROBOT, row_branch[row], row)
            q_all[pose, _PER_ROBOT * c + branch] = np.concatenate(rows)
        finite = np.isfinite(q_all).all(axis=-1)
        q_all, ok = self._into_limits(q_all, q_ref)
        for c, fixed in enumerate(self._fixed):
            for j, v in fixed:  # exactly the locked value, whatever the wrap did to its last bit
                q_all[:, _PER_ROBOT * c:_PER_ROBOT * (c + 1), j] = v
        ok &= finite
        # Verify every candidate by forward kinematics.
        T_fk = self.fk(np.where(finite[..., None], q_all, 0.0).reshape(-1, self.dof)).reshape(n, self.n_branches, 4, 4)
        err_p = np.linalg.norm(T_fk[..., :3, 3] - T[:, None, :3, 3], axis=-1)
        err_R = np.linalg.norm(T_fk[..., :3, :3] - T[:, None, :3, :3], axis=(-2, -1))
        ok &= (err_p < self.tol) & (err_R < self.tol * 10)
        return IkSolutions(q=q_all, ok=ok)

    # -- the searched redundant joint --------------------------------------------------------------
    def _twist(self, j: int, v: np.ndarray) -> np.ndarray:
        """exp(ξ_j v) (m, 4, 4) of joint j at values ``v`` (m,) rad, base frame at q = 0."""
        R = rotations(self.axes[j], np.asarray(v, dtype=float))
        r = self.points[j]
        G = np.zeros((len(R), 4, 4))
        G[:, :3, :3] = R
        G[:, :3, 3] = r - R @ r
        G[:, 3, 3] = 1.0
        return G

    def _raw_at(self, c: int, T: np.ndarray, v: np.ndarray) -> np.ndarray:
        """EAIK's solutions (m, 8, dof) of poses ``T`` (m, 4, 4) with the redundant joint at ``v`` (m,) rad
        and the locked joints at combination ``c`` (NaN where fewer than 8; not verified, not wrapped).
        The last or first joint enters the pose (one EAIK robot with it at 0); another joint needs one
        robot a value."""
        j, m = self.redundancy.joint, len(T)
        out = np.full((m, _PER_ROBOT, self.dof), np.nan)
        if m == 0:
            return out
        if j in (self.dof - 1, 0):
            G_inv = self._twist(j, -v)
            if j == self.dof - 1:  # T = G_1..G_6 G_7(v) M  =>  G_1..G_6 M = T M^-1 G_7(-v) M
                M = self.base_T_ee0
                Tq = T @ np.linalg.inv(M) @ G_inv @ M
            else:  # T = G_1(v) G_2..G_7 M  =>  G_2..G_7 M = G_1(-v) T
                Tq = G_inv @ T
            self._fill(out, self._robots[c], self._row_branch[c], np.ascontiguousarray(Tq), np.arange(m))
        else:
            for val in np.unique(v):
                idx = np.flatnonzero(v == val)
                key = (c, float(val))
                robot = self._value_robots.get(key)
                if robot is None:
                    fixed = sorted([*self._fixed[c], (j, float(val))])
                    robot = eaik.Robot(self.axes.T.copy(), self._P, self.base_T_ee0[:3, :3].copy(), fixed, True)
                    if len(self._value_robots) > 4096:
                        self._value_robots.clear()
                    self._value_robots[key] = robot
                self._fill(out, robot, self._row_branch[c], np.ascontiguousarray(T[idx]), idx)
        out[:, :, j] = v[:, None]
        return out

    @staticmethod
    def _fill(out: np.ndarray, robot, row_branch: np.ndarray, T: np.ndarray, idx: np.ndarray) -> None:
        rows = [s.Q for s in robot.calculate_IK_batched(T, 1)]
        counts = np.fromiter(map(len, rows), dtype=int, count=len(rows))
        if counts.max(initial=0) > _PER_ROBOT:
            raise RuntimeError(f"EAIK returned {counts.max()} solutions for one pose (at most {_PER_ROBOT} expected)")
        if not counts.any():
            return
        pose = np.repeat(np.arange(len(rows)), counts)
        row = np.arange(len(pose)) - np.repeat(np.cumsum(counts) - counts, counts)
        branch = np.where(counts[pose] == _PER_ROBOT, row_branch[row], row)
        out[idx[pose], branch] = np.concatenate(rows)

    def _verified(self, c: int, T: np.ndarray, v: np.ndarray, q_ref) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, ok, mask) (m, 8, ...) of poses ``T`` (m, 4, 4) at redundant values ``v`` (m,): q wrapped as
        :meth:`solve` does, ok within the limits and verified by forward kinematics, mask the solution's
        state as a number (-1: none, or within the limits but not verified; else a bit per joint limit
        it is beyond, 0 within all). Only the solutions within the limits are verified (the others are
        never ``ok``; their state only tells where the solution set changes). Compiled where the kernels
        are (:func:`~ease_of_reach.arm.kernels.ik_rows`: the same arithmetic, the same bits), else in NumPy."""
        q = self._raw_at(c, T, v)
        ref = 0.5 * (self.lower + self.upper) if q_ref is None else q_ref
        got = ik_rows(self._limits, self._chain, q, _PER_ROBOT, ref, _TWO_PI, LIMIT_TOLERANCE,
                      self.redundancy.joint, v, self._fixed[c], T, self.tol, self.tol * 10)
        if got is not None:
            mask, ok = got
            return q, ok.reshape(q.shape[:2]), mask.reshape(q.shape[:2])
        return self._verified_numpy(c, T, v, q_ref, q)

    def _verified_numpy(self, c: int, T: np.ndarray, v: np.ndarray, q_ref, q: np.ndarray):
        """:meth:`_verified` in NumPy (the twin of :func:`~ease_of_reach.arm.kernels.ik_rows`), from EAIK's
        rows ``q`` (m, 8, dof) (:meth:`_raw_at`)."""
        finite = np.isfinite(q).all(axis=-1)
        q, _ = self._into_limits(q, q_ref)
        q[:, :, self.redundancy.joint] = v[:, None]  # exactly the searched value
        for jj, val in self._fixed[c]:
            q[:, :, jj] = val
        below = q < self.lower - 1e-12
        above = q > self.upper + 1e-12
        bits = (1 << np.arange(2 * self.dof)).reshape(2, self.dof)
        mask = np.where(finite, (below * bits[0]).sum(axis=-1) + (above * bits[1]).sum(axis=-1), -1)
        ok = mask == 0
        if ok.any():
            T_fk = self.fk(q[ok])
            Tm = np.broadcast_to(T[:, None], (*ok.shape, 4, 4))[ok]
            err_p = np.linalg.norm(T_fk[:, :3, 3] - Tm[:, :3, 3], axis=-1)
            err_R = np.linalg.norm(T_fk[:, :3, :3] - Tm[:, :3, :3], axis=(-2, -1))
            ok[ok] = (err_p < self.tol) & (err_R < self.tol * 10)
        mask = np.where((mask == 0) & ~ok, -1, mask)
        return q, ok, mask

    @staticmethod
    def _signature(mask: np.ndarray) -> np.ndarray:
        """The solution set at a value as a sorted row of states (m, 8): two values whose rows differ have
        different solution sets (a solution appeared, vanished, or crossed a limit)."""
        return np.sort(mask, axis=-1)

    def _search(self, c: int, T: np.ndarray, q_ref, mask: np.ndarray, ok: np.ndarray,
                solved: dict | None = None) -> list[list[float]]:
        """The bisection values kept for each pose of ``T`` (k, 4, 4) at locked combination ``c``
        (:class:`Redundancy`), given the states ``mask`` and ``ok`` (k, sweep, 8) of its sweep
        (:meth:`_verified`): for every pair of adjacent sweep values whose solution sets differ, the
        midpoint, then the halves whose ends differ, breadth first, down to ``refine``; a value is kept
        when it has more solutions within the limits than the poorer end of its interval. At most
        ``max_refined`` a pose, the coarser levels first, each level in increasing value. ``solved``: filled
        with each kept value's :meth:`_verified` (q, ok) (8, ...), by (pose, value): the answer of solving
        it again (each pose is solved on its own)."""
        k, s = len(T), self.sweep
        sig = self._signature(mask)
        n_ok = ok.sum(axis=-1)
        differ = (sig[:, 1:] != sig[:, :-1]).any(axis=-1)
        pi, li = np.nonzero(differ)
        # pending intervals: pose, a, b, signature and ok count at a and b
        a, b = s[li], s[li + 1]
        sa, sb = sig[pi, li], sig[pi, li + 1]
        na, nb = n_ok[pi, li], n_ok[pi, li + 1]
        kept: list[list[float]] = [[] for _ in range(k)]
        while True:
            wide = (b - a) > self.redundancy.refine * (1 + 1e-9)  # the sweep's intervals may differ (include)
            pi, a, b, sa, sb, na, nb = pi[wide], a[wide], b[wide], sa[wide], sb[wide], na[wide], nb[wide]
            if not len(pi):
                break
            m = 0.5 * (a + b)
            qm, okm, maskm = self._verified(c, T[pi], m, q_ref)
            sm = self._signature(maskm)
            nm = okm.sum(axis=-1)
            for i in np.flatnonzero(nm > np.minimum(na, nb)):
                if len(kept[pi[i]]) < self.max_refined:
                    kept[pi[i]].append(float(m[i]))
                    if solved is not None:
                        solved[(int(pi[i]), float(m[i]))] = (qm[i], okm[i])
            left = (sa != sm).any(axis=-1)
            right = (sm != sb).any(axis=-1)
            pi = np.concatenate([pi[left], pi[right]])
            a, b = np.concatenate([a[left], m[right]]), np.concatenate([m[left], b[right]])
            sa, sb = np.concatenate([sa[left], sm[right]]), np.concatenate([sm[left], sb[right]])
            na, nb = np.concatenate([na[left], nm[right]]), np.concatenate([nm[left], nb[right]])
            order = np.lexsort((a, pi))
            pi, a, b, sa, sb, na, nb = pi[order], a[order], b[order], sa[order], sb[order], na[order], nb[order]
        for lst in kept:
            lst.sort()
        return kept

    def _reachable(self, T: np.ndarray) -> np.ndarray:
        """(n,) bool: whether poses ``T`` (n, 4, 4) may have a solution: False only where the last axis's
        point (:attr:`_last_point_ee`) is beyond its bound from axis 1, where no q reaches the pose (an IK
        with a searched joint only)."""
        p = T[:, :3, :] @ self._last_point_ee
        return np.linalg.norm(p - self._last_centre, axis=1) <= self._last_reach

    def _solve_searched(self, T: np.ndarray, q_ref, chain: int) -> IkSolutions:
        """:meth:`solve` with the redundant joint searched: branch (combination c, slot s, row r) is
        ``(c * slots + s) * 8 + r``; slots 0.. are the sweep values, the next ones a chain's kept bisection
        values (its first pose's :meth:`_search`; unused slots are not ``ok``). A chain's other poses are
        solved at its kept values and at the sweep values where its first pose has a solution (a branch
        starts at the first pose: the approach's pre-grasp)."""
        n = len(T)
        chain = max(1, int(chain))
        if n % chain:
            raise ValueError(f"{n} poses are not runs of {chain}")
        firsts = T[::chain]
        # a run whose first pose no q reaches is not swept (about a third of the pre-grasps of a map's
        # cells: its answer, no branch, is the same)
        near = np.flatnonzero(self._reachable(firsts))
        k, firsts = len(near), firsts[near]
        ns, slots = len(self.sweep), self._slots
        q_all = np.full((n, len(self._robots), slots, _PER_ROBOT, self.dof), np.nan)
        ok_all = np.zeros((n, len(self._robots), slots, _PER_ROBOT), dtype=bool)
        for c in range(len(self._robots) if k else 0):
            q0, ok0, mask0 = self._verified(c, np.repeat(firsts, ns, axis=0), np.tile(self.sweep, k), q_ref)
            ok0 = ok0.reshape(k, ns, _PER_ROBOT)
            q_all[near * chain, c, :ns] = q0.reshape(k, ns, _PER_ROBOT, self.dof)
            ok_all[near * chain, c, :ns] = ok0
            solved: dict = {}  # the kept values' answers at the first poses, from the search itself
            kept = self._search(c, firsts, q_ref, mask0.reshape(k, ns, _PER_ROBOT), ok0, solved)
            kc = np.array([i for i, vals in enumerate(kept) for _ in vals], dtype=int)
            ks = np.array([ns + r for vals in kept for r in range(len(vals))], dtype=int)
            kv = np.array([x for vals in kept for x in vals], dtype=float)
            if len(kc):
                pairs = [solved[(i, x)] for i, vals in enumerate(kept) for x in vals]
                q, ok = np.stack([a for a, _ in pairs]), np.stack([b for _, b in pairs])
                q_all[near[kc] * chain, c, ks], ok_all[near[kc] * chain, c, ks] = q, ok
            if chain == 1:
                continue
            ci, si = np.nonzero(ok0.any(axis=-1))
            kc, ci = near[kc], near[ci]
            cc, ss = np.concatenate([ci, kc]), np.concatenate([si, ks])
            vv = np.concatenate([self.sweep[si], kv])
            if not len(cc):
                continue
            pose = (cc[:, None] * chain + np.arange(1, chain)[None]).ravel()
            slot, val = np.repeat(ss, chain - 1), np.repeat(vv, chain - 1)
            q, ok, _ = self._verified(c, T[pose], val, q_ref)
            q_all[pose, c, slot], ok_all[pose, c, slot] = q, ok
        return IkSolutions(q=q_all.reshape(n, self.n_branches, self.dof), ok=ok_all.reshape(n, self.n_branches))

    def _into_limits(self, q: np.ndarray, q_ref: np.ndarray | None):
        """(q shifted by multiples of 2π into the limits, in_limits): wide joints (range ≥ 2π) at the shift
        nearest ``q_ref``, the others into [lo, lo + 2π) (or the shift below, if that one is within
        :data:`LIMIT_TOLERANCE` of ``lo``); a value within :data:`LIMIT_TOLERANCE` beyond a limit is
        clamped onto it (EAIK's ±π where a URDF writes ±3.14159265, a few nanoradians short). rad."""
        lo, hi = self.lower, self.upper
        ref = 0.5 * (lo + hi) if q_ref is None else np.asarray(q_ref, dtype=float)
        wide = (hi - lo) >= _TWO_PI - 1e-9
        # Nearest 2π-shift to the reference for wide joints, the shift into [lo, lo + 2π) otherwise.
        q_wide = q + _TWO_PI * np.round((ref - q) / _TWO_PI)
        q_wide = np.where(q_wide < lo, q_wide + _TWO_PI, q_wide)
        q_wide = np.where(q_wide > hi, q_wide - _TWO_PI, q_wide)
        q_narrow = lo + np.mod(q - lo, _TWO_PI)
        q_narrow = np.where((q_narrow > hi + LIMIT_TOLERANCE) & (q_narrow - _TWO_PI >= lo - LIMIT_TOLERANCE),
                            q_narrow - _TWO_PI, q_narrow)
        out = np.where(wide, q_wide, q_narrow)
        near = (out >= lo - LIMIT_TOLERANCE) & (out <= hi + LIMIT_TOLERANCE)
        out = np.where(near, np.clip(out, lo, hi), out)
        in_limits = np.all(near, axis=-1)
        return out, in_limits
