"""The grasp the exact engine stores: the contact stop, the approach's rules for the cup, grasp_q,
the top grasp's rolls, a base whose home collides (ease_of_reach.arm.contact, exact.evaluator)."""

from __future__ import annotations

import dataclasses
import json

import coal
import numpy as np
import pinocchio as pin
import pytest

from conftest import FAST, SEED, make_scene
from ease_of_reach.arm.contact import S_MAX, HandContact, contact_target, finger_mask, hand_geometries
from ease_of_reach.arm.model import load_arm
from ease_of_reach.exact import IN_COLLISION, OK, STATUSES, UNREACHABLE, CellEvaluator, load_empty, save_empty
from ease_of_reach.grasps import N_DIRECTIONS, approach_directions, grasp_point, grasp_poses

DENSE_STEP = 0.0025  # rad, 4x finer than the engine's max_joint_step
PAD = FAST.padding


@pytest.fixture(scope="module")
def arm():
    return load_arm()


class CupDistances:
    """Independent of the engine's checker: coal distance of every arm geometry to the cup, unpadded
    and padded, built here from the scene's numbers."""

    def __init__(self, arm, scene):
        self.arm = arm
        self.gm = arm.collision_model
        self.gd = pin.GeometryData(self.gm)
        self.data = arm.model.createData()
        t = scene.target
        self.cup = coal.Cylinder(t.radius, t.height)
        self.cup_padded = coal.Cylinder(t.radius + PAD, t.height + 2 * PAD)
        self.tf = coal.Transform3s(np.eye(3), np.array([*t.position, scene.table.height + t.height / 2]))
        hand = hand_geometries(arm)
        self.fingers = set(np.array(hand)[finger_mask(arm, hand)].tolist())
        self.hand = set(hand)

    def __call__(self, q, base, padded=False):
        pin.forwardKinematics(self.arm.model, self.data, q)
        pin.updateGeometryPlacements(self.arm.model, self.data, self.gm, self.gd)
        out = np.empty(self.gm.ngeoms)
        for i in range(self.gm.ngeoms):
            M = self.gd.oMg[i]
            tf = coal.Transform3s(M.rotation, M.translation + base)
            out[i] = coal.distance(self.gm.geometryObjects[i].geometry, tf, self.cup_padded if padded else self.cup,
                                   self.tf, coal.DistanceRequest(), coal.DistanceResult())
        return out


def test_contact_stop_is_the_first_contact(arm):
    """Along every approach, nothing meets the cup before s*, and the hand meets it just after."""
    sc = make_scene()
    hc = HandContact(arm, *contact_target(sc, PAD))
    T = grasp_poses(grasp_point(sc), 0.3, 0.0, [0.0])
    D = approach_directions()
    for k in range(N_DIRECTIONS):
        s = hc.contact_offset(T[k, 0], D[k])
        assert 0.0 < s < 0.1, (k, s)
        for s_i in np.arange(s, S_MAX, 0.001):
            M = T[k, 0].copy()
            M[:3, 3] -= s_i * D[k]
            dmin = hc.distances(M).min()
            assert dmin > 0.0, (k, s_i)
            if s_i == s:
                assert dmin <= hc.tol
        M = T[k, 0].copy()
        M[:3, 3] -= (s - 2 * hc.tol) * D[k]
        assert hc.distances(M).min() <= 0.0  # a step further meets the cup: a contact, not a gap


def _records(res, ok_only=True):
    return [r for r in res.records if r.status == OK or not ok_only]


