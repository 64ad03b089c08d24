"""Numerical inverse kinematics for arms without an analytical decomposition (the xArm7, any 7-DOF arm
solved on all its joints, a 6R arm EAIK cannot split), behind the same seam as
:class:`~ease_of_reach.arm.ik.ArmIK`.

Damped least squares (Levenberg–Marquardt on the pose error, joint limits enforced by projection
after each step) from several starts, TRAC-IK style: the IK reference ``q_ref`` first, then
``restarts`` configurations drawn once, uniformly within the limits, from the arm file's seed, in
blocks (a pose stops once its branches are full). Every pose is solved from the same starts, on its
own (a pose's answer does not depend on the others in its batch), so a map is the same on every run
and however its cells are split among processes. The exact engine asks for a grasp's approach as a
run of poses (``chain``): its first pose is solved so, each later one from the branches of the pose
before it (a few iterations each, against a few hundred from every start), so that a branch is
followed along the approach; a run's answer depends on its poses alone. The
converged configurations are verified by forward kinematics with the analytical IK's tolerance, the
joints whose range is at least 2π shifted to the value nearest ``q_ref`` (as :class:`ArmIK` does),
and deduplicated: two solutions closer than :data:`SAME_BRANCH` rad (Euclidean, joint space) are one
branch. The distinct ones, in the order of the start that found each first, fill a fixed number of
branches, padded with NaN (not ``ok``). A pose whose solutions all lie outside every start's basin is
missed: docs/ARMS.md measures the share of the JACO's and the UR5's analytical branches recovered and
of their exact maps' CDGT.

Forward kinematics and the geometric Jacobian are a product of exponentials of pinocchio's screw axes
at q = 0, vectorised over every (pose, start) pair; checked against pinocchio when the solver is built.
Lengths are metres, angles radians; poses are ``base_T_ee`` (the grasp frame in the arm base frame).
"""

from __future__ import annotations

import numpy as np

from .ik import IkError, IkSolutions, _axis_chain, zero_pose_screws

_TWO_PI = 2.0 * np.pi
_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")
#: rad: two solutions of one pose closer than this (joint-space Euclidean distance) are one branch.
SAME_BRANCH = 1e-3
#: Damped-least-squares iterations from each start (most converge in 10-20; the rest are abandoned).
MAX_ITERATIONS = 60
#: Iterations of a step of a run (``chain``) from the step before: almost all converge in 3-5; one that has
#: not in this many is near a joint limit or a singularity, where the engine would see a branch switch.
FOLLOW_ITERATIONS = 12
#: m and rad: the pose error at which a start has converged (then verified at the IK's ``tol``).
CONVERGED = 1e-10
#: After this many iterations a start whose pose error still exceeds :data:`ABANDON_ERROR` (m and rad)
#: is abandoned: measured on the UR5, almost every start that converges at all is within it by then.
ABANDON_AFTER = 20
ABANDON_ERROR = 1e-3
#: rad: the largest change of any joint in one step (a longer step is scaled down).
MAX_STEP = 0.5
#: the damping λ² of a step is this times the squared pose error (at most 1): none near the solution
DAMPING = 1e-3
#: Starts descended together; a pose stops after the block that fills its branches. With few poses
#: pending a block is larger, up to about :data:`BLOCK_ROWS` (pose, start) pairs (the same branches).
START_BLOCK = 16
BLOCK_ROWS = 1024


