"""Analytical IK (ease_of_reach.arm.ik.ArmIK, EAIK) of the JACO, a UR5 and a Panda, checked against
pinocchio's forward kinematics and a many-seeded numeric solver. The arms are read straight from
example-robot-data (continuous joints as revolute, the Panda's fingers reduced away)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ease_of_reach.arm.ik import ArmIK, IkError

TAU = 2.0 * np.pi
#: (URDF under example-robot-data/robots, end-effector frame, locked (joint index, values)).
ARMS = {
    "jaco": ("kinova_description/robots/kinova.urdf", "j2s6s200_end_effector", ()),
    "ur5": ("ur_description/urdf/ur5_gripper.urdf", "tool0", ()),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp", ((6, (np.pi / 4,)),)),
}
#: The JACO's home reference (rad): the SRDF's arm_up state with joint 3 wrapped into its limits.
JACO_HOME = np.array([np.pi / 2, 2.618, 3 * np.pi / 2, np.pi, 2.618, 0.0])


def robots_dir() -> Path:
    """example-robot-data's ``robots`` folder, next to pinocchio in the environment."""
    for parent in Path(pin.__file__).resolve().parents:
        d = parent / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
        if d.is_dir():
            return d
    raise FileNotFoundError("example-robot-data not found next to pinocchio")


def urdf_model(rel: str, keep_fingers: bool = False) -> pin.Model:
    """The URDF's model with continuous joints as revolute (±2π) and prismatic finger joints locked."""
    text = re.sub(r'type="continuous"', 'type="revolute"', (robots_dir() / rel).read_text())
    full = pin.buildModelFromXML(text)
    fingers = [i for i in range(1, full.njoints) if "finger" in full.names[i]]
    if keep_fingers or not fingers:
        return full
    return pin.buildReducedModel(full, fingers, pin.neutral(full))


@dataclass
class ArmCase:
    """One arm under test: its model, IK, and the 6-DOF model (locked joints baked in) for numeric IK."""

    name: str
    model: pin.Model
    fid: int
    locked: tuple
    ik: ArmIK
    model6: pin.Model
    fid6: int

    @property
    def free(self) -> list[int]:
        """Indices of the joints the IK solves."""
        return [j for j in range(self.model.nq) if j not in dict(self.locked)]

    def random_configs(self, rng, n: int) -> np.ndarray:
        """Uniform within the limits, locked joints at their (first) value."""
        lo, hi = lower_upper(self.model)
        q = rng.uniform(lo, hi, size=(n, self.model.nq))
        for j, values in self.locked:
            q[:, j] = values[0]
        return q


def make_case(name: str) -> ArmCase:
    rel, ee, locked = ARMS[name]
    model = urdf_model(rel)
    fid = model.getFrameId(ee)
    model6 = model
    if locked:
        q = pin.neutral(model)
        for j, values in locked:
            q[j] = values[0]
        model6 = pin.buildReducedModel(model, [j + 1 for j, _ in locked], q)
    return ArmCase(name, model, fid, locked, ArmIK(model, fid, locked=locked), model6, model6.getFrameId(ee))


@pytest.fixture(scope="module", params=list(ARMS))
def arm(request) -> ArmCase:
    return make_case(request.param)


@pytest.fixture(scope="module")
def jaco() -> ArmCase:
    return make_case("jaco")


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


def wrap_diff(a, b):
    """Joint-wise angle difference a - b wrapped into (-pi, pi]."""
    return (np.asarray(a) - np.asarray(b) + np.pi) % TAU - np.pi


def random_rotation(rng) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix()


def fk_poses(arm: ArmCase, Q: np.ndarray) -> np.ndarray:
    data = arm.model.createData()
    return np.array([pin_fk(arm.model, data, arm.fid, q).homogeneous for q in Q])


# --------------------------------------------------------------------------------------------------
# 1. Every returned branch reaches its target, within limits; a reachable pose always has a solution.
# --------------------------------------------------------------------------------------------------