@pytest.mark.parametrize("which", ["empty", "obstacles"])
def test_grasp_q_touches_the_cup_and_the_approach_keeps_out(which, request, arm):
    """At grasp_q the hand is in contact (a finger with the unpadded cup, the rest of the hand with the
    padding, within a few mm) and nothing penetrates the cup; along
    the whole approach (densely) no finger penetrates the unpadded cup and no other link enters the padding."""
    sc = request.getfixturevalue("small_obstacle_scene" if which == "obstacles" else "small_empty_scene")
    res = request.getfixturevalue("small_obstacle" if which == "obstacles" else "small_empty")
    cup = CupDistances(arm, sc)
    others = np.array([i for i in range(cup.gm.ngeoms) if i not in cup.fingers])
    fingers = np.array(sorted(cup.fingers))
    hand = np.array(sorted(cup.hand))
    oks = _records(res)
    assert len(oks) >= 20
    worst_gap, worst_pen = 0.0, np.inf
    for r in oks:
        base = np.array([res.map.x[r.ix], res.map.y[r.iy], res.base_z])
        np.testing.assert_array_equal(r.approach[-1], r.grasp_q)
        d, d_pad = cup(r.grasp_q, base), cup(r.grasp_q, base, padded=True)
        assert d.min() > -1e-6, (r.ix, r.iy, r.direction, d.min())
        # In contact: a finger within a few mm of the cup, or the rest of the hand (the palm) within a
        # few mm of the padding it may not enter (the JACO: its palm, 10-10.5 mm from the cup).
        gap = min(d[fingers].min(), d_pad[np.setdiff1d(hand, fingers)].min())
        worst_gap = max(worst_gap, gap)
        assert gap < 0.003, (r.ix, r.iy, r.direction, gap)
        assert d[hand].min() < PAD * np.sqrt(2) + 0.003  # (the padded cylinder's rim is PAD·√2 from the cup's)
        for a, b in zip(r.approach[:-1], r.approach[1:]):
            m = max(1, int(np.ceil(np.linalg.norm(b - a) / DENSE_STEP)))
            for t in np.linspace(0.0, 1.0, m + 1)[1:]:
                q = a + t * (b - a)
                d_bare, d_pad = cup(q, base), cup(q, base, padded=True)
                worst_pen = min(worst_pen, d_bare[fingers].min(), d_pad[others].min())
                assert d_bare[fingers].min() > -1e-6, (r.ix, r.iy, r.direction, t)
                assert d_pad[others].min() > -1e-6, (r.ix, r.iy, r.direction, t)
    print(f"{len(oks)} grasps: largest hand gap at grasp_q {worst_gap * 1000:.2f} mm; "
          f"smallest clearance along the approaches {worst_pen * 1000:.2f} mm")


def test_top_grasp_rolls(small_empty_scene):
    """With 4 rolls the top grasp is ok wherever it was with 1 (roll 0 is the single-roll grasp), the
    rolls are π/4 apart about the vertical, and the answer does not depend on the evaluation order."""
    one = CellEvaluator(small_empty_scene, dataclasses.replace(FAST, top_rolls=1))
    four = CellEvaluator(small_empty_scene, dataclasses.replace(FAST, top_rolls=4))
    top = N_DIRECTIONS - 1
    try:
        bases = [(x, y) for x in (-0.3, 0.0, 0.3) for y in (-0.3, 0.0, 0.3) if (x, y) != (0.0, 0.0)]
        bases += [(-0.45, 0.1), (0.1, -0.5), (0.55, 0.35)]
        n1 = n4 = 0
        for i, (x, y) in enumerate(bases):
            p = one.base_world(x, y)
            r1 = one.evaluate(i, 0, p, SEED, [top])[0]
            r4 = four.evaluate(i, 0, p, SEED, [top])[0]
            n1 += r1.status == OK
            n4 += r4.status == OK
            if r1.status == OK:
                assert r4.status == OK, (x, y)
            # the 4 rolls' contact poses: the same point, x straight down, y turned by π/4 each
            P = four.column_poses(p)[-4:, -1]
            np.testing.assert_allclose(P[:, :3, 3], np.broadcast_to(P[0, :3, 3], (4, 3)), atol=1e-12)
            ang = np.unwrap(np.arctan2(P[:, 1, 1], P[:, 0, 1]))
            np.testing.assert_allclose(np.diff(ang), np.pi / 4, atol=1e-9)
        assert n4 >= n1 >= 1
        print(f"top grasp ok at {n1} bases with 1 roll, {n4} with 4")
        # Evaluated again, in another order, by a fresh evaluator: the same records.
        again = CellEvaluator(small_empty_scene, dataclasses.replace(FAST, top_rolls=4))
        for i, (x, y) in reversed(list(enumerate(bases))):
            p = again.base_world(x, y)
            a = again.evaluate(i, 0, p, SEED, [top])[0]
            b = four.evaluate(i, 0, p, SEED, [top])[0]
            assert a.status == b.status
            if a.status == OK:
                np.testing.assert_array_equal(a.grasp_q, b.grasp_q)
                np.testing.assert_array_equal(a.path, b.path)
        again.close()
    finally:
        one.close()
        four.close()


