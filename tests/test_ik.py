"""Closed-form IK of the JACO2 (ease_of_reach.arm.ik) checked against pinocchio and a numeric solver."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ease_of_reach.arm.ik import N_BRANCHES, AnalyticIK
from ease_of_reach.arm.model import EE_FRAME, kinematic_model

TAU = 2.0 * np.pi


@pytest.fixture(scope="module")
def model():
    return kinematic_model()


@pytest.fixture(scope="module")
def fid(model):
    return model.getFrameId(EE_FRAME)


@pytest.fixture(scope="module")
def ik(model, fid):
    return AnalyticIK(model, fid)


def lower_upper(model):
    return np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)


def pin_fk(model, data, fid, q) -> pin.SE3:
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[fid].copy()


def pose_errors(M: pin.SE3, T: np.ndarray) -> tuple[float, float]:
    """(position error m, rotation error rad) of pose M against the 4x4 target T."""
    ep = float(np.linalg.norm(M.translation - T[:3, 3]))
    er = float(np.linalg.norm(pin.log3(M.rotation.T @ T[:3, :3])))
    return ep, er


def random_configs(model, rng, n):
    lo, hi = lower_upper(model)
    return rng.uniform(lo, hi, size=(n, 6))


def wrap_diff(a, b):
    """Joint-wise angle difference a - b wrapped into (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + np.pi) % TAU - np.pi


def random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()


# --------------------------------------------------------------------------------------------------
# 1. Every returned branch reaches its target, within limits; a reachable pose always has a solution.
# --------------------------------------------------------------------------------------------------

def test_every_ok_branch_reaches_target_within_limits(model, fid, ik):
    rng = np.random.default_rng(12345)
    data = model.createData()
    lo, hi = lower_upper(model)
    Q = random_configs(model, rng, 500)
    T = np.array([pin_fk(model, data, fid, q).homogeneous for q in Q])
    sol = ik.solve(T)
    assert sol.q.shape == (500, N_BRANCHES, 6)
    assert sol.ok.shape == (500, N_BRANCHES)
    worst_p = worst_r = 0.0
    for i in range(len(Q)):
        assert sol.ok[i].any(), f"pose of q={Q[i].tolist()} (reachable by construction) has no IK solution"
        for b in np.nonzero(sol.ok[i])[0]:
            q = sol.q[i, b]
            assert np.all(q >= lo) and np.all(q <= hi), (i, b, q)
            ep, er = pose_errors(pin_fk(model, data, fid, q), T[i])
            worst_p, worst_r = max(worst_p, ep), max(worst_r, er)
            assert ep < 1e-6 and er < 1e-6, (i, b, ep, er)
    # The original configuration is one of the branches (up to 2*pi on the wide joints).
    found = 0
    for i in range(len(Q)):
        d = np.abs(wrap_diff(sol.q[i], Q[i][None])).max(axis=-1)
        found += bool(np.any(sol.ok[i] & (d < 1e-6)))
    assert found >= 0.99 * len(Q), found
    print(f"worst FK residual: {worst_p:.2e} m, {worst_r:.2e} rad; original config recovered {found}/{len(Q)}")


def test_single_pose_matches_batch(model, fid, ik):
    rng = np.random.default_rng(7)
    data = model.createData()
    Q = random_configs(model, rng, 5)
    T = np.array([pin_fk(model, data, fid, q).homogeneous for q in Q])
    batch = ik.solve(T)
    for i in range(len(Q)):
        one = ik.solve(T[i])
        assert one.q.shape == (1, N_BRANCHES, 6)
        np.testing.assert_array_equal(one.ok[0], batch.ok[i])
        np.testing.assert_allclose(one.q[0][one.ok[0]], batch.q[i][batch.ok[i]], atol=1e-12)


def test_q_ref_picks_nearest_2pi_shift(model, fid, ik):
    """With q_ref, wide joints (1, 4, 6) are the 2*pi shift nearest q_ref (if within limits)."""
    rng = np.random.default_rng(3)
    data = model.createData()
    lo, hi = lower_upper(model)
    wide = (hi - lo) >= TAU - 1e-9
    for _ in range(20):
        q = random_configs(model, rng, 1)[0]
        T = pin_fk(model, data, fid, q).homogeneous
        q_ref = random_configs(model, rng, 1)[0]
        sol = ik.solve(T, q_ref=q_ref)
        for b in np.nonzero(sol.ok[0])[0]:
            qb = sol.q[0, b]
            for j in np.nonzero(wide)[0]:
                cands = [qb[j] + k * TAU for k in (-2, -1, 0, 1, 2) if lo[j] <= qb[j] + k * TAU <= hi[j]]
                best = min(cands, key=lambda c: abs(c - q_ref[j]))
                assert abs(qb[j] - q_ref[j]) <= abs(best - q_ref[j]) + 1e-9, (j, qb[j], q_ref[j], best)