def test_every_ok_branch_reaches_target_within_limits(arm):
    rng = np.random.default_rng(12345)
    model, fid, ik = arm.model, arm.fid, arm.ik
    data = model.createData()
    lo, hi = lower_upper(model)
    Q = arm.random_configs(rng, 300)
    T = fk_poses(arm, Q)
    sol = ik.solve(T)
    assert sol.q.shape == (300, ik.n_branches, model.nq) and ik.n_branches == 8 and ik.dof == model.nq
    assert sol.ok.shape == (300, ik.n_branches)
    worst_p = worst_r = 0.0
    for i in range(len(Q)):
        assert sol.ok[i].any(), f"pose of q={Q[i].tolist()} (reachable by construction) has no IK solution"
        for b in np.nonzero(sol.ok[i])[0]:
            q = sol.q[i, b]
            assert np.all(q >= lo) and np.all(q <= hi), (i, b, q)
            for j, values in arm.locked:
                assert q[j] == values[0]
            ep, er = pose_errors(pin_fk(model, data, fid, q), T[i])
            worst_p, worst_r = max(worst_p, ep), max(worst_r, er)
            assert ep < 1e-6 and er < 1e-6, (i, b, ep, er)
    # The original configuration is one of the branches (up to 2*pi on the wide joints).
    found = 0
    for i in range(len(Q)):
        d = np.abs(wrap_diff(sol.q[i], Q[i][None])).max(axis=-1)
        found += bool(np.any(sol.ok[i] & (d < 1e-6)))
    assert found == len(Q), found
    print(f"{arm.name}: worst FK residual {worst_p:.2e} m, {worst_r:.2e} rad; original config recovered "
          f"{found}/{len(Q)}")


def test_fk_matches_pinocchio(arm):
    rng = np.random.default_rng(1)
    Q = arm.random_configs(rng, 50)
    np.testing.assert_allclose(arm.ik.fk(Q), fk_poses(arm, Q), atol=1e-12)


def test_single_pose_matches_batch(arm):
    rng = np.random.default_rng(7)
    T = fk_poses(arm, arm.random_configs(rng, 5))
    batch = arm.ik.solve(T)
    for i in range(len(T)):
        one = arm.ik.solve(T[i])
        assert one.q.shape == (1, arm.ik.n_branches, arm.model.nq)
        np.testing.assert_array_equal(one.ok[0], batch.ok[i])
        np.testing.assert_allclose(one.q[0][one.ok[0]], batch.q[i][batch.ok[i]], atol=1e-12)


def test_q_ref_picks_nearest_2pi_shift(arm):
    """With q_ref, wide joints (the JACO's 1, 4, 6, all the UR5's) are the 2*pi shift nearest q_ref."""
    rng = np.random.default_rng(3)
    data = arm.model.createData()
    lo, hi = lower_upper(arm.model)
    wide = (hi - lo) >= TAU - 1e-9
    for _ in range(20):
        q = arm.random_configs(rng, 1)[0]
        T = pin_fk(arm.model, data, arm.fid, q).homogeneous
        q_ref = arm.random_configs(rng, 1)[0]
        sol = arm.ik.solve(T, q_ref=q_ref)
        for b in np.nonzero(sol.ok[0])[0]:
            qb = sol.q[0, b]
            for j in np.nonzero(wide)[0]:
                cands = [qb[j] + k * TAU for k in (-2, -1, 0, 1, 2) if lo[j] <= qb[j] + k * TAU <= hi[j]]
                best = min(cands, key=lambda c: abs(c - q_ref[j]))
                assert abs(qb[j] - q_ref[j]) <= abs(best - q_ref[j]) + 1e-9, (j, qb[j], q_ref[j], best)


def test_unreachable_and_nan_poses_have_no_solution(arm):
    far = np.eye(4)
    far[:3, 3] = arm.ik.reach_centre + [arm.ik.reach_radius + 0.1, 0.0, 0.0]
    bad = np.full((4, 4), np.nan)
    with np.errstate(all="raise"):
        sol = arm.ik.solve(np.array([far, bad]))
    assert not sol.ok.any()


# --------------------------------------------------------------------------------------------------
# 2. Completeness: wherever a many-seeded numeric solver converges, the analytic IK has that branch.
# --------------------------------------------------------------------------------------------------

def numeric_ik(model, data, fid, target: pin.SE3, seeds, iters=100, tol=1e-10, damping=1e-6):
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


def singular(model, data, fid, q, eps=1e-3) -> bool:
    """The 6 x 6 Jacobian at q is (nearly) rank-deficient: a continuum of solutions may pass there."""
    J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
    return float(np.linalg.svd(J, compute_uv=False)[-1]) < eps


