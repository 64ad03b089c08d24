"""The search over a 7-DOF arm's redundant joint (``redundancy`` in the arm file; ease_of_reach.arm.ik.Redundancy):
it finds a pose whose only solutions lie in a joint-7 window narrower than its sweep step, which the
old lock at four values and the sweep alone miss; its arm-file field is validated with one line."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.arm.catalog import describe_arm
from ease_of_reach.arm.ik import ArmIK, IkError, Redundancy
from ease_of_reach.arm.model import get_arm
from ease_of_reach.cli import main

#: A Panda configuration (rad) whose hand pose the six other joints reach, within their limits, only
#: with joint 7 in about [-0.685, -0.612] rad (measured by a sweep 0.001 rad apart): between the old
#: locked values -π/4 and 0, and between two values of a 0.2-rad sweep (-0.699 and -0.499).
Q_NARROW = np.array([1.779639, -1.753254, 2.508703, -0.431014, 2.509421, 2.880382, -0.673586])
OLD_FOUR = (-np.pi / 4, 0.0, np.pi / 4, np.pi / 2)


@pytest.fixture(scope="module")
def panda():
    """(model, grasp frame id, the pose of :data:`Q_NARROW` (4, 4), joint 7's limits)."""
    ik = get_arm("panda").ik()
    return ik.model, ik.ee_frame_id, ik.fk(Q_NARROW)[0], (float(ik.lower[6]), float(ik.upper[6]))


def test_the_pose_has_solutions_in_a_narrow_window_of_joint_7_only(panda):
    model, fid, T, (lo, hi) = panda
    dense = ArmIK(model, fid, locked=[(6, np.arange(lo, hi, 0.002))]).solve(T)
    q7 = dense.q[0][dense.ok[0]][:, 6]
    assert len(q7) and q7.min() > -0.70 and q7.max() < -0.60  # a window of < 0.1 rad, the step's half


def test_the_refined_search_finds_the_window_the_lock_and_the_sweep_alone_miss(panda):
    model, fid, T, _ = panda
    assert not ArmIK(model, fid, locked=[(6, OLD_FOUR)]).solve(T).ok.any()
    sweep_only = ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.2))  # refine = step: no bisection
    assert not sweep_only.solve(T).ok.any()
    ik = ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.0125))
    sol = ik.solve(T)
    q = sol.q[0][sol.ok[0]]
    assert len(q) and np.all((q[:, 6] > -0.70) & (q[:, 6] < -0.60))
    assert np.all((q >= ik.lower) & (q <= ik.upper))
    assert np.abs(ik.fk(q) - T).max() < 1e-9
    # deterministic, and a run of poses keeps its first pose's values for all of them
    again = ik.solve(np.stack([T, T]), chain=2)
    assert np.array_equal(again.ok[0], sol.ok[0]) and np.array_equal(again.ok[1], sol.ok[0])
    assert np.array_equal(again.q[0][again.ok[0]], q)


def test_the_sweep_covers_the_limits_at_most_step_apart(panda):
    model, fid, _, (lo, hi) = panda
    ik = ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.0125))
    assert ik.sweep[0] == lo and ik.sweep[-1] == hi and np.diff(ik.sweep).max() <= 0.2
    assert ik.n_branches == 8 * 2 * len(ik.sweep)  # the sweep's values and as many kept bisection values
    assert not np.isin(OLD_FOUR, ik.sweep).any()  # 29 intervals: 0 is not a sweep value by itself


def test_the_included_values_are_in_the_sweep_and_it_finds_every_solution_the_lock_finds(panda):
    """``include``: the sweep holds each value exactly (a sweep value within 1e-9 rad of one replaced),
    still at most ``step`` apart; at random poses every solution of joint 7 locked at those values is one
    of the search's (the same configuration to 1e-9 rad), at the pre-grasp and along a chain."""
    model, fid, _, (lo, hi) = panda
    ik = ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.0125, include=OLD_FOUR + (lo,)))
    assert np.isin(OLD_FOUR, ik.sweep).all() and ik.sweep[0] == lo and ik.sweep[-1] == hi
    assert np.all(np.diff(ik.sweep) > 1e-9) and np.diff(ik.sweep).max() <= 0.2
    assert len(ik.sweep) == 30 + 4
    lock = ArmIK(model, fid, locked=[(6, OLD_FOUR)])
    rng = np.random.default_rng(7)
    T = ik.fk(rng.uniform(ik.lower, ik.upper, size=(40, 7)))
    T[1::2] = T[::2] @ np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, -0.01], [0, 0, 0, 1.0]])  # pairs: a chain
    want, got = lock.solve(T), ik.solve(T, chain=2)
    found = 0
    for i in range(len(T)):
        mine = got.q[i][got.ok[i]]
        for q in want.q[i][want.ok[i]]:
            if i % 2 and not (want.q[i - 1][want.ok[i - 1]][:, 6] == q[6]).any():
                continue  # a chain's later pose is solved at the values its first pose has a solution at
            assert len(mine) and np.abs(mine - q).max(axis=1).min() < 1e-9
            found += 1
    assert found > 20
    with pytest.raises(IkError, match="included value 3.0 rad of the redundant joint 'panda_joint7' is outside"):
        ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.0125, include=(0.0, 3.0)))