# --------------------------------------------------------------------------------------------------
# 2. Completeness: wherever a many-seeded numeric solver converges, the analytic IK has that branch.
# --------------------------------------------------------------------------------------------------

def numeric_ik(model, data, fid, target: pin.SE3, seeds, iters=100, tol=1e-6, damping=1e-6):
    """Damped least squares in the LOCAL frame, clamped into the limits; the converged configurations.

    A seed is abandoned when its error has not dropped by 1 % in 15 iterations (stuck at a limit or the
    target is out of reach): that only saves time, a converging run never stalls that long.
    """
    lo, hi = lower_upper(model)
    out = []
    for q0 in seeds:
        q = q0.copy()
        best, best_it = np.inf, 0
        for it in range(iters):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            err = pin.log6(data.oMf[fid].actInv(target)).vector
            e = float(np.linalg.norm(err))
            if e < tol:
                out.append(q.copy())
                break
            if e < 0.99 * best:
                best, best_it = e, it
            elif it - best_it > 15:
                break
            J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            n = np.linalg.norm(dq)
            if n > 0.5:
                dq *= 0.5 / n
            q = np.clip(q + dq, lo, hi)
    return out


def test_analytic_ik_is_complete_against_numeric(model, fid, ik):
    rng = np.random.default_rng(2024)
    data = model.createData()
    targets = []
    for q in random_configs(model, rng, 50):
        targets.append(pin_fk(model, data, fid, q))
    for _ in range(50):  # random poses in a 1 m ball: some are unreachable
        p = rng.normal(size=3)
        p *= rng.uniform() ** (1 / 3) / np.linalg.norm(p)
        targets.append(pin.SE3(random_rotation(rng), p))
    n_conv = n_targets_conv = n_unmatched_singular = 0
    failures = []
    for t_idx, target in enumerate(targets):
        seeds = random_configs(model, rng, 20)
        conv = numeric_ik(model, data, fid, target, seeds)
        if not conv:
            continue
        n_targets_conv += 1
        sol = ik.solve(target.homogeneous)
        if not sol.ok[0].any():
            failures.append((t_idx, "no analytic solution", conv[0].tolist()))
            continue
        qa = sol.q[0][sol.ok[0]]
        for qn in conv:
            n_conv += 1
            d = np.abs(wrap_diff(qa, qn[None])).max(axis=-1)
            if d.min() < 1e-4:
                continue
            # Only a (near-)singular wrist (q5 = pi: axes 4 and 6 aligned) may have a continuum of solutions.
            if abs(wrap_diff(qn[4], np.pi)) < 1e-3:
                n_unmatched_singular += 1
                continue
            failures.append((t_idx, "numeric solution not among branches", qn.tolist(), float(d.min())))
    print(f"{n_targets_conv}/{len(targets)} targets converged numerically, {n_conv} numeric solutions, "
          f"{n_unmatched_singular} unmatched at the singular wrist")
    assert n_targets_conv >= 50  # every pose of a configuration should converge from 20 seeds
    assert not failures, failures[:5]


# --------------------------------------------------------------------------------------------------
# 3. The branches are distinct.
# --------------------------------------------------------------------------------------------------

def test_branches_distinct_for_generic_pose(model, fid, ik):
    rng = np.random.default_rng(99)
    data = model.createData()
    Q = random_configs(model, rng, 200)
    T = np.array([pin_fk(model, data, fid, q).homogeneous for q in Q])
    sol = ik.solve(T)
    for i in range(len(Q)):
        if abs(wrap_diff(Q[i, 4], np.pi)) < 1e-2:
            continue  # singular wrist
        qs = sol.q[i][sol.ok[i]]
        # The wrist flip (q4 + pi, -q5, q6 + pi) stays within joint 5's limits, so >= 2 branches.
        assert len(qs) >= 2, (i, Q[i].tolist(), len(qs))
        for a in range(len(qs)):
            for b in range(a + 1, len(qs)):
                assert np.abs(wrap_diff(qs[a], qs[b])).max() > 1e-3, (i, a, b, qs[a], qs[b])
    # And a generic pose with all 8 branches within limits exists: all 8 different.
    n8 = int((sol.ok.sum(axis=1) == N_BRANCHES).sum())
    assert n8 > 0