def test_analytic_ik_is_complete_against_numeric(arm):
    rng = np.random.default_rng(2024)
    model6, fid6 = arm.model6, arm.fid6
    data = model6.createData()
    lo6, hi6 = lower_upper(model6)
    targets = [pin.SE3(T) for T in fk_poses(arm, arm.random_configs(rng, 50))]
    for _ in range(25):  # random poses in the reach ball: some are unreachable
        p = rng.normal(size=3)
        p *= arm.ik.reach_radius * rng.uniform() ** (1 / 3) / np.linalg.norm(p)
        targets.append(pin.SE3(random_rotation(rng), arm.ik.reach_centre + p))
    n_conv = n_targets_conv = n_fk_conv = n_unmatched_singular = 0
    failures = []
    for t_idx, target in enumerate(targets):
        conv = numeric_ik(model6, data, fid6, target, rng.uniform(lo6, hi6, size=(10, 6)))
        if not conv:
            continue
        n_targets_conv += 1
        n_fk_conv += t_idx < 50
        sol = arm.ik.solve(target.homogeneous)
        if not sol.ok[0].any():
            failures.append((t_idx, "no analytic solution", conv[0].tolist()))
            continue
        qa = sol.q[0][sol.ok[0]][:, arm.free]
        for qn in conv:
            n_conv += 1
            d = np.abs(wrap_diff(qa, qn[None])).max(axis=-1)
            if d.min() < 1e-4:
                continue
            # Only at a singularity (e.g. the JACO's straight wrist) may there be a continuum of solutions.
            if singular(model6, data, fid6, qn):
                n_unmatched_singular += 1
                continue
            failures.append((t_idx, "numeric solution not among branches", qn.tolist(), float(d.min())))
    print(f"{arm.name}: {n_targets_conv}/{len(targets)} targets converged numerically, {n_conv} numeric "
          f"solutions, {n_unmatched_singular} unmatched at a singularity")
    assert n_fk_conv >= 40  # most poses of a configuration converge from 10 seeds: the check is not vacuous
    assert not failures, failures[:5]


# --------------------------------------------------------------------------------------------------
# 3. The branches are distinct; the JACO keeps the former closed-form solver's branch order.
# --------------------------------------------------------------------------------------------------

def test_branches_distinct_for_generic_pose(arm):
    rng = np.random.default_rng(99)
    Q = arm.random_configs(rng, 200)
    sol = arm.ik.solve(fk_poses(arm, Q))
    data = arm.model6.createData()
    for i in range(len(Q)):
        if singular(arm.model6, data, arm.fid6, Q[i][arm.free], 1e-2):
            continue
        qs = sol.q[i][sol.ok[i]]
        if arm.name == "jaco":
            # The wrist flip (q4 + pi, -q5, q6 + pi) stays within joint 5's limits, so >= 2 branches.
            assert len(qs) >= 2, (i, Q[i].tolist(), len(qs))
        for a in range(len(qs)):
            for b in range(a + 1, len(qs)):
                assert np.abs(wrap_diff(qs[a], qs[b])).max() > 1e-3, (i, a, b, qs[a], qs[b])
    if arm.name != "panda":  # a generic pose with all 8 branches within limits exists: all 8 different
        assert int((sol.ok.sum(axis=1) == arm.ik.n_branches).sum()) > 0


def test_jaco_branch_order_is_the_former_solvers(jaco):
    """Branch b of the former Paden–Kahan solver (AnalyticIK, recorded) is branch b here."""
    q = np.array([0.5, 2.5, 4.0, 1.0, 2.0, 0.3])
    expected = np.array([
        [3.6768633559, 4.5161483311, 4.0, 4.0037811044, 1.4046103666, 1.1037740549],
        [3.6768633559, 4.5161483311, 4.0, 0.8621884508, 4.8785749405, -2.0378185987],
        [0.5, 2.5, 4.0, 1.0, 2.0, 0.3],
        [0.5, 2.5, 4.0, 4.1415926536, 4.2831853072, -2.8415926536],
        [3.6768633559, 3.7831853072, 2.2831853072, 4.1299737831, 2.029495198, 0.3212390125],
        [3.6768633559, 3.7831853072, 2.2831853072, 0.9883811295, 4.2536901092, -2.8203536411],
        [0.5, 1.7670369761, 2.2831853072, 0.8909203586, 1.3912325682, 1.0924688257],
        [0.5, 1.7670369761, 2.2831853072, 4.0325130122, 4.891952739, -2.0491238279],
    ])
    sol = jaco.ik.solve(jaco.ik.fk(q), q_ref=JACO_HOME)
    assert sol.ok.all()
    np.testing.assert_allclose(sol.q[0], expected, atol=1e-9)


# --------------------------------------------------------------------------------------------------
# 4. Locked joints, the reach bound, and arms the IK cannot solve.
# --------------------------------------------------------------------------------------------------

