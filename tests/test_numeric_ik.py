"""The numerical IK (arm/numeric_ik.py) against the analytical one where EAIK is complete (the UR5), its
determinism, the xArm7 it exists for, and the arm file's ``ik`` field. Seconds in all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ease_of_reach.arm.catalog import shipped_arms_dir
from ease_of_reach.arm.ik import ArmIK
from ease_of_reach.arm.model import _frame_id, get_arm
from ease_of_reach.arm.numeric_ik import NumericIK
from ease_of_reach.cli import main


def numeric_of(name: str, **kw) -> NumericIK:
    arm = get_arm(name)
    model = arm.kinematic_model
    return NumericIK(model, _frame_id(model, arm.ee_frame_name), **kw)


def wrapped(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| per joint, modulo 2π."""
    return np.abs((a - b + np.pi) % (2 * np.pi) - np.pi)


@pytest.fixture(scope="module")
def ur5_case():
    arm = get_arm("ur5")
    model = arm.load()
    rng = np.random.default_rng(3)
    Q = rng.uniform(model.lower, model.upper, size=(12, arm.dof))
    ana = arm.ik()
    return arm, model, Q, ana.fk(Q), ana


def test_numeric_ik_finds_the_ur5s_analytical_solutions_and_only_true_ones(ur5_case):
    """On FK poses of random configurations: every numerical branch reproduces the pose by pinocchio's
    FK (1e-6), is within the limits and is one of EAIK's branches; most of EAIK's branches and most of
    the sampled configurations themselves are found."""
    arm, model, Q, T, ana = ur5_case
    num = numeric_of("ur5")
    a, b = ana.solve(T, q_ref=arm.home_q), num.solve(T, q_ref=arm.home_q)
    assert b.q.shape == (len(T), num.n_branches, arm.dof)
    total = recovered = sampled = 0
    for i in range(len(T)):
        A, B = a.q[i][a.ok[i]], b.q[i][b.ok[i]]
        assert len(B) > 0
        for q in B:
            assert np.allclose(model.base_T_ee(q).homogeneous, T[i], atol=1e-6)
            assert np.all(q >= model.lower) and np.all(q <= model.upper)
            assert np.linalg.norm(A - q, axis=1).min() < 1e-6  # a true branch, the same value (2π-shift)
        total += len(A)
        recovered += sum(np.linalg.norm(B - q, axis=1).min() < 1e-6 for q in A)
        sampled += wrapped(B, Q[i]).max(axis=1).min() < 1e-6
    assert recovered >= 0.75 * total, (recovered, total)
    assert sampled >= 9, sampled


def test_numeric_ik_respects_narrow_joint_limits():
    """The JACO's joints 2, 3 and 5 have limits narrower than a turn: no branch leaves them, and
    joints wider than 2π take the value nearest the reference, as ArmIK's."""
    arm = get_arm("jaco")
    model = arm.load()
    rng = np.random.default_rng(5)
    Q = rng.uniform(model.lower, model.upper, size=(8, arm.dof))
    num = numeric_of("jaco", restarts=16)
    sol = num.solve(num.fk(Q), q_ref=arm.home_q)
    q = sol.q[sol.ok]
    assert len(q) >= 8
    assert np.all(q >= model.lower) and np.all(q <= model.upper)
    wide = (model.upper - model.lower) >= 2 * np.pi
    assert np.all(np.abs(q[:, wide] - arm.home_q[wide]) <= np.pi + 1e-9)


def test_numeric_ik_is_deterministic_and_each_pose_is_solved_on_its_own(ur5_case):
    """The same seed gives the same branches bit for bit, in a batch or one pose at a time; another
    seed draws other starts."""
    arm, _, _, T, _ = ur5_case
    one, two = numeric_of("ur5", restarts=16, seed=4), numeric_of("ur5", restarts=16, seed=4)
    a, b = one.solve(T, q_ref=arm.home_q), two.solve(T, q_ref=arm.home_q)
    np.testing.assert_array_equal(a.ok, b.ok)
    np.testing.assert_array_equal(a.q, b.q)
    for i in (0, 5):
        alone = one.solve(T[i], q_ref=arm.home_q)
        np.testing.assert_array_equal(alone.ok[0], a.ok[i])
        np.testing.assert_array_equal(alone.q[0], a.q[i])
    assert not np.array_equal(numeric_of("ur5", restarts=16, seed=5).starts, one.starts)