def test_home_in_collision_is_in_collision(small_empty, arm):
    """A tall post where the home pose puts the hand: every direction reachable by IK is in_collision
    (not no_path), from scratch and when re-checking the empty scene's records."""
    post = {"shape": "box", "position": [-0.09, -0.09], "size": [0.06, 0.06, 0.5], "yaw": 0.0}
    sc = make_scene([post])
    ev = CellEvaluator(sc, FAST, arm=arm)
    try:
        ix, iy = 0, 0  # the base at (-0.3, -0.3): its home hand is 0.3 m toward the cup, in the post
        p = ev.base_world(small_empty.map.x[ix], small_empty.map.y[iy])
        assert ev.home(p) is None
        recs = ev.evaluate(ix, iy, p, SEED)
        sol_q, sol_ok = ev.solve_cell(p)
        for r in recs:
            reachable = any(sol_ok[c, 0].any() for c, (k, _) in enumerate(ev.columns) if k == r.direction)
            assert STATUSES[r.status] == ("in_collision" if reachable else "unreachable"), r.direction
        assert sum(r.status == IN_COLLISION for r in recs) >= 5
        cached = [r for r in small_empty.records if (r.ix, r.iy) == (ix, iy)]
        cached.sort(key=lambda r: r.direction)
        assert sum(r.status == OK for r in cached) >= 5
        again = ev.recheck(ix, iy, p, cached, SEED)
        for c, r in zip(cached, again):
            assert r.status == (IN_COLLISION if c.status == OK else c.status)
    finally:
        ev.close()


def test_grasps_jsonl_has_grasp_q(small_empty, tmp_path):
    """Every ok line of grasps.jsonl has grasp_q beside q; the empty-map cache keeps grasp_q."""
    by_key = {(r.ix, r.iy, r.direction): r for r in small_empty.records}
    lines = [json.loads(s) for s in small_empty.grasps_jsonl().splitlines()]
    assert len(lines) == len(by_key)
    n_ok = 0
    for line in lines:
        rec = by_key[(line["ix"], line["iy"], line["direction"])]
        if line["status"] == "ok":
            n_ok += 1
            assert len(line["grasp_q"]) == len(line["q"]) == 6
            np.testing.assert_array_equal(line["grasp_q"], rec.grasp_q)
            assert not np.array_equal(line["grasp_q"], line["q"])
        else:
            assert "grasp_q" not in line and "q" not in line
    assert n_ok >= 20
    n = small_empty.map.x.size
    recs = {}
    for r in small_empty.records:
        recs.setdefault((r.ix, r.iy), []).append(r)
    path = tmp_path / "empty.npz"
    save_empty(path, n, recs, "k", 6)
    back = load_empty(path, n, "k")
    for key, rows in recs.items():
        for a, b in zip(sorted(rows, key=lambda r: r.direction), back[key]):
            assert a.status == b.status
            if a.status == OK:
                np.testing.assert_array_equal(a.grasp_q, b.grasp_q)
                np.testing.assert_array_equal(a.approach, b.approach)
    assert UNREACHABLE in {r.status for r in small_empty.records}


def test_the_other_rolls_solved_one_by_one_are_the_whole_solves(arm):
    """solve_cell's ``first_roll`` leaves the top grasp's other rolls unsolved (not ok) and solve_column
    fills each with the answer of the whole solve, bit for bit; evaluate, which solves them only when
    the roll before is not ok, gives the records of evaluating with all of them solved first."""
    from ease_of_reach.exact.evaluator import forget_ik

    ev = CellEvaluator(make_scene([]), FAST, arm=arm)
    try:
        p = ev.base_world(-0.35, 0.05)
        ev.set_base(p)
        home = ev.home(p)  # the reference evaluate solves with (wide joints nearest it)
        forget_ik(arm)
        q, ok = ev.solve_cell(p, home)
        forget_ik(arm)
        q1, ok1 = ev.solve_cell(p, home, first_roll=True)
        later = [c for c, (_, r) in enumerate(ev.columns) if r > 0]
        assert later and not ok1[later].any()
        first = [c for c in range(len(ev.columns)) if c not in later]
        assert np.array_equal(q1[first], q[first], equal_nan=True) and np.array_equal(ok1[first], ok[first])
        for c in later:
            ev.solve_column(q1, ok1, c, p, home)
        assert np.array_equal(q1, q, equal_nan=True) and np.array_equal(ok1, ok) and ok[later].any()
        ix, iy, seed = 0, 0, SEED
        ev._bearing = ev.bearing_to_base(p)
        want = [ev._evaluate_direction(ix, iy, k, q, ok, home, seed) for k in range(17)]
        forget_ik(arm)
        got = ev.evaluate(ix, iy, p, seed)
        for a, b in zip(want, got):
            assert (a.direction, a.status) == (b.direction, b.status)
            assert (a.path is None) == (b.path is None) and (a.path is None or np.array_equal(a.path, b.path))
    finally:
        ev.close()