@pytest.mark.parametrize("redundancy,field,says", [
    ("{joint: panda_joint9}", "redundancy.joint", "not one of joints"),
    ("{joint: panda_joint7, step: 0}", "redundancy.step", "must be > 0"),
    ("{joint: panda_joint7, step: 0.1, refine: 0.2}", "redundancy.refine", "more than redundancy.step"),
    ("{joint: panda_joint7, stpe: 0.1}", "redundancy.stpe", "unknown field"),
    ("{joint: panda_joint7, include: [0.0, 3.0]}", "redundancy",
     "included value 3.0 rad of the redundant joint 'panda_joint7' is outside its limits [-2.8973, 2.8973]"),
])
def test_a_bad_redundancy_field_is_one_line_naming_it(tmp_path, capsys, redundancy, field, says):
    text = describe_arm("panda").source.read_text().replace("name: panda", "name: pandar")
    lines = [ln for ln in text.splitlines() if not ln.startswith(("locked:", "redundancy:"))]
    f = tmp_path / "pandar.yaml"
    f.write_text("\n".join(lines) + f"\nredundancy: {redundancy}\n")
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{f}: {field}:" in err and says in err and "ik: numeric" not in err


def test_a_joint_both_locked_and_searched_is_refused(tmp_path, capsys):
    text = describe_arm("panda").source.read_text().replace("name: panda", "name: pandal")
    lines = [ln for ln in text.splitlines() if not ln.startswith(("locked:", "redundancy:"))]
    f = tmp_path / "pandal.yaml"
    f.write_text("\n".join(lines) + "\nlocked: {panda_joint7: [0.0]}\nredundancy: {joint: panda_joint7}\n")
    assert main(["arms", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{f}: redundancy.joint:" in err and "also locked" in err


def test_the_ik_refuses_a_search_that_leaves_five_joints(panda):
    model, fid, _, _ = panda
    with pytest.raises(IkError, match="1 locked and 1 searched leave 5 to solve"):
        ArmIK(model, fid, locked=[(0, (0.0,))], redundancy=Redundancy(6, 0.2, 0.0125))


def test_the_shipped_panda_searches_joint_7_and_maps_at_least_what_the_lock_reaches(tmp_path, capsys, monkeypatch):
    """The shipped Panda searches joint 7 (its arm file's ``redundancy``, the defaults); the exact engine
    on the search (each approach at its pre-grasp's values) reaches every grasp of the four values it
    replaced (an arm file of its own with them locked) on a few cells of the empty default scene, and more."""
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    spec = describe_arm("panda").spec
    assert spec.redundancy is not None and not spec.locked
    assert (spec.redundancy.step, spec.redundancy.refine) == (0.2, 0.0125)
    assert spec.redundancy.include == OLD_FOUR  # every value the old arm file locked is in the sweep
    text = describe_arm("panda").source.read_text()
    lines = [ln for ln in text.replace("name: panda", "name: pandal").splitlines() if not ln.startswith("redundancy:")]
    f = tmp_path / "pandal.yaml"
    f.write_text("\n".join(lines) + f"\nlocked: {{panda_joint7: {list(OLD_FOUR)}}}\n")
    assert main(["arms", str(f)]) == 0
    assert "pandal: 7 joints (1 locked for IK)" in capsys.readouterr().out
    d = load_default_scene().empty().to_dict()
    d["grid"] = {"cells": 2, "spacing": 1.26}  # the corners of the 8 x 8 benchmark: the lock reaches 0 there, the search 4
    lock = compute_exact(scene_from_dict({**d, "arm": {"name": str(f)}}), workers=1).map.cdgt
    search = compute_exact(scene_from_dict({**d, "arm": {"name": "panda"}}), workers=1).map.cdgt
    assert (search >= lock).all() and search.sum() > lock.sum()


@pytest.mark.slow
def test_the_search_maps_at_least_what_the_lock_reaches_cell_by_cell_round_the_cup(tmp_path, monkeypatch):
    """On the empty default scene's 6 x 6 cells 0.1 m apart round the cup (the default grid's ix, iy
    7-12; about 30 s on 2 cores), every cell's CDGT with joint 7 searched is at least the four locked
    values': eight of these cells have their top grasp with joint 7 at 0 alone, which the sweep missed
    before it included the locked values (docs/MODEL.md, "The Panda's joint 7")."""
    from ease_of_reach.exact import compute_exact
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "cache"))
    text = describe_arm("panda").source.read_text()
    lines = [ln for ln in text.replace("name: panda", "name: pandal").splitlines() if not ln.startswith("redundancy:")]
    f = tmp_path / "pandal.yaml"
    f.write_text("\n".join(lines) + f"\nlocked: {{panda_joint7: {list(OLD_FOUR)}}}\n")
    d = load_default_scene().empty().to_dict()
    d["grid"] = {"cells": 6, "spacing": 0.1}
    lock = compute_exact(scene_from_dict({**d, "arm": {"name": str(f)}}), workers=1).map.cdgt
    search = compute_exact(scene_from_dict({**d, "arm": {"name": "panda"}}), workers=1).map.cdgt
    assert lock.sum() > 0 and (search >= lock).all(), np.argwhere(search < lock)