def test_each_locked_value_adds_branches():
    rel, ee, _ = ARMS["panda"]
    model = urdf_model(rel)
    fid = model.getFrameId(ee)
    ik = ArmIK(model, fid, locked=[(6, [np.pi / 4, 0.0])])
    assert ik.n_branches == 16 and ik.dof == 7
    rng = np.random.default_rng(4)
    data = model.createData()
    lo, hi = lower_upper(model)
    for value, half in ((np.pi / 4, slice(0, 8)), (0.0, slice(8, 16))):
        q = rng.uniform(lo, hi)
        q[6] = value
        sol = ik.solve(pin_fk(model, data, fid, q).homogeneous)
        assert np.all(sol.q[0, half, 6] == value)
        d = np.abs(wrap_diff(sol.q[0, half], q[None])).max(axis=-1)
        assert np.any(sol.ok[0, half] & (d < 1e-6))


def test_reach_centre_and_radius_bound_every_configuration(arm):
    ik = arm.ik
    p1, w1 = ik.points[0], ik.axes[0]
    assert np.linalg.norm(np.cross(ik.reach_centre - p1, w1)) < 1e-12  # on axis 1: no joint moves it
    rng = np.random.default_rng(8)
    lo, hi = lower_upper(arm.model)
    T = ik.fk(rng.uniform(lo, hi, size=(2000, arm.model.nq)))
    d = np.linalg.norm(T[:, :3, 3] - ik.reach_centre, axis=1)
    assert d.max() <= ik.reach_radius
    assert d.max() > 0.95 * ik.reach_radius  # and nearly tight


def test_seven_joints_without_a_locked_one_is_an_error():
    rel, ee, _ = ARMS["panda"]
    model = urdf_model(rel)
    with pytest.raises(IkError, match="7 joints with 0 locked"):
        ArmIK(model, model.getFrameId(ee))


def test_arm_without_decomposition_is_a_one_line_error():
    rel, ee, _ = ARMS["panda"]
    model = urdf_model(rel)
    with pytest.raises(IkError, match="no analytical decomposition") as exc:
        ArmIK(model, model.getFrameId(ee), locked=[(2, [0.0])])
    assert "\n" not in str(exc.value) and "'panda'" in str(exc.value) and "panda_joint3=0" in str(exc.value)


def test_prismatic_joint_is_an_error():
    rel, ee, _ = ARMS["panda"]
    model = urdf_model(rel, keep_fingers=True)
    with pytest.raises(IkError, match="panda_finger_joint1"):
        ArmIK(model, model.getFrameId(ee), locked=[(6, [0.0])])


def test_locked_value_outside_limits_is_an_error():
    rel, ee, _ = ARMS["panda"]
    model = urdf_model(rel)
    with pytest.raises(IkError, match="outside its limits"):
        ArmIK(model, model.getFrameId(ee), locked=[(6, [4.0])])


def test_a_solution_a_hair_beyond_a_limit_is_clamped_onto_it():
    """The UR5's wrist 3 stops at ±3.14159265, 3.6e-9 rad short of ±π, where EAIK puts its solution of a
    pose at that limit: within LIMIT_TOLERANCE it is a branch, clamped onto the limit, and verified
    (FK within tol); further beyond a limit a solution is still dropped."""
    from ease_of_reach.arm.ik import LIMIT_TOLERANCE
    from ease_of_reach.arm.model import get_arm

    ik = get_arm("ur5").ik()
    assert 0.0 < np.pi - ik.upper[5] < LIMIT_TOLERANCE
    rng = np.random.default_rng(2)
    q = rng.uniform(ik.lower / 2, ik.upper / 2, size=(6, 6))
    q[:, 5] = np.where(np.arange(6) % 2, np.pi, -np.pi)  # 3.6e-9 rad beyond the limits
    sol = ik.solve(ik.fk(q), q_ref=np.zeros(6))
    for i in range(len(q)):
        found = sol.q[i][sol.ok[i]]
        d = np.abs((found - q[i] + np.pi) % (2 * np.pi) - np.pi).max(axis=1)
        assert d.min() < 1e-8, d  # the sampled configuration, on the limit, is a branch
        assert np.all(found >= ik.lower) and np.all(found <= ik.upper)
    assert np.any(np.isin(sol.q[sol.ok][:, 5], [ik.lower[5], ik.upper[5]]))  # clamped exactly onto a limit
    jaco = get_arm("jaco").ik()  # its joint 2 spans less than a turn
    q = np.tile(0.5 * (jaco.lower + jaco.upper), (3, 1))
    q[:, 1] = jaco.upper[1] + np.array([1e-7, 1e-5, -1e-3])
    out, in_limits = jaco._into_limits(q, q[0])
    assert in_limits.tolist() == [True, False, True]
    assert out[0, 1] == jaco.upper[1] and out[2, 1] == q[2, 1]