def _rv(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R @ v for rotations (n, 3, 3) and one vector (3,), element by element."""
    return R[:, :, 0] * v[0] + R[:, :, 1] * v[1] + R[:, :, 2] * v[2]


def _rm(R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """R @ M for matrices (n, 3, 3) and one matrix (3, 3), element by element."""
    return R[:, :, 0, None] * M[0] + R[:, :, 1, None] * M[1] + R[:, :, 2, None] * M[2]


def _mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A @ B for matrices (n, 3, 3) each, element by element."""
    return A[:, :, 0, None] * B[:, None, 0] + A[:, :, 1, None] * B[:, None, 1] + A[:, :, 2, None] * B[:, None, 2]


class NumericIK:
    """Multi-start damped-least-squares IK of an arm's pinocchio model; the interface of
    :class:`~ease_of_reach.arm.ik.ArmIK` (``solve``, ``fk``, ``n_branches``, ``reach_centre``,
    ``reach_radius``, ``tol``, ``lower``, ``upper``, ``dof``)."""

    #: what ``ers arms`` and the docs call this IK
    kind = "numerical"
    #: :meth:`solve` follows runs of poses (``chain``): the exact engine passes each column's approach as one
    chains = True

    def __init__(self, model, ee_frame_id: int, restarts: int = 64, seed: int = 0, branches: int = 16,
                 tol: float = 1e-6):
        """``model``: the arm's actuated joints only (revolute, nq = nv, a serial chain to the grasp frame);
        ``restarts``: random starts besides ``q_ref``; ``seed``: of those starts; ``branches``: the
        fixed number of branches a pose returns (its distinct solutions, at most this many); ``tol``:
        metres (position) and ten times it (the rotation matrix's Frobenius norm), the largest FK
        residual a returned solution may have, as :class:`ArmIK`."""
        import pinocchio as pin

        self.model = model
        self.ee_frame_id = ee_frame_id
        self.tol = float(tol)
        self.dof = model.nv
        self.restarts = int(restarts)
        self.seed = int(seed)
        self.n_branches = int(branches)
        where = f"numerical IK of {model.name!r}"
        for i in range(1, model.njoints):
            if model.joints[i].shortname() not in _REVOLUTE:
                raise IkError(f"{where}: joint {model.names[i]!r} is {model.joints[i].shortname()}, only revolute "
                              "joints can be solved (load continuous joints as revolute)")
        self.lower = np.array(model.lowerPositionLimit, dtype=float)
        self.upper = np.array(model.upperPositionLimit, dtype=float)
        #: (dof, 3) unit joint axes and (dof, 3) joint origins at q = 0, base frame; base_T_ee at q = 0.
        self.axes, self.points, self.base_T_ee0 = zero_pose_screws(model, ee_frame_id)
        self._screw = []  # per joint: K = [a]x, K², K r, K² r (r: the joint's origin at q = 0)
        for a, r in zip(self.axes, self.points):
            K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
            self._screw.append((K, K @ K, K @ r, K @ K @ r))
        c = _axis_chain(self.points, self.axes, self.base_T_ee0[:3, 3])
        #: A point of axis 1 (base frame, m): no joint moves it.
        self.reach_centre = c[0]
        #: An upper bound (m) on |EE origin - reach_centre| over all q (:func:`~ease_of_reach.arm.ik._axis_chain`).
        self.reach_radius = float(np.linalg.norm(np.diff(np.vstack([c, self.base_T_ee0[:3, 3]]), axis=0), axis=1).sum())
        rng = np.random.default_rng(self.seed)
        #: (restarts, dof) rad: the random starts, the same for every pose.
        self.starts = rng.uniform(self.lower, self.upper, size=(self.restarts, self.dof))
        # The product of exponentials must be the model's kinematics (a serial chain to the grasp frame).
        data = model.createData()
        for q in rng.uniform(self.lower, self.upper, size=(3, self.dof)):
            pin.framesForwardKinematics(model, data, q)
            if not np.allclose(self.fk(q)[0], data.oMf[ee_frame_id].homogeneous, atol=1e-9):
                raise IkError(f"{where}: the grasp frame is not at the end of the chain of its joints")

    # -- kinematics ---------------------------------------------------------------------------------
    def _chain(self, q: np.ndarray, jacobian: bool):
        """(R (n, 3, 3), p (n, 3)) of ``base_T_ee`` at ``q`` (n, dof), and the geometric Jacobian
        (n, 6, dof) of the grasp frame's origin (linear rows first, base frame) if ``jacobian``.

        Products are written out element by element (no BLAS), so a configuration's result does not
        depend on the others in ``q``: R_j = R_{j-1} exp([a_j] q_j) = R_{j-1} (I + sin q_j K_j + (1 - cos q_j) K_j²)."""
        n = q.shape[0]
        R = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        t = np.zeros((n, 3))
        w = np.empty((self.dof, n, 3))
        o = np.empty((self.dof, n, 3))
        S, C = np.sin(q), 1.0 - np.cos(q)
        for j in range(self.dof):
            K, K2, Kr, K2r = self._screw[j]
            if jacobian:
                w[j] = _rv(R, self.axes[j])
                o[j] = _rv(R, self.points[j]) + t
            s, c = S[:, j], C[:, j]
            t = t - s[:, None] * _rv(R, Kr) - c[:, None] * _rv(R, K2r)  # + R (r - exp(.) r)
            R = R + s[:, None, None] * _rm(R, K) + c[:, None, None] * _rm(R, K2)
        R_ee = _rm(R, self.base_T_ee0[:3, :3])
        p_ee = _rv(R, self.base_T_ee0[:3, 3]) + t
        if not jacobian:
            return R_ee, p_ee, None
        J = np.empty((n, 6, self.dof))
        d = p_ee[None] - o
        J[:, 0, :] = (w[..., 1] * d[..., 2] - w[..., 2] * d[..., 1]).T
        J[:, 1, :] = (w[..., 2] * d[..., 0] - w[..., 0] * d[..., 2]).T
        J[:, 2, :] = (w[..., 0] * d[..., 1] - w[..., 1] * d[..., 0]).T
        J[:, 3:, :] = w.transpose(1, 2, 0)
        return R_ee, p_ee, J

    def fk(self, q: np.ndarray) -> np.ndarray:
        """``base_T_ee`` for configurations ``q`` (n, dof) -> (n, 4, 4)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        R, p, _ = self._chain(q, False)
        T = np.zeros((len(q), 4, 4))
        T[:, :3, :3] = R
        T[:, :3, 3] = p
        T[:, 3, 3] = 1.0
        return T

    @staticmethod
    def _log3(R: np.ndarray) -> np.ndarray:
        """The rotation vectors (n, 3) (axis × angle, rad) of rotations ``R`` (n, 3, 3)."""
        cos = np.clip((np.trace(R, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
        theta = np.arccos(cos)
        v = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
        s = np.sin(theta)
        scale = np.where(s > 1e-9, theta / np.where(s > 1e-9, s, 1.0), 1.0)
        out = v * scale[:, None]
        near_pi = theta > 2.5  # sin θ loses the axis: read it from the symmetric part
        if near_pi.any():
            # (R + Rᵀ)/2 = cos θ I + (1 - cos θ) a aᵀ: a from its column of largest diagonal
            c = cos[near_pi][:, None, None]
            A = (0.5 * (R[near_pi] + R[near_pi].transpose(0, 2, 1)) - c * np.eye(3)) / (1.0 - c)
            col = np.argmax(np.diagonal(A, axis1=1, axis2=2), axis=1)
            axis = A[np.arange(len(A)), :, col]
            axis /= np.linalg.norm(axis, axis=1, keepdims=True)
            sign = np.where((axis * v[near_pi]).sum(axis=1) < 0, -1.0, 1.0)
            out[near_pi] = axis * (sign * theta[near_pi])[:, None]
        return out

    # -- inverse kinematics -------------------------------------------------------------------------
    def _descend(self, R_t: np.ndarray, p_t: np.ndarray, q: np.ndarray,
                 iterations: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Damped least squares from ``q`` (m, dof) toward the poses (``R_t`` (m, 3, 3), ``p_t`` (m, 3)), at
        most ``iterations`` (default :data:`MAX_ITERATIONS`): (q after the iterations, converged (m,))."""
        lo, hi = self.lower, self.upper
        active = np.arange(len(q))
        done = np.zeros(len(q), dtype=bool)
        eye6 = np.eye(6)
        for it in range(MAX_ITERATIONS if iterations is None else iterations):
            if not len(active):
                break
            qa = q[active]
            R, p, J = self._chain(qa, True)
            e = np.concatenate([p_t[active] - p, self._log3(_mm(R_t[active], R.transpose(0, 2, 1)))], axis=1)
            e2 = (e * e).sum(axis=1)
            conv = e2 < CONVERGED ** 2
            done[active[conv]] = True
            keep = ~conv
            if it == ABANDON_AFTER:  # a start still far by now is in another minimum's basin: give it up
                keep &= e2 < ABANDON_ERROR ** 2
            active, qa, J, e, e2 = active[keep], qa[keep], J[keep], e[keep], e2[keep]
            if not len(active):
                break
            lam2 = DAMPING * np.minimum(e2, 1.0) + 1e-12  # Levenberg–Marquardt: no damping near the solution
            A = lam2[:, None, None] * eye6
            for j in range(self.dof):  # J Jᵀ, element by element
                A = A + J[:, :, j, None] * J[:, None, :, j]
            y = np.linalg.solve(A, e[:, :, None])[:, :, 0]
            dq = J[:, 0, :] * y[:, 0, None]
            for i in range(1, 6):
                dq = dq + J[:, i, :] * y[:, i, None]
            big = np.abs(dq).max(axis=1)
            dq *= np.minimum(1.0, MAX_STEP / np.maximum(big, 1e-300))[:, None]
            q[active] = np.clip(qa + dq, lo, hi)
        return q, done

    def _finish(self, q: np.ndarray, done: np.ndarray, R_t: np.ndarray, p_t: np.ndarray,
                ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Descents' results ``q`` (m, dof) toward poses (``R_t``, ``p_t``): (q with the joints of range
        ≥ 2π at the 2π-shift nearest ``ref`` within the limits (ArmIK's rule), good (m,): converged,
        verified by forward kinematics at :attr:`tol` and within the limits)."""
        lo, hi = self.lower, self.upper
        wide = (hi - lo) >= _TWO_PI - 1e-9
        q_wide = q + _TWO_PI * np.round((ref - q) / _TWO_PI)
        q_wide = np.where(q_wide < lo, q_wide + _TWO_PI, q_wide)
        q_wide = np.where(q_wide > hi, q_wide - _TWO_PI, q_wide)
        q = np.where(wide, q_wide, q)
        R, p, _ = self._chain(q, False)
        err_p = np.linalg.norm(p - p_t, axis=1)
        err_R = np.linalg.norm(R - R_t, axis=(1, 2))
        good = done & (err_p < self.tol) & (err_R < self.tol * 10)
        good &= np.all((q >= lo - 1e-12) & (q <= hi + 1e-12), axis=1)
        return q, good

    def _multistart(self, T: np.ndarray, ref: np.ndarray, q_out: np.ndarray, ok_out: np.ndarray) -> None:
        """Fill ``q_out``/``ok_out`` (n, branches, ...) with the distinct solutions of poses ``T`` (n, 4, 4)
        from the starts (``ref`` first, then :attr:`starts`), the first :attr:`n_branches` in start order.

        The starts are descended in blocks of :data:`START_BLOCK` (or a multiple, where few poses
        are pending), and a pose whose branches are full stops: its branches are those of all the
        starts (a start's descent depends on it and the pose alone, and a later start can only add a
        branch after the full ones)."""
        lo, hi = self.lower, self.upper
        starts = np.vstack([np.clip(ref, lo, hi)[None], self.starts])
        # Poses beyond the reach ball have no solution: not searched.
        near = np.linalg.norm(T[:, :3, 3] - self.reach_centre, axis=1) <= self.reach_radius + 1e-9
        pending = np.flatnonzero(near)
        kept: dict[int, list[np.ndarray]] = {int(i): [] for i in pending}
        b0 = 0
        while b0 < len(starts) and len(pending):
            # few poses left: more starts a block (a descent's cost is mostly per iteration, not per row)
            size = START_BLOCK * max(1, BLOCK_ROWS // (START_BLOCK * len(pending)))
            block = starts[b0:b0 + size]
            b0 += size
            S, m = len(block), len(pending)
            R_t = np.repeat(T[pending, :3, :3], S, axis=0)
            p_t = np.repeat(T[pending, :3, 3], S, axis=0)
            q, done = self._descend(R_t, p_t, np.tile(block, (m, 1)))
            q, good = self._finish(q, done, R_t, p_t, ref)
            q, good = q.reshape(m, S, self.dof), good.reshape(m, S)
            still = []
            for a, i in enumerate(pending):
                got = kept[int(i)]
                for cand in q[a, good[a]]:  # in start order; a branch is one unless SAME_BRANCH apart
                    if all(np.sqrt(((cand - g) ** 2).sum()) >= SAME_BRANCH for g in got):
                        got.append(cand)
                        if len(got) == self.n_branches:
                            break
                if len(got) < self.n_branches:
                    still.append(i)
            pending = np.array(still, dtype=int)
        for i, got in kept.items():
            if got:
                q_out[i, :len(got)] = got
                ok_out[i, :len(got)] = True

    def solve(self, base_T_ee: np.ndarray, q_ref: np.ndarray | None = None, chain: int = 1) -> IkSolutions:
        """The distinct solutions of poses ``base_T_ee`` ((4, 4) or (n, 4, 4)) as branches: ``q`` (n,
        :attr:`n_branches`, dof) rad, ``ok`` (n, :attr:`n_branches`).

        Joints whose range is at least 2π are shifted by multiples of 2π to the value nearest ``q_ref``
        ((dof,) rad; default: the middle of the limits), as :meth:`ArmIK.solve`; ``q_ref`` is also the
        first start.

        ``chain``: the poses come in runs of ``chain`` (an approach, its pre-grasp first, poses a
        centimetre or so apart), as :meth:`ArmIK.solve`'s. A run's first pose is solved from every
        start; each later pose from its predecessor's branches, branch ``b`` from branch ``b`` (a few
        iterations: the nearby solution the engine follows along the approach), not ``ok`` where that
        descent fails. A run's answer depends on its poses alone."""
        T = np.ascontiguousarray(base_T_ee, dtype=float)
        if T.ndim == 2:
            T = T[None]
        n = T.shape[0]
        chain = max(1, int(chain))
        if n % chain:
            raise ValueError(f"{n} poses are not runs of {chain}")
        lo, hi = self.lower, self.upper
        ref = 0.5 * (lo + hi) if q_ref is None else np.asarray(q_ref, dtype=float)
        q_out = np.full((n, self.n_branches, self.dof), np.nan)
        ok_out = np.zeros((n, self.n_branches), dtype=bool)
        firsts = np.arange(0, n, chain)
        q0 = np.full((len(firsts), self.n_branches, self.dof), np.nan)
        ok0 = np.zeros((len(firsts), self.n_branches), dtype=bool)
        self._multistart(T[firsts], ref, q0, ok0)
        q_out[firsts], ok_out[firsts] = q0, ok0
        for s in range(1, chain):
            prev, here = firsts + s - 1, firsts + s
            r, b = np.nonzero(ok_out[prev])
            if not len(r):
                break
            R_t, p_t = T[here[r], :3, :3], T[here[r], :3, 3]
            q = q_out[prev[r], b].copy()
            if s > 1:  # the step before's move again (a straight approach): nearer the solution
                two = ok_out[prev[r] - 1, b]
                q[two] = np.clip(2.0 * q[two] - q_out[prev[r][two] - 1, b[two]], lo, hi)
            q, done = self._descend(R_t, p_t, q, FOLLOW_ITERATIONS)
            q, good = self._finish(q, done, R_t, p_t, ref)
            q_out[here[r[good]], b[good]] = q[good]
            ok_out[here[r[good]], b[good]] = True
        return IkSolutions(q=q_out, ok=ok_out)