def test_the_starts_in_blocks_give_the_branches_of_all_starts_at_once(ur5_case, monkeypatch):
    """A pose stops after the block of starts that fills its branches: the same branches, bit for bit,
    as descending every start (one block), also where few branches fill."""
    from ease_of_reach.arm import numeric_ik

    arm, _, _, T, _ = ur5_case
    for branches in (2, 16):
        num = numeric_of("ur5", restarts=40, branches=branches)
        default = num.solve(T, q_ref=arm.home_q)  # blocks sized by the poses pending
        monkeypatch.setattr(numeric_ik, "BLOCK_ROWS", 0)  # blocks of START_BLOCK starts
        blocks = num.solve(T, q_ref=arm.home_q)
        monkeypatch.setattr(numeric_ik, "START_BLOCK", 1000)  # every start at once
        whole = num.solve(T, q_ref=arm.home_q)
        monkeypatch.undo()
        for got in (default, blocks):
            np.testing.assert_array_equal(got.ok, whole.ok)
            np.testing.assert_array_equal(got.q, whole.q)
        assert blocks.ok.any(axis=1).all()


def approach_runs(num: NumericIK, T0: np.ndarray, steps: int = 11, step: float = 0.01) -> np.ndarray:
    """Runs of ``steps`` poses (n * steps, 4, 4): each pose of ``T0`` (n, 4, 4) moved ``step`` m at a time
    along its own z axis, as an approach (its pre-grasp first)."""
    out = np.repeat(T0, steps, axis=0).copy()
    out[:, :3, 3] += (np.tile(np.arange(steps), len(T0)) * step)[:, None] * out[:, :3, 2]
    return out


def test_a_chain_follows_each_branch_of_its_first_pose(ur5_case):
    """With ``chain``, a run's first pose is solved as alone and each later pose from the branch before
    it: every solution reproduces its pose and lies within the limits, a branch moves little from
    step to step (it follows its own branch, not another), where one is lost, solving each pose on its
    own finds nothing near it either, and a run's answer is the same solved alone or beside other
    runs."""
    arm, model, _, T, _ = ur5_case
    num = numeric_of("ur5", restarts=16)
    steps = 6
    R = approach_runs(num, T[:4], steps)
    sol = num.solve(R, q_ref=arm.home_q, chain=steps)
    first = num.solve(R[::steps], q_ref=arm.home_q)
    np.testing.assert_array_equal(sol.q[::steps], first.q)
    q = sol.q.reshape(4, steps, num.n_branches, -1)
    ok = sol.ok.reshape(4, steps, num.n_branches)
    assert not (ok[:, 1:] & ~ok[:, :-1]).any()  # a branch is only followed where the step before had it
    for i in range(len(R)):
        for b in np.flatnonzero(sol.ok[i]):
            assert np.allclose(model.base_T_ee(sol.q[i, b]).homogeneous, R[i], atol=1e-6)
    assert np.all(q[ok] >= model.lower) and np.all(q[ok] <= model.upper)
    both = ok[:, 1:] & ok[:, :-1]
    jump = np.abs(q[:, 1:] - q[:, :-1]).max(axis=-1)[both]
    # near a singularity a centimetre can take 0.3 rad
    assert np.median(jump) < 0.05 and jump.max() < 0.5, jump
    # where a branch is lost, the pose solved on its own has no solution near it either
    each = num.solve(R, q_ref=arm.home_q)
    qe, oke = each.q.reshape(q.shape), each.ok.reshape(ok.shape)
    lost = np.argwhere(ok[:, :-1] & ~ok[:, 1:])
    for r, s, b in lost:
        near = qe[r, s + 1][oke[r, s + 1]]
        assert not len(near) or np.abs(near - q[r, s, b]).max(axis=1).min() > 0.05
    assert ok[:, -1].sum() >= 0.5 * ok[:, 0].sum()
    alone = num.solve(R[steps:2 * steps], q_ref=arm.home_q, chain=steps)
    np.testing.assert_array_equal(alone.q, sol.q[steps:2 * steps])
    with pytest.raises(ValueError):
        num.solve(R[:5], chain=steps)


def test_numeric_ik_fk_and_reach_match_the_analytical_ik(ur5_case):
    """Its product of exponentials is the analytical IK's (and pinocchio's) kinematics; the reach ball too;
    a pose beyond it has no branch."""
    arm, _, Q, T, ana = ur5_case
    num = numeric_of("ur5")
    np.testing.assert_allclose(num.fk(Q), T, atol=1e-12)
    assert num.reach_radius == pytest.approx(ana.reach_radius)
    far = T[0].copy()
    far[:3, 3] = num.reach_centre + [num.reach_radius + 0.05, 0.0, 0.0]
    assert not num.solve(far).ok.any()


