"""Closed-form inverse kinematics of the JACO2 6-DOF, vectorised over many target poses.

The wrist is spherical (axes 4, 5, 6 meet at the wrist centre) and axes 1 and 2 intersect, so the
classic Paden–Kahan decomposition of the product-of-exponentials map applies:

* the wrist centre ``p_w`` depends on q1..q3 only, and its distance to the shoulder point (axes 1∩2)
  on q3 only: subproblem 3 gives up to 2 values of q3;
* rotating the wrist centre onto ``p_w`` about two intersecting axes is subproblem 2: up to 2 (q1, q2);
* the wrist orientation: subproblem 2 again for (q4, q5), subproblem 1 for q6.

That is up to 2 x 2 x 2 = 8 branches. The screw axes are read from pinocchio's model at q = 0 (no hand
-copied DH table), and every solution is verified by forward kinematics before it is returned.
Lengths are metres, angles radians; poses are ``base_T_ee`` (end-effector in the arm base frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Number of IK branches (2 shoulder x 2 elbow x 2 wrist).
N_BRANCHES = 8
_TWO_PI = 2.0 * np.pi


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotations(w: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rotations about the unit axis ``w`` by angles ``theta`` (shape (n,)) -> (n, 3, 3)."""
    K = _skew(w)
    K2 = K @ K
    s = np.sin(theta)[:, None, None]
    c = np.cos(theta)[:, None, None]
    return np.eye(3) + s * K + (1.0 - c) * K2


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
    """All IK branches for n poses: ``q`` (n, 8, 6) radians and ``ok`` (n, 8) within limits and verified."""

    q: np.ndarray
    ok: np.ndarray


class AnalyticIK:
    """Closed-form IK of the JACO2 (spherical wrist), built from a pinocchio model at q = 0."""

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