def test_ik_answers_are_kept_and_are_the_computed_ones(arm):
    """solve_cell keeps each column's IK with the arm: a second evaluator (another scene, the same
    arm) asking for the same cell gets the same arrays, bit for bit, without solving again; a subset
    of directions gets the full solve's columns; another reference (home) is solved afresh, the approach
    steps only of the columns whose pre-grasp a branch reaches."""
    from ease_of_reach.exact.evaluator import forget_ik

    ev = CellEvaluator(make_scene([]), FAST, arm=arm)
    post = {"shape": "box", "position": [0.3, 0.3], "size": [0.06, 0.06, 0.2], "yaw": 0.0}
    other = CellEvaluator(make_scene([post]), FAST, arm=arm)
    try:
        forget_ik(arm)
        p = ev.base_world(-0.35, 0.05)
        calls = []
        real = other.ik.solve

        def counted(T, q_ref=None):
            calls.append(len(T))
            return real(T, q_ref=q_ref)

        q, ok = ev.solve_cell(p)
        other.ik.solve = counted
        q2, ok2 = other.solve_cell(p)
        assert calls == [] and np.array_equal(q, q2, equal_nan=True) and np.array_equal(ok, ok2)
        qs, oks = other.solve_cell(p, directions=[3, 16])
        cols = [c for c, (k, _) in enumerate(other.columns) if k in (3, 16)]
        assert calls == [] and np.array_equal(qs[cols], q[cols], equal_nan=True) and np.array_equal(oks[cols], ok[cols])
        assert not oks[[c for c in range(len(other.columns)) if c not in cols]].any()
        home = ev.home_q + 0.3
        qh, okh = other.solve_cell(p, home=home)
        # solved afresh: the pre-grasps first (one pose a column), then the steps of the columns reached
        assert calls[0] == len(other.columns) and len(calls) == 2
        reached = okh[:, 0].any(axis=-1)
        assert calls[1] == reached.sum() * (okh.shape[1] - 1)
        assert not okh[~reached].any()  # a column no branch reaches at its pre-grasp: no step solved
        forget_ik(arm)
        direct = ev.solve_cell(p, home=home)  # nothing kept: solved again, the same answer
        assert np.array_equal(qh, direct[0], equal_nan=True) and np.array_equal(okh, direct[1])
        assert ok.any()
        # kept answers and new ones in one call while the memo overflows (it is emptied): all answered
        forget_ik(arm)
        other.solve_cell(p, directions=[3])
        other.IK_MEMO_BYTES = 1
        qf, okf = other.solve_cell(p)
        assert np.array_equal(qf, q, equal_nan=True) and np.array_equal(okf, ok)
    finally:
        ev.close()
        other.close()


def test_every_branchs_approach_followed_at_once_is_each_followed_alone(arm):
    """``approach_configs_of`` (a column's branches followed together, for the body check's other
    branches) gives what ``approach_configs`` gives each branch, bit for bit, breaks included."""
    ev = CellEvaluator(make_scene([]), FAST, arm=arm)
    try:
        broke = followed = 0
        for xy in [(-0.35, 0.05), (0.2, -0.5), (-0.6, 0.0)]:
            p = ev.base_world(*xy)
            q, ok = ev.solve_cell(p, ev.home(p))
            for c in range(len(ev.columns)):
                branches = np.nonzero(ok[c, 0])[0]
                together = ev.approach_configs_of(q, ok, c, branches)
                assert len(together) == len(branches)
                for b, got in zip(branches, together):
                    alone = ev.approach_configs(q, ok, c, b)
                    if alone is None:
                        broke += 1
                        assert got is None
                    else:
                        followed += 1
                        np.testing.assert_array_equal(got, alone)
        assert followed > 0 and broke > 0  # both kinds met (at these bases: 216 and 32)
    finally:
        ev.close()
