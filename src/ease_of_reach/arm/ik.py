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
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Sequence

import eaik.pybindings.EAIK as eaik
import numpy as np
import pinocchio as pin

from ..errors import ErsError

_TWO_PI = 2.0 * np.pi
#: Branches of AnalyticIK (2 shoulder x 2 elbow x 2 wrist).
N_BRANCHES = 8
#: Branches per EAIK robot: at most 8 solutions a pose for a decomposable 6R arm.
_PER_ROBOT = 8
#: Row order of EAIK's 8 solutions per kinematic family, when it returns all 8: branch b is EAIK's
#: row ORDER[b]. For the JACO's family this is the order of the package's former closed-form solver
#: (elbow, shoulder, wrist signs), measured on every generic reachable pose (docs/research/EAIK.md),
#: so that branch indices, and the ties they break, are unchanged.
_ROW_ORDER = {"6R-SPHERICAL_SECOND_TWO_PARALLEL": (5, 4, 1, 0, 7, 6, 3, 2)}
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


class IkError(ErsError):
    """The arm cannot be solved analytically: wrong joint count or type, or no known decomposition."""


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotations(w: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotations about the unit axis ``w`` by angles ``theta`` (shape (n,)) -> (n, 3, 3)."""
    K = _skew(w)
    K2 = K @ K
    s = np.sin(theta)[:, None, None]
    c = np.cos(theta)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * K2


def _axis_chain(points: np.ndarray, axes: np.ndarray, ee0: np.ndarray, iters: int = 200) -> np.ndarray:
    """One point c_j on each joint axis j (at q = 0, (dof, 3) m) making |c_1 c_2| + ... + |c_dof ee0| short.

    Joint j turns every later axis and the end effector about axis j, so each of these distances is the
    same at every q, and by the triangle inequality their sum bounds |EE origin - c_1|. Any points give a
    bound; the sum is convex in their positions along the axes and is reduced by iteratively
    reweighted least squares from the joint origins.
    """
    n = len(points)
    # Segment k = c_{k+1} - c_k (k < n - 1) and ee0 - c_{n-1}: b + A t, t_j the shift of c_j along axis j.
    b = np.vstack([np.diff(points, axis=0), ee0 - points[-1]])
    A = np.zeros((n, 3, n))
    for k in range(n):
        A[k, :, k] = -axes[k]
        if k + 1 < n:
            A[k, :, k + 1] = axes[k + 1]
    t = np.zeros(n)
    for _ in range(iters):
        w = 1.0 / np.sqrt(np.maximum(np.linalg.norm(b + A @ t, axis=1), 1e-9))[:, None]
        t = np.linalg.lstsq((w[:, :, None] * A).reshape(3 * n, n), -(w * b).ravel(), rcond=None)[0]
    return points + t[:, None] * axes


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (n, 3) arrays (``np.cross`` costs ~50 µs of overhead a call)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _sub1(w: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Paden–Kahan 1: angle about axis ``w`` (through the origin) turning vectors ``u`` onto ``v`` (n, 3)."""
    up = u - (u @ w)[:, None] * w
    vp = v - (v @ w)[:, None] * w
    return np.arctan2(_cross(up, vp) @ w, (up * vp).sum(axis=1))


def _sub2(w1: np.ndarray, w2: np.ndarray, u: np.ndarray, v: np.ndarray, sign: float):
    """Paden–Kahan 2: (t1, t2, ok) with rot(w1, t1) rot(w2, t2) u = v, axes through the origin.

    ``sign`` (±1) picks one of the two solutions; ``ok`` is False where there is none.
    """
    a = float(w1 @ w2)
    den = a * a - 1.0
    w2u = u @ w2
    w1v = v @ w1
    alpha = (a * w2u - w1v) / den
    beta = (a * w1v - w2u) / den
    c12 = _cross(w1, w2)
    g2 = ((u * u).sum(axis=1) - alpha**2 - beta**2 - 2.0 * alpha * beta * a) / float(c12 @ c12)
    ok = g2 > -1e-9
    gamma = sign * np.sqrt(np.clip(g2, 0.0, None))
    z = alpha[:, None] * w1 + beta[:, None] * w2 + gamma[:, None] * c12
    t2 = _sub1(w2, u, z)
    t1 = -_sub1(w1, v, z)  # rot(w1, t1) z = v  <=>  rot(w1, -t1) v = z
    return t1, t2, ok


@dataclass(frozen=True)
class IkSolutions:
    """All IK branches for n poses: ``q`` (n, n_branches, dof) radians and ``ok`` (n, n_branches)
    within limits and verified; ``q`` of a branch that is not ``ok`` means nothing (may be NaN)."""

    q: np.ndarray
    ok: np.ndarray


class ArmIK:
    """Analytical IK (EAIK) of an arm's pinocchio model, every solution verified by forward kinematics."""

    def __init__(self, model: pin.Model, ee_frame_id: int, locked: Sequence[tuple[int, Sequence[float]]] = (),
                 tol: float = 1e-6):
        """``model``: the arm's actuated joints only (revolute, nq = nv); ``locked``: (joint index from 0,
        values in rad) of the joints a 7-DOF arm keeps fixed, each combination of values its own set of
        8 branches; ``tol``: metres and radians, the largest FK residual a returned solution may have."""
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
        if self.dof - len(locked) != 6:
            raise IkError(f"{where}: {self.dof} joints with {len(locked)} locked leave "
                          f"{self.dof - len(locked)} to solve; the analytical IK needs exactly 6 (lock joints of a "
                          "7-DOF arm)")
        data = model.createData()
        q0 = np.zeros(model.nq)
        pin.computeJointJacobians(model, data, q0)
        pin.framesForwardKinematics(model, data, q0)
        H = data.J[3:, [model.idx_vs[i] for i in range(1, model.njoints)]]
        #: (dof, 3) unit joint axes and (dof, 3) joint origins at q = 0, base frame.
        self.axes = (H / np.linalg.norm(H, axis=0)).T.copy()
        self.points = np.array([data.oMi[i].translation for i in range(1, model.njoints)])
        #: base_T_ee at q = 0.
        self.base_T_ee0 = data.oMf[ee_frame_id].homogeneous.copy()
        ee0 = self.base_T_ee0[:3, 3]
        P = np.column_stack([self.points[0], *np.diff(self.points, axis=0), ee0 - self.points[-1]])
        combos = list(itertools.product(*[[(j, v) for v in values] for j, values in locked]))
        self._robots = []
        for fixed in combos:
            robot = eaik.Robot(self.axes.T.copy(), P, self.base_T_ee0[:3, :3].copy(), list(fixed), True)
            if not robot.has_known_decomposition():
                lock = ", ".join(f"{names[j]}={v:g}" for j, v in fixed) or "none"
                raise IkError(f"{where}: EAIK knows no analytical decomposition of joints {', '.join(names)} "
                              f"(locked: {lock}; kinematic family {robot.get_kinematic_family()})")
            self._robots.append(robot)
        self._fixed = combos
        self._row_branch = [self._branch_of_row(r.get_kinematic_family()) for r in self._robots]
        self.n_branches = _PER_ROBOT * len(combos)
        c = _axis_chain(self.points, self.axes, ee0)
        #: A point of axis 1 (base frame, m): no joint moves it.
        self.reach_centre = c[0]
        #: An upper bound (m) on |EE origin - reach_centre| over all q (see :func:`_axis_chain`).
        self.reach_radius = float(np.linalg.norm(np.diff(np.vstack([c, ee0]), axis=0), axis=1).sum())

    @staticmethod
    def _branch_of_row(family: str) -> np.ndarray:
        """Branch index of each of EAIK's 8 rows when it returns 8 (:data:`_ROW_ORDER`, else its order)."""
        order = _ROW_ORDER.get(family, tuple(range(_PER_ROBOT)))
        return np.argsort(order)

    # -- forward kinematics (vectorised product of exponentials), for verification ------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """``base_T_ee`` for configurations ``q`` (n, dof) -> (n, 4, 4)."""
        q = np.atleast_2d(q)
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
    def solve(self, base_T_ee: np.ndarray, q_ref: np.ndarray | None = None) -> IkSolutions:
        """All branches for poses ``base_T_ee`` ((4, 4) or (n, 4, 4)).

        Joints whose range is at least 2π are shifted by multiples of 2π to the value nearest ``q_ref``
        ((dof,) rad; default: the middle of the limits); the others are wrapped into their limits or
        marked not ``ok``.
        """
        T = np.ascontiguousarray(base_T_ee, dtype=float)
        if T.ndim == 2:
            T = T[None]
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

    def _into_limits(self, q: np.ndarray, q_ref: np.ndarray | None):
        lo, hi = self.lower, self.upper
        ref = 0.5 * (lo + hi) if q_ref is None else np.asarray(q_ref, dtype=float)
        wide = (hi - lo) >= _TWO_PI - 1e-9
        # Nearest 2π-shift to the reference for wide joints, the shift into [lo, lo + 2π) otherwise.
        q_wide = q + _TWO_PI * np.round((ref - q) / _TWO_PI)
        q_wide = np.where(q_wide < lo, q_wide + _TWO_PI, q_wide)
        q_wide = np.where(q_wide > hi, q_wide - _TWO_PI, q_wide)
        q_narrow = lo + np.mod(q - lo, _TWO_PI)
        out = np.where(wide, q_wide, q_narrow)
        in_limits = np.all((out >= lo - 1e-12) & (out <= hi + 1e-12), axis=-1)
        return out, in_limits


class AnalyticIK:
    """Closed-form IK of the JACO2 (spherical wrist), built from a pinocchio model at q = 0 (replaced by ArmIK)."""

    def __init__(self, model: pin.Model, ee_frame_id: int, tol: float = 1e-6):
        """``tol``: metres and radians, the largest FK residual a returned solution may have."""
        self.model = model
        self.ee_frame_id = ee_frame_id
        self.tol = tol
        data = model.createData()
        q0 = pin.neutral(model)
        pin.framesForwardKinematics(model, data, q0)
        self.axes = np.array([data.oMi[i].rotation[:, 2] for i in range(1, 7)])
        self.points = np.array([data.oMi[i].translation for i in range(1, 7)])
        self.base_T_ee0 = data.oMf[ee_frame_id].homogeneous.copy()
        self.lower = np.array(model.lowerPositionLimit)
        self.upper = np.array(model.upperPositionLimit)
        w1, w2 = self.axes[0], self.axes[1]
        # Shoulder point: closest point between axes 1 and 2 (they intersect for the JACO2).
        self.p_shoulder = self._closest_point(self.points[0], w1, self.points[1], w2)
        # Wrist centre: joint 5's origin, on axes 4, 5 and 6.
        self.p_wrist0 = self.points[4].copy()
        self._check_geometry()
        R0, p0 = self.base_T_ee0[:3, :3], self.base_T_ee0[:3, 3]
        self.wrist_in_ee = R0.T @ (self.p_wrist0 - p0)
        # A unit vector off axis 6, for subproblem 1 on q6.
        x = np.cross(self.axes[5], self.axes[4])
        if np.linalg.norm(x) < 1e-6:
            x = np.cross(self.axes[5], self.axes[3])
        self._x6 = x / np.linalg.norm(x)

    @staticmethod
    def _closest_point(p1, w1, p2, w2):
        """Midpoint of the common perpendicular of two lines."""
        n = np.cross(w1, w2)
        d = p2 - p1
        t1 = np.cross(d, w2) @ n / (n @ n)
        t2 = np.cross(d, w1) @ n / (n @ n)
        return 0.5 * ((p1 + t1 * w1) + (p2 + t2 * w2))

    def _line_dist(self, p, w, x):
        d = x - p
        return float(np.linalg.norm(d - (d @ w) * w))

    def _check_geometry(self):
        """The decomposition needs axes 1∩2 and a spherical wrist: fail loudly on another arm."""
        s = self.p_shoulder
        assert self._line_dist(self.points[0], self.axes[0], s) < 1e-6
        assert self._line_dist(self.points[1], self.axes[1], s) < 1e-6
        for j in (3, 4, 5):
            assert self._line_dist(self.points[j], self.axes[j], self.p_wrist0) < 1e-6, j

    # -- forward kinematics (vectorised product of exponentials), for verification ------------------
    def fk(self, q: np.ndarray) -> np.ndarray:
        """``base_T_ee`` for configurations ``q`` (n, 6) -> (n, 4, 4)."""
        q = np.atleast_2d(q)
        n = q.shape[0]
        T = np.broadcast_to(np.eye(4), (n, 4, 4)).copy()
        for j in range(6):
            R = rotations(self.axes[j], q[:, j])
            r = self.points[j]
            G = np.zeros((n, 4, 4))
            G[:, :3, :3] = R
            G[:, :3, 3] = r - R @ r
            G[:, 3, 3] = 1.0
            T = T @ G
        return T @ self.base_T_ee0

    # -- inverse kinematics -------------------------------------------------------------------------
    def solve(self, base_T_ee: np.ndarray, q_ref: np.ndarray | None = None) -> IkSolutions:
        """All 8 branches for poses ``base_T_ee`` ((4, 4) or (n, 4, 4)).

        Joints whose range exceeds 2π (1, 4, 6: ±2π) are shifted by multiples of 2π to the value
        nearest ``q_ref`` (default: the middle of the limits); the others are wrapped into their limits
        or marked not ``ok``.
        """
        T = np.asarray(base_T_ee, dtype=float)
        if T.ndim == 2:
            T = T[None]
        n = T.shape[0]
        R, p = T[:, :3, :3], T[:, :3, 3]
        w = self.axes
        p_w = np.einsum("nij,j->ni", R, self.wrist_in_ee) + p
        s = self.p_shoulder
        R0 = self.base_T_ee0[:3, :3]
        q_all = np.zeros((n, N_BRANCHES, 6))
        ok_all = np.zeros((n, N_BRANCHES), dtype=bool)

        # q3 (subproblem 3): |rot(w3, q3)(p_w0 - r3) + r3 - s| = |p_w - s|.
        w3, r3 = w[2], self.points[2]
        u = self.p_wrist0 - r3
        v = s - r3
        up, vp = u - (u @ w3) * w3, v - (v @ w3) * w3
        delta2 = ((p_w - s) ** 2).sum(axis=1) - float((u - v) @ w3) ** 2
        nu, nv = np.linalg.norm(up), np.linalg.norm(vp)
        theta0 = np.arctan2(_cross(up, vp) @ w3, up @ vp)
        cos_arg = (nu**2 + nv**2 - delta2) / (2.0 * nu * nv)
        ok3 = np.abs(cos_arg) <= 1.0 + 1e-12
        phi = np.arccos(np.clip(cos_arg, -1.0, 1.0))
        b = 0
        for s3 in (1.0, -1.0):
            q3 = theta0 - s3 * phi
            R3 = rotations(w3, q3)
            p3 = np.einsum("nij,j->ni", R3, u) + r3  # wrist centre after joint 3 only
            for s12 in (1.0, -1.0):
                q1, q2, ok12 = _sub2(w[0], w[1], p3 - s, p_w - s, s12)
                R123 = rotations(w[0], q1) @ rotations(w[1], q2) @ R3
                # Wrist: rot4 rot5 rot6 = R123^T R R0^T.
                RG = np.einsum("nji,njk,lk->nil", R123, R, R0)
                w6 = w[5]
                for s45 in (1.0, -1.0):
                    q4, q5, ok45 = _sub2(w[3], w[4], np.broadcast_to(w6, (n, 3)), RG @ w6, s45)
                    R45 = rotations(w[3], q4) @ rotations(w[4], q5)
                    x = self._x6
                    lhs = np.broadcast_to(x, (n, 3))
                    rhs = np.einsum("nji,njk,k->ni", R45, RG, x)
                    q6 = _sub1(w6, lhs, rhs)
                    q_all[:, b] = np.stack([q1, q2, q3, q4, q5, q6], axis=1)
                    ok_all[:, b] = ok3 & ok12 & ok45
                    b += 1
        q_all, in_limits = self._into_limits(q_all, q_ref)
        ok_all &= in_limits
        # Verify every candidate by forward kinematics.
        T_fk = self.fk(q_all.reshape(-1, 6)).reshape(n, N_BRANCHES, 4, 4)
        err_p = np.linalg.norm(T_fk[..., :3, 3] - p[:, None], axis=-1)
        err_R = np.linalg.norm(T_fk[..., :3, :3] - R[:, None], axis=(-2, -1))
        ok_all &= (err_p < self.tol) & (err_R < self.tol * 10)
        return IkSolutions(q=q_all, ok=ok_all)

    def _into_limits(self, q: np.ndarray, q_ref: np.ndarray | None):
        lo, hi = self.lower, self.upper
        ref = 0.5 * (lo + hi) if q_ref is None else np.asarray(q_ref, dtype=float)
        wide = (hi - lo) >= _TWO_PI - 1e-9
        # Nearest 2π-shift to the reference for wide joints, the shift into [lo, lo + 2π) otherwise.
        q_wide = q + _TWO_PI * np.round((ref - q) / _TWO_PI)
        q_wide = np.where(q_wide < lo, q_wide + _TWO_PI, q_wide)
        q_wide = np.where(q_wide > hi, q_wide - _TWO_PI, q_wide)
        q_narrow = lo + np.mod(q - lo, _TWO_PI)
        out = np.where(wide, q_wide, q_narrow)
        in_limits = np.all((out >= lo - 1e-12) & (out <= hi + 1e-12), axis=-1)
        return out, in_limits