def test_the_xarm7_uses_the_numerical_ik_on_its_seven_joints():
    """The shipped xArm7: EAIK cannot solve it; its numerical branches reproduce FK poses of random
    configurations and are distinct."""
    arm = get_arm("xarm7")
    model = arm.load()
    ik = arm.ik()
    assert isinstance(ik, NumericIK) and arm.ik_choice[0] == "numerical"
    rng = np.random.default_rng(2)
    Q = rng.uniform(model.lower, model.upper, size=(4, 7))
    sol = ik.solve(ik.fk(Q), q_ref=arm.home_q)
    for i in range(len(Q)):
        B = sol.q[i][sol.ok[i]]
        assert len(B) >= 2
        for q in B:
            assert np.allclose(model.base_T_ee(q).homogeneous, ik.fk(Q[i])[0], atol=1e-6)
        d = np.linalg.norm(B[:, None] - B[None], axis=-1)
        assert d[~np.eye(len(B), dtype=bool)].min() >= 1e-3


def xarm_file(tmp_path: Path, extra: str = "", name: str = "myxarm") -> Path:
    text = (shipped_arms_dir() / "xarm7.yaml").read_text().replace("name: xarm7\n", f"name: {name}\n")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("ik:"))
    f = tmp_path / f"{name}.yaml"
    f.write_text(text + "\n" + extra)
    return f


def test_ik_auto_chooses_the_numerical_ik_where_eaik_cannot_and_says_so(tmp_path, capsys):
    """Without ``ik`` (auto): the xArm7 with nothing locked, or with a joint locked (EAIK has no
    decomposition), gets the numerical IK with one note; the shipped arms keep EAIK."""
    f = xarm_file(tmp_path, "locked: {joint3: [0.0]}\n", name="xarm_locked")
    assert main(["arms", str(xarm_file(tmp_path)), str(f)]) == 0
    cap = capsys.readouterr()
    rows = {line.split(":")[0]: line for line in cap.out.splitlines()}
    assert "IK analytical (EAIK)" in rows["jaco"] and "IK analytical (EAIK)" in rows["panda"]
    assert "IK numerical (64 restarts, seed 0" in rows["xarm7"]
    assert "auto: 7 joints, none locked" in rows["myxarm"]
    assert "auto: EAIK knows no decomposition (locked ignored)" in rows["xarm_locked"]
    assert "ers: note:" in cap.err and "myxarm" in cap.err
    assert isinstance(get_arm("jaco").ik(), ArmIK)


BAD_IK = [
    ("ik: numerc\n", "ik.solver"),
    ("ik: {solver: numeric, restarts: 0}\n", "ik.restarts"),
    ("ik: {solver: numeric, seed: -1}\n", "ik.seed"),
    ("ik: {solver: numeric, branches: 1.5}\n", "ik.branches"),
    ("ik: {solvr: numeric}\n", "ik.solvr"),
    ("ik: numeric\nlocked: {joint3: [0.0]}\n", "locked"),
    ("ik: numeric\nredundancy: {joint: joint7}\n", "redundancy"),  # the numerical IK solves every joint
    ("ik: analytical\n", "joints"),  # seven joints, none locked: EAIK needs six
]


@pytest.mark.parametrize("extra, field", BAD_IK)
def test_a_bad_ik_field_is_one_line_naming_file_and_field(extra, field, tmp_path, capsys):
    f = xarm_file(tmp_path, extra)
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"{f}: {field}" in err, err


SO100_NUMERIC = """\
name: so100n
description: SO-100 (5-DOF) with its jaw
urdf: example-robot-data:robots/so_arm_description/urdf/so100.urdf
joints: [shoulder_pan, shoulder_lift, elbow_flex, wrist_flex, wrist_roll]
fixed_joints: {gripper: 0.5}
tcp: {frame: gripper, xyz: [0.0, -0.1, 0.0], approach_axis: -y, closing_axis: +x}
ik: numeric
home:
  q: [0.55, 0.94, -3.01, -2.44, 1.97]
  ee_xyz: [0.2, 0.0, 0.1]
"""