def test_the_searched_last_joint_in_the_pose_gives_eaiks_solutions_at_that_value(panda):
    """Joint 7 folded into the pose (one EAIK robot with it at 0) gives what a robot with joint 7
    locked at each value gives."""
    import eaik.pybindings.EAIK as eaik

    model, fid, _, _ = panda
    ik = ArmIK(model, fid, redundancy=Redundancy(6, 0.2, 0.0125))
    rng = np.random.default_rng(1)
    T = ik.fk(rng.uniform(ik.lower, ik.upper, size=(20, 7)))
    v = rng.uniform(-2.8, 2.8, 20)
    got = ik._raw_at(0, T, v)
    for i in range(20):
        robot = eaik.Robot(ik.axes.T.copy(), ik._P, ik.base_T_ee0[:3, :3].copy(), [(6, float(v[i]))], True)
        want = robot.calculate_IK_batched(T[i:i + 1], 1)[0].Q
        mine = got[i][np.isfinite(got[i]).all(axis=1)]
        assert len(mine) == len(want)
        for q in want:
            assert np.abs((mine - q + np.pi) % (2 * np.pi) - np.pi).max(axis=1).min() < 1e-9


def test_the_pre_grasps_alone_give_the_chains_pre_grasp_branches():
    """With joint 7 searched, the branches at a pre-grasp are chosen there (the approach follows them):
    solving the pre-grasps alone gives every pre-grasp branch of the whole chain's solve, so the exact
    check's denominator may bound a cell from them (``CellEvaluator.reach_count``)."""
    from ease_of_reach.exact import ExactOptions
    from ease_of_reach.exact.evaluator import CellEvaluator
    from ease_of_reach.scene import load_default_scene, scene_from_dict

    d = load_default_scene().to_dict()
    d["arm"] = {"name": "panda"}
    ev = CellEvaluator(scene_from_dict(d).empty(), ExactOptions())
    try:
        checked = 0
        for xy in ((-0.45, -0.15), (-0.35, 0.25), (0.15, -0.45)):
            p = ev.base_world(*xy)
            ev.set_base(p)
            home = ev.home(p)
            if home is None:
                continue
            q, ok = ev.solve_cell(p, home)
            T = ev.column_poses(p)[:, 0]
            T[..., :3, 3] -= p
            alone = ev.ik.solve(T, q_ref=home)
            for c in range(len(ok)):
                mine = {tuple(np.round(v, 9)) for v in alone.q[c][alone.ok[c]]}
                assert {tuple(np.round(v, 9)) for v in q[c, 0][ok[c, 0]]} <= mine
                checked += int(ok[c, 0].sum())
        assert checked > 0
    finally:
        ev.close()


