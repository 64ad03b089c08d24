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
from .rotation import rotations

_TWO_PI = 2.0 * np.pi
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
            lock = ", ".join(f"{names[j]}={v:g}" for j, v in fixed) or "none"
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