def test_a_five_joint_arm_is_solved_numerically_with_ik_numeric(tmp_path):
    """The SO-100's five joints: refused by the analytical IK, solved by ``ik: numeric`` (its own FK
    poses round-trip); its grasp frame's joint carries no geometry, so the contact stop is 0 (the
    engine evaluates its cells instead of failing)."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.evaluator import CellEvaluator
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    f = tmp_path / "so100n.yaml"
    f.write_text(SO100_NUMERIC)
    arm = get_arm(str(f))
    ik = arm.ik()
    assert isinstance(ik, NumericIK) and ik.dof == 5
    q = np.array([[0.3, 1.2, -1.5, -1.0, 0.5]])
    sol = ik.solve(ik.fk(q), q_ref=arm.home_q)
    assert sol.ok[0].any() and wrapped(sol.q[0][sol.ok[0]], q[0]).max(axis=1).min() < 1e-6
    d = load_default_scene().to_dict()
    d.update(obstacles=[], grid={"cells": 2, "spacing": 0.3}, arm={**d["arm"], "name": str(f)})
    ev = CellEvaluator(scene_from_dict(d), ExactOptions())
    assert ev.contact.geoms == [] and ev.contact_stop(0, 0.0) == 0.0


def test_first_use_training_of_a_numerical_ik_arm_leaves_the_fine_map_out(tmp_path, monkeypatch, capsys):
    """The first use of an arm with no model trains one and says how long it takes: for an arm whose IK
    is numerical (the xArm7) without the fine map (hours of numerical IK on 100 x 100 bases), for an
    analytical one (the UR10 of an arm file) with its fine map computed where it is read ("lazy").
    (The dataset and the training are stood in for: they have tests of their own.)"""
    from ease_of_reach import training
    from ease_of_reach.blocking import dataset

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    calls = []
    monkeypatch.setattr(dataset, "run_dataset", lambda out, config, **kw: calls.append("dataset"))
    monkeypatch.setattr(training, "train", lambda *a, **kw: calls.append(("train", kw["fine"])))
    training.model_for_arm("xarm7", progress=True)
    err = capsys.readouterr().err
    assert "training one once" in err and "no fine map, its IK being numerical" in err, err
    assert f"about {training.FIRST_USE_MINUTES['numerical']} minutes on two cores" in err, err
    assert calls == ["dataset", ("train", False)]
    ur10 = tmp_path / "ur10.yaml"
    ur10.write_text("name: myur10\nurdf: example-robot-data:robots/ur_description/urdf/ur10_robot.urdf\n"
                    "joints: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint, wrist_1_joint, wrist_2_joint, "
                    "wrist_3_joint]\ntcp: {frame: tool0, xyz: [0.0, 0.0, 0.05], approach_axis: +z, closing_axis: +x}\n"
                    "home:\n  q: [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0]\n")
    calls.clear()
    training.model_for_arm(str(ur10), progress=True)
    err = capsys.readouterr().err
    assert "its fine map where it is read" in err and f"about {training.FIRST_USE_MINUTES['analytical']} minutes" in err, err
    assert calls == ["dataset", ("train", "lazy")]


def test_first_use_training_draws_the_datasets_bars_on_a_terminal_only(tmp_path, monkeypatch):
    """The first use's dataset bars (its empty map, its samples) go to a terminal only: on a pipe or a log
    file the line before the work is what shows (docs/ARMS.md); the line is said either way."""
    import sys

    from ease_of_reach import training
    from ease_of_reach.blocking import dataset

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    asked = []
    monkeypatch.setattr(dataset, "run_dataset", lambda out, config, **kw: asked.append(kw["progress"]))
    monkeypatch.setattr(training, "train", lambda *a, **kw: None)
    for tty in (False, True):
        monkeypatch.setattr(sys.stderr, "isatty", lambda: tty, raising=False)
        training.model_for_arm("xarm7", progress=True)
    training.model_for_arm("xarm7", progress=False)
    assert asked == [False, True, False]


def test_the_xarm7s_map_is_the_same_on_one_process_and_on_two(tmp_path, monkeypatch):
    """The engine solves a grasp's approach as one run (``chain``) of the numerical IK: a cell's records
    depend on the cell alone, so the empty map is the same record for record whether one process or two
    workers compute it; the approach of every ``ok`` grasp moves the joints at most the engine's
    ``max_approach_joint_step`` a step (joint-space distance)."""
    from ease_of_reach.blocking.training_scene import training_scene_dict
    from ease_of_reach.exact.engine import empty_records
    from ease_of_reach.exact.records import OK, ExactOptions
    from ease_of_reach.scene import scene_from_dict

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    scene = scene_from_dict(training_scene_dict(cells=3, spacing=0.3, arm="xarm7"))
    one, _ = empty_records(scene, ExactOptions(), 0, workers=1, use_cache=False)
    two, _ = empty_records(scene, ExactOptions(), 0, workers=2, use_cache=False)
    assert one.keys() == two.keys()
    oks = 0
    for key in one:
        assert [r.status for r in one[key]] == [r.status for r in two[key]]
        for a, b in zip(one[key], two[key]):
            if a.status == OK:
                oks += 1
                np.testing.assert_array_equal(a.approach, b.approach)
                step = np.linalg.norm(np.diff(a.approach, axis=0), axis=1).max()
                assert step <= ExactOptions().max_approach_joint_step
    assert oks > 0


def test_a_numeric_arms_identity_names_the_numerical_ik_version():
    """Maps cached with another version of the numerical IK are not read as today's (the key changes)."""
    from ease_of_reach.arm.catalog import NUMERIC_IK_VERSION, describe_arm

    assert describe_arm("xarm7").identity()["numeric_ik"] == NUMERIC_IK_VERSION
    assert "numeric_ik" not in describe_arm("jaco").identity()