def test_poses_beyond_the_last_axis_bound_are_not_swept_and_lose_nothing(panda, monkeypatch):
    """The search skips a run whose first pose puts the last axis's point beyond its bound from axis 1
    (no q reaches it): every pose an arm configuration within the limits reaches passes the test, the
    test does reject poses (those 2 m away), and the solutions of a mixed batch (reachable and not,
    approach runs of 3) are the same with the test and without it."""
    model, fid, _, _ = panda
    ik = ArmIK(model, fid, redundancy=Redundancy(6, 0.4, 0.05))
    rng = np.random.default_rng(5)
    Q = rng.uniform(ik.lower, ik.upper, size=(400, ik.dof))
    T = ik.fk(Q)
    assert ik._reachable(T).all()
    far = T.copy()
    far[:, :3, 3] += [2.0, 0.0, 0.0]
    assert not ik._reachable(far).any()
    # runs of 3: a reachable pose, then the same pose 3 and 6 mm along its approach, or all shifted by
    # 0.05-1 m (some still reachable, most not)
    base = np.concatenate([T[:12], far[:6]])
    shift = np.concatenate([np.zeros(12), rng.uniform(0.05, 1.0, 6)])
    base[12:, :3, 3] = T[12:18, :3, 3] + shift[12:, None] * np.array([0.0, 1.0, 0.0])
    runs = np.repeat(base, 3, axis=0)
    runs[1::3, :3, 3] += 0.003 * runs[1::3, :3, 2]
    runs[2::3, :3, 3] += 0.006 * runs[2::3, :3, 2]
    assert 0 < (~ik._reachable(runs[::3])).sum() < 18
    got = ik.solve(runs, chain=3)
    monkeypatch.setattr(ArmIK, "_reachable", lambda self, T: np.ones(len(T), dtype=bool))
    want = ik.solve(runs, chain=3)
    assert np.array_equal(got.ok, want.ok) and want.ok[:36].any()
    assert np.array_equal(got.q[got.ok], want.q[want.ok])


def _sweep_rows(ik, T, rng):
    """(c, T (m, 4, 4), v (m,)): poses near and beyond the reach of ``T`` at every sweep value and random
    values of joint 7 (EAIK's rows there: solutions within the limits, beyond them, and none)."""
    poses = [T, ik.fk(np.array([0.0, -0.785398, 0.0, -2.35619, 0.0, 1.5707, 0.785398]))[0]]  # and the home's
    for _ in range(5):
        P = T.copy()
        P[:3, 3] += rng.normal(0, 0.3, 3)
        poses.append(P)
    v = np.concatenate([ik.sweep, rng.uniform(ik.lower[6], ik.upper[6], 20)])
    Ts = np.repeat(np.stack(poses), len(v), axis=0)
    return 0, Ts, np.tile(v, len(poses))


def test_the_compiled_rows_are_the_numpy_twins_bit_for_bit(panda):
    """``kernels.ik_rows`` (``ArmIK._verified`` after EAIK, compiled) gives the NumPy twin's q, ok and
    state mask bit for bit: wrapped rows, NaN rows, limit bits, verified solutions, at the default and
    other references (wide joints wrap nearest the reference)."""
    from ease_of_reach.arm import kernels

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    ik = get_arm("panda").ik()
    rng = np.random.default_rng(3)
    c, T, v = _sweep_rows(ik, panda[2], rng)
    for ref in (None, ik.lower + 0.3, rng.uniform(-6, 6, 7)):
        q, ok, mask = ik._verified(c, T, v, ref)
        q2, ok2, mask2 = ik._verified_numpy(c, T, v, ref, ik._raw_at(c, T, v))
        assert np.array_equal(q, q2, equal_nan=True)
        assert ok.dtype == ok2.dtype and np.array_equal(ok, ok2)
        assert mask.dtype == mask2.dtype and np.array_equal(mask, mask2)
        assert ok.any() and (~ok).any() and (mask > 0).any() and (mask == -1).any()  # every kind of row


def test_the_compiled_wrap_is_into_limits_on_wide_and_narrow_joints():
    """The compiled wrap of ``kernels.ik_rows`` is ``ArmIK._into_limits``'s for joints of range 2π and more
    (nearest the reference) and less (into [lo, lo + 2π)), values a hair beyond a limit clamped onto it,
    NaN kept; the searched and locked joints then set; the limit bits those of the wrapped rows; the
    verified rows' distances NumPy's norms of the forward kinematics' error."""
    from types import SimpleNamespace

    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.ik import _TWO_PI, LIMIT_TOLERANCE

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    ik = get_arm("panda").ik()
    rng = np.random.default_rng(4)
    lo = np.array([-np.pi, -2.0, -3 * np.pi, 0.5, -1.0, -np.pi, -2.9])
    hi = np.array([np.pi, 2.5, 3 * np.pi, 1.5, 1.0, np.pi - 1e-7, 2.9])
    fake = SimpleNamespace(lower=lo, upper=hi)
    m, per = 400, 8
    q = rng.uniform(-12, 12, (m * per, 7))
    edge = rng.random(q.shape) < 0.2  # at a limit, a hair inside or beyond it
    col = np.nonzero(edge)[1]
    q[edge] = np.where(rng.random(edge.sum()) < 0.5, lo[col], hi[col]) + rng.normal(0, 1e-6, edge.sum())
    q[::13] = np.nan
    q[::17, 2] = np.nan
    ref = rng.uniform(-4, 4, 7)
    v = rng.uniform(-2.9, 2.9, m)
    want, _ = ArmIK._into_limits(fake, q.copy(), ref)
    want[:, 6] = np.repeat(v, per)
    want[:, 1] = 0.25
    T = ik.fk(np.nan_to_num(want[::per]))  # each pose's first row solves it
    T[::3, :3, 3] += 1e-7  # some within the tolerance, some beyond
    T[1::3, 0, 3] += 1e-3
    err = np.full((m * per, 2), np.nan)
    got = q.copy()
    mask, ok = kernels.ik_rows(kernels.ik_rows_consts(lo, hi, (hi - lo) >= _TWO_PI - 1e-9), ik._chain, got, per, ref,
                               _TWO_PI, LIMIT_TOLERANCE, 6, v, [(1, 0.25)], T, 1e-6, 1e-5, err)
    assert np.array_equal(got, want, equal_nan=True)
    bits = (1 << np.arange(14)).reshape(2, 7)
    beyond = ((want < lo - 1e-12) * bits[0]).sum(axis=1) + ((want > hi + 1e-12) * bits[1]).sum(axis=1)
    finite = np.isfinite(q).all(axis=1)
    within = finite & (beyond == 0)
    assert np.array_equal(mask[finite & ~within], beyond[finite & ~within]) and (mask[~finite] == -1).all()
    assert within.sum() > 50 and (finite & ~within).any()
    T_fk = ik.fk(want[within])
    Tm = np.repeat(T, per, axis=0)[within]
    e_p = np.linalg.norm(T_fk[:, :3, 3] - Tm[:, :3, 3], axis=-1)
    e_R = np.linalg.norm(T_fk[:, :3, :3] - Tm[:, :3, :3], axis=(-2, -1))
    assert np.array_equal(err[within], np.column_stack([e_p, e_R]))
    assert np.array_equal(ok[within], (e_p < 1e-6) & (e_R < 1e-5)) and not ok[~within].any()
    assert ok.any() and (within & ~ok).any()
    assert np.array_equal(mask[within], np.where(ok[within], 0, -1))


def test_the_kept_values_answers_are_those_of_solving_them_again(panda):
    """``_solve_searched`` takes the kept bisection values' answers at a chain's first pose from the search
    itself: the same q and ok as solving the pose at those values again."""
    ik = get_arm("panda").ik()
    T = np.stack([panda[2], ik.fk(Q_NARROW * 0.9)[0]])
    sol = ik.solve(T)
    ns = len(ik.sweep)
    q0, ok0, mask0 = ik._verified(0, np.repeat(T, ns, axis=0), np.tile(ik.sweep, 2), None)
    kept = ik._search(0, T, None, mask0.reshape(2, ns, 8), ok0.reshape(2, ns, 8))
    assert sum(map(len, kept)) > 0
    for i, vals in enumerate(kept):
        if not vals:
            continue
        q, ok, _ = ik._verified(0, np.repeat(T[i:i + 1], len(vals), axis=0), np.array(vals), None)
        slots = sol.q[i].reshape(-1, 8, 7)[ns:ns + len(vals)]
        assert np.array_equal(slots, q, equal_nan=True)
        assert np.array_equal(sol.ok[i].reshape(-1, 8)[ns:ns + len(vals)], ok)
