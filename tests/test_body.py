"""The arm's body at the empty scene's cached grasps (blocking/body.py) and the estimate that reads it."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from ease_of_reach.blocking.body import GraspBodies, _bound
from ease_of_reach.errors import ErsError

from conftest import SMALL_OBSTACLES, make_scene


def obstacle(d):
    return make_scene([d]).obstacles[0]


def test_bound_of_a_padded_yawed_box():
    box = obstacle({"shape": "box", "position": [0.3, 0.1], "size": [0.2, 0.1, 0.3], "yaw": np.pi / 2})
    # yawed by 90°: 0.1 m along x, 0.2 m along y; padded by 1 cm all round, from the table top up
    lo, hi = _bound(box, 0.01)
    np.testing.assert_allclose(lo, [0.3 - 0.06, 0.1 - 0.11, -0.01], atol=1e-12)
    np.testing.assert_allclose(hi, [0.3 + 0.06, 0.1 + 0.11, 0.31], atol=1e-12)


def _records(result) -> dict:
    out = {}
    for r in result.records:
        out.setdefault((r.ix, r.iy), []).append(r)
    return out


@pytest.fixture(scope="module")
def small_bodies(small_empty, small_empty_scene):
    x, y = small_empty.map.x, small_empty.map.y
    sc = small_empty_scene
    return GraspBodies(sc.arm.name, _records(small_empty), x, y, tuple(sc.target.position), sc.base_height,
                       sc.table.height, 0.01)


def test_blocked_grasps_are_coals_verdict_on_every_configuration(small_bodies, small_obstacle_scene):
    """Each obstacle's blocked grasps are those with a configuration coal finds in collision with it."""
    from ease_of_reach.arm.collision import CollisionChecker, env_objects

    b = small_bodies
    assert len(b) > 0 and len(b.group) == len(b)  # one grasp a (cell, direction) without an evaluator
    sc = small_obstacle_scene
    cup = tuple(sc.target.position)
    seen = 0
    for i, o in enumerate(sc.obstacles):
        objs = [obj for obj in env_objects(sc, 0.01) if obj.name == f"obstacle_{i}"]
        cc = CollisionChecker(b.arm, objs, self_collision=False)
        want = np.zeros(len(b.group), dtype=bool)
        for e in range(len(b.group)):
            cc.set_base(np.array([b.base[e, 0] + cup[0], b.base[e, 1] + cup[1], sc.base_height]))
            want[e] = any(cc.in_collision(q) for q in b.q[b.owner == e])
        got = b.blocked(o, cup)
        np.testing.assert_array_equal(got, want)
        seen += int(want.sum())
        assert b.blocked(o, cup) is got  # kept per obstacle
    assert 0 < seen < len(SMALL_OBSTACLES) * len(b.group)  # both verdicts occur
    # the same obstacles around a cup elsewhere: the same grasps (everything is cup-relative)
    moved = [o.model_copy(update={"position": (o.position[0] + 1.0, o.position[1] - 2.0)}) for o in sc.obstacles]
    for o, m in zip(sc.obstacles, moved):
        np.testing.assert_array_equal(b.blocked(m, (cup[0] + 1.0, cup[1] - 2.0)), b.blocked(o, cup))
    # far from the arm: nothing
    far = obstacle({"shape": "box", "position": [5.0, 5.0], "size": [0.1, 0.1, 0.1]})
    assert not b.blocked(far).any()


def test_a_pair_is_blocked_only_when_all_its_grasps_are(small_bodies):
    b = copy.copy(small_bodies)
    # give the first (cell, direction) a second grasp (its own configurations again)
    e0 = np.flatnonzero(b.group == 0)[0]
    b.group = np.append(b.group, 0)
    b.n_grasps = np.bincount(b.group, minlength=len(b.pairs))
    blocked = np.zeros(len(b.group), dtype=bool)
    blocked[e0] = True
    k, iy, ix = b.pairs[0]
    assert not b.mask(blocked)[k, iy, ix]  # the other grasp is clear
    blocked[-1] = True
    m = b.mask(blocked)
    assert m[k, iy, ix] and m.sum() == 1


@pytest.fixture(scope="module")
def shipped():
    from ease_of_reach.estimate import load_model

    m = load_model()
    if not m.body_check:
        pytest.skip("the shipped model has no body section")
    return m


def learned_twin(model):
    """``model`` (a grasp re-check) as a model file without the body check and with a zero plateau: the same
    hand's sweep and empty map, R_d = 1 everywhere (built through the file format, no private state)."""
    from ease_of_reach.blocking.directional import DirectionalModel

    d = model.to_dict()
    d.pop("body")
    gd, gs, gp = [0.2, 0.75], [0.1, 0.5], np.linspace(-np.pi, np.pi, 4, endpoint=False).tolist()
    d["plateau"] = {"distance_grid": gd, "size_grid": gs, "phi_grid": gp, "bandwidth": [0.1, 0.1, 0.1],
                    "ring": np.zeros((2, 2, 2, 4)).tolist(), "top": np.zeros((2, 2)).tolist()}
    return DirectionalModel.from_dict(d)


def test_the_estimate_drops_each_direction_whose_every_grasp_is_blocked(shipped):
    """Where the arm's body meets an obstacle at every grasp of a (cell, direction) (the cached one, the top
    grasp's rolls, the other IK branches), or at every home branch of a cell, that direction counts 0 there;
    elsewhere the estimate is the one without the body check: nothing learned, 0 or 1."""
    scene = make_scene([{"shape": "box", "position": [-0.25, 0.05], "size": [0.08, 0.08, 0.3], "yaw": 0.2}],
                       grid={"cells": 20, "spacing": 0.1})
    plain = learned_twin(shipped)
    assert not plain.body_check and plain.bodies() is None
    x, y = scene.grid_xy()
    X, Y = np.meshgrid(x, y)
    P = np.column_stack([X.ravel(), Y.ravel()])
    got = shipped.direction_survival(scene, P).reshape(len(y), len(x), 17)
    ref = plain.direction_survival(scene, P).reshape(len(y), len(x), 17)
    bodies = shipped.bodies()
    first, every = bodies.masks(scene.obstacles, tuple(scene.target.position))  # (17, ny, nx) each
    assert shipped.alternatives and (first & ~every).any()  # another IK branch clear: the direction stays
    Bt = np.moveaxis(every, 0, -1)
    assert (Bt & (ref > 0)).sum() > 20  # the box is in the arm's way at many grasps the rest keeps
    dead = bodies.homeless(scene.obstacles, tuple(scene.target.position))  # (ny, nx): no free home: 0
    keep = ~Bt & ~dead[..., None]
    np.testing.assert_allclose(got, ref * keep, atol=1e-12)
    # the compiled count reads the same grids
    ers = shipped.ers_at(scene, P) * shipped.cdgt_max_empty
    np.testing.assert_allclose(ers, got.reshape(-1, 17).sum(axis=1), atol=1e-9)


def test_body_section_round_trip_and_bad_values(shipped, tmp_path):
    from ease_of_reach.blocking.directional import DirectionalModel

    p = shipped.save(tmp_path / "m.json")
    d = json.loads(p.read_text())
    assert d["version"] == 2 and d["body"] == {"alternatives": True} and "plateau" not in d
    back = DirectionalModel.load(p)
    assert back.body_check and back.alternatives and back.ring_ is None

    def write(name, d):
        (tmp_path / name).write_text(json.dumps(d))
        return tmp_path / name

    bad = copy.deepcopy(d)
    bad["body"]["alternatives"] = "yes"
    with pytest.raises(ErsError, match=r"bad\.json.*body\.alternatives"):
        DirectionalModel.load(write("bad.json", bad))
    bad["body"] = {}
    with pytest.raises(ErsError, match=r"bad\.json.*body.*alternatives"):
        DirectionalModel.load(write("bad.json", bad))
    # a grasp re-check carries nothing learned
    bad = copy.deepcopy(d)
    bad["plateau"] = learned_twin(shipped).to_dict()["plateau"]
    with pytest.raises(ErsError, match=r"bad\.json.*no learned plateau"):
        DirectionalModel.load(write("bad.json", bad))
    # without a body section, the learned plateau is required
    bad = copy.deepcopy(d)
    bad.pop("body")
    with pytest.raises(ErsError, match=r"bad\.json.*plateau.*required"):
        DirectionalModel.load(write("bad.json", bad))
    # a version-1 file (its learned chances and plateau): loads as the grasp re-check, the chances validated
    # and not read; without "alternative" the other IK branches are not checked
    old = copy.deepcopy(d)
    old.update(version=1, plateau=learned_twin(shipped).to_dict()["plateau"],
               body={"rescue": [0.1] * 17, "alternative": [0.9] * 17})
    m = DirectionalModel.load(write("old.json", old))
    assert m.body_check and m.alternatives and m.ring_ is None
    old["body"] = {"rescue": [0.1] * 17}
    m = DirectionalModel.load(write("old.json", old))
    assert m.body_check and not m.alternatives
    old["body"]["rescue"] = [0.1] * 5
    with pytest.raises(ErsError, match=r"old\.json.*body.*rescue.*17"):
        DirectionalModel.load(write("old.json", old))
    old["body"] = {"rescue": [0.1] * 17, "alternative": [0.5] * 16 + [1.5]}
    with pytest.raises(ErsError, match=r"old\.json.*body.*alternative"):
        DirectionalModel.load(write("old.json", old))
    old.pop("body")  # a version-1 file without the body check: its learned parts
    assert not DirectionalModel.load(write("old.json", old)).body_check


def test_free_approaches_are_the_grasps_the_engine_would_plan_for(small_empty_scene):
    """Each returned grasp starts at a collision-free pre-grasp and its approach is free; the top grasp
    has one per roll at most, a side direction one; the first is the cached record's when planning took
    the first branch."""
    from conftest import FAST
    from ease_of_reach.exact import CellEvaluator

    ev = CellEvaluator(small_empty_scene, FAST)
    try:
        x, y = small_empty_scene.grid_xy()
        p = ev.base_world(x[0], y[1])  # 0.3 m from the cup
        top = ev.free_approaches(p, 16)
        side = ev.free_approaches(p, 0)
        assert 1 <= len(top) <= len(ev.rolls) and len(side) <= 1
        for configs in top + side:
            assert not ev.checker.in_collision(configs[0]) and ev.approach_free(configs)
        rec = {r.direction: r for r in ev.evaluate(0, 1, p, 0)}[16]
        assert rec.status == 0 and any(np.array_equal(rec.approach, c) for c in top)
    finally:
        ev.close()


@pytest.mark.parametrize("arm", ["jaco", "panda"])
def test_shipped_rolls_are_the_current_engines(arm):
    """The package ships the top grasp's rolls of each shipped model's default grid under the current
    empty-map key (a stale file would never be read), and they are what the engine computes now."""
    from pathlib import Path

    from ease_of_reach.blocking.body import compute_top_rolls, rolls_file_name, top_roll_grasps
    from ease_of_reach.exact import ExactOptions, empty_key, find_empty, packaged_empty_dir
    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene().with_arm(arm).empty()
    opts = ExactOptions()
    assert (Path(str(packaged_empty_dir())) / rolls_file_name(empty_key(sc, opts, 0))).is_file()
    recs = find_empty(sc, opts, 0)
    shipped = top_roll_grasps(sc, opts, recs)
    cells = sorted({(iy, ix) for (_, iy, ix) in shipped})[::25]  # a few cells, computed afresh
    fresh, _ = compute_top_rolls(sc, opts, cells)
    for (iy, ix) in cells:
        got = [c for cell, c in fresh if cell == (iy, ix)]
        assert len(got) == len(shipped[(16, iy, ix)])
        for a, b in zip(got, shipped[(16, iy, ix)]):  # the same configurations, to rounding (the Panda's IK
            # arithmetic differs by ~4e-15 rad from one machine to another, the same pinned packages)
            np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)


def test_an_obstacle_over_the_training_cups_place_is_checked_not_refused(small_bodies):
    """The check places each obstacle around a cup at the origin; a valid scene's obstacle may stand where
    the training cup would (beside a thinner target, a point cloud's box around the cup): checked, not
    refused as a scene that overlaps its target."""
    from ease_of_reach.scene import BoxObstacle

    o = BoxObstacle(shape="box", position=(0.03, 0.0), size=(0.04, 0.04, 0.1))
    assert small_bodies.blocked(o).dtype == bool


@pytest.fixture(scope="module")
def small_alternatives(small_empty, small_empty_scene):
    from conftest import FAST
    from ease_of_reach.blocking.body import compute_alternatives

    rows, _ = compute_alternatives(small_empty_scene, FAST, _records(small_empty))
    out: dict = {}
    for key, configs in rows:
        out.setdefault(key, []).append(configs)
    return out


def test_all_branches_hold_the_first_and_pass_the_engines_checks(small_empty_scene):
    from conftest import FAST
    from ease_of_reach.exact import CellEvaluator

    ev = CellEvaluator(small_empty_scene, FAST)
    try:
        x, y = small_empty_scene.grid_xy()
        p = ev.base_world(x[0], y[1])
        more = 0
        for k in (0, 3, 5, 16):
            first = ev.free_approaches(p, k)
            every = ev.free_approaches(p, k, all_branches=True)
            assert len(every) >= len(first)
            for c in first:  # the first branch of each column is among them
                assert any(np.array_equal(c, e) for e in every)
            for c in every:
                assert not ev.checker.in_collision(c[0]) and ev.approach_free(c)
            more += len(every) - len(first)
        assert more > 0  # the arm has other branches there
    finally:
        ev.close()


@pytest.mark.parametrize("within", [0.5, 2.0])
def test_near_copies_left_out_before_their_approach_is_checked(small_empty_scene, within):
    """``free_approaches_of(..., within=w)``, which skips a near copy's approach check, gives what checking
    every branch and then dropping the near copies of the known grasps and of those kept before gives
    (``_alternatives_of_cell``'s rule), in the same order; a wide ``w`` makes near copies of the JACO's
    distinct branches, so that some are skipped."""
    from conftest import FAST
    from ease_of_reach.exact import CellEvaluator

    ev = CellEvaluator(small_empty_scene, FAST)
    try:
        x, y = small_empty_scene.grid_xy()
        p = ev.base_world(x[0], y[1])
        ks = [0, 3, 5, 16]
        known = [ev.free_approaches(p, k)[:1] for k in ks]
        every = ev.free_approaches_of(p, ks, all_branches=True, known=known)
        skipped = ev.free_approaches_of(p, ks, all_branches=True, known=known, within=within)
        dropped = 0
        for found, kn, got in zip(every, known, skipped):
            kept, want = list(kn), []
            for c in found:
                if not any(len(k) == len(c) and np.abs(k - c).max() <= within for k in kept):
                    want.append(c)
                    kept.append(c)
            dropped += len(found) - len(want)
            assert len(got) == len(want) and all(np.array_equal(a, b) for a, b in zip(got, want))
        assert dropped > 0 or within < 1.0
    finally:
        ev.close()


def test_masks_check_the_alternatives_of_the_blocked_pairs_with_coal(small_empty, small_empty_scene,
                                                                    small_obstacle_scene, small_alternatives):
    """``first`` is the first tier's mask; a pair of it is in ``every`` exactly when coal finds each of its
    alternatives in collision with some obstacle; the answer does not depend on the obstacles' order."""
    from ease_of_reach.arm.collision import CollisionChecker, env_objects

    sc = small_empty_scene
    x, y = small_empty.map.x, small_empty.map.y
    recs = _records(small_empty)
    b = GraspBodies(sc.arm.name, recs, x, y, tuple(sc.target.position), sc.base_height, sc.table.height, 0.01,
                    alternatives=small_alternatives)
    assert b.alternatives is not None and len(b.alternatives.group) == sum(map(len, small_alternatives.values()))
    obs = small_obstacle_scene
    cup = tuple(obs.target.position)
    first, every = b.masks(obs.obstacles, cup)
    E = np.zeros(len(b.group), dtype=bool)
    for o in obs.obstacles:
        E |= b.blocked(o, cup)
    np.testing.assert_array_equal(first, b.mask(E))
    assert not (every & ~first).any()
    objs = [o for o in env_objects(obs, 0.01) if o.kind == "obstacle"]
    cc = CollisionChecker(b.arm, objs, self_collision=False)
    checked = 0
    for k, iy, ix in zip(*np.nonzero(first)):
        alts = small_alternatives.get((int(k), int(iy), int(ix)), [])
        cc.set_base(np.array([x[ix], y[iy], sc.base_height]))
        want = all(any(cc.in_collision(q) for q in configs) for configs in alts)
        assert every[k, iy, ix] == want
        checked += len(alts)
    assert checked > 0
    f2, e2 = b.masks(list(reversed(obs.obstacles)), cup)
    np.testing.assert_array_equal(f2, first)
    np.testing.assert_array_equal(e2, every)
    # without alternatives the two masks are one
    f3, e3 = small_bodies_of(small_empty, sc).masks(obs.obstacles, cup)
    np.testing.assert_array_equal(f3, first)
    np.testing.assert_array_equal(e3, first)


def small_bodies_of(small_empty, sc):
    return GraspBodies(sc.arm.name, _records(small_empty), small_empty.map.x, small_empty.map.y,
                       tuple(sc.target.position), sc.base_height, sc.table.height, 0.01)


def test_alternatives_are_computed_once_and_read_back(small_empty, small_empty_scene, tmp_path, monkeypatch):
    from conftest import FAST
    from ease_of_reach.blocking import body
    from ease_of_reach.exact import empty_key

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    recs = _records(small_empty)
    got = body.alternative_grasps(small_empty_scene, FAST, recs)
    f = tmp_path / body.branches_file_name(empty_key(small_empty_scene, FAST, 0))
    assert f.is_file() and got
    with np.load(f, allow_pickle=False) as z:  # no objects
        assert z["pair"].shape[1] == 3 and z["q"].dtype == np.float64
    calls = []
    monkeypatch.setattr(body, "compute_alternatives", lambda *a, **k: calls.append(1))
    back = body.alternative_grasps(small_empty_scene, FAST, recs)
    assert not calls and back.keys() == got.keys()
    for key in got:
        assert len(back[key]) == len(got[key])
        for a, c in zip(back[key], got[key]):
            np.testing.assert_array_equal(a, c)


def test_the_second_tier_keeps_one_of_near_copies_in_the_engines_order():
    """Of a cell's free approaches, those within ``BRANCH_TOLERANCE`` (rad, the largest |dq| over joints and
    steps) of a known grasp or of one kept before are dropped (a searched joint's neighbouring values),
    the others kept in the engine's order; approaches of another length are never compared."""
    from ease_of_reach.blocking.body import BRANCH_TOLERANCE, _alternatives_of_cell

    tol = BRANCH_TOLERANCE
    known = np.zeros((3, 7))
    a = np.full((3, 7), 2.0)
    offered = [known + 0.9 * tol,  # a near copy of the known grasp
               a, a + 0.5 * tol,  # a distinct one, then its near copy
               a + np.eye(3, 7) * 1.5 * tol,  # one joint at one step beyond the tolerance: distinct
               np.zeros((2, 7))]  # a shorter approach: kept

    class Ev:
        def free_approaches_of(self, p, directions, all_branches=False, known=None, within=None):
            assert all_branches and directions == [3] and within == tol
            # the engine leaves out only the known grasps themselves
            return [[c for c in offered if not any(c.shape == k.shape and np.array_equal(c, k) for k in known[0])]]

    rows = _alternatives_of_cell(Ev(), (4, 5, [0.0, 0.0, 0.0], [(3, [known])]))
    assert [k for k, _ in rows] == [(3, 4, 5)] * 3
    for (_, got), want in zip(rows, (offered[1], offered[3], offered[4])):
        assert got is want


@pytest.mark.parametrize("arm", ["jaco", "panda"])
def test_shipped_branches_hold_no_near_copies(arm):
    """No two of one (cell, direction)'s shipped alternatives lie within ``BRANCH_TOLERANCE`` of each other;
    the JACO's distinct branches are all kept (its file has the count it had before the tolerance)."""
    from ease_of_reach.blocking.body import BRANCH_TOLERANCE, alternative_grasps
    from ease_of_reach.exact import ExactOptions, find_empty
    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene().with_arm(arm).empty()
    got = alternative_grasps(sc, ExactOptions(), find_empty(sc, ExactOptions(), 0))
    for configs in list(got.values())[::7]:
        for i, c in enumerate(configs):
            assert all(len(d) != len(c) or np.abs(d - c).max() > BRANCH_TOLERANCE for d in configs[:i])
    if arm == "jaco":
        assert sum(len(v) for v in got.values()) == 9699


@pytest.mark.parametrize("arm,workers", [("jaco", 1), ("panda", 2)])
def test_shipped_branches_are_the_current_engines(arm, workers):
    """The package ships the other IK branches of each shipped model's default grid under the current
    empty-map key, and they are what the engine computes now (a few cells afresh; in this process, or
    on two worker processes: the same rows in the same order)."""
    from pathlib import Path

    from ease_of_reach.blocking.body import alternative_grasps, branches_file_name, compute_alternatives, top_roll_grasps
    from ease_of_reach.exact import ExactOptions, empty_key, find_empty, packaged_empty_dir
    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene().with_arm(arm).empty()
    opts = ExactOptions()
    assert (Path(str(packaged_empty_dir())) / branches_file_name(empty_key(sc, opts, 0))).is_file()
    recs = find_empty(sc, opts, 0)
    shipped = alternative_grasps(sc, opts, recs)
    cells = sorted({(iy, ix) for (_, iy, ix) in shipped})[::40]
    fresh, _ = compute_alternatives(sc, opts, recs, top_roll_grasps(sc, opts, recs), cells=cells, workers=workers)
    assert [(k[1], k[2]) for k, _ in fresh] == sorted((k[1], k[2]) for k, _ in fresh)  # (iy, ix) order
    got: dict = {}
    for key, configs in fresh:
        got.setdefault(key, []).append(configs)
    assert got and set(got) == {k for k in shipped if (k[1], k[2]) in set(cells)}
    for key, configs in got.items():
        assert len(configs) == len(shipped[key])
        for a, b in zip(configs, shipped[key]):
            np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)


def test_the_grasp_files_bars_are_drawn_on_a_terminal_only(small_empty, small_empty_scene, capsys, monkeypatch):
    """The rolls' and the other IK branches' bars (``progress``) go to a terminal, not to a pipe or a log
    file (docs/ARMS.md: on a pipe the line said before the work only); on a terminal they are drawn."""
    import sys

    from conftest import FAST
    from ease_of_reach.blocking import body
    from ease_of_reach.exact.records import OK

    recs = _records(small_empty)
    top = [(iy, ix) for (ix, iy), rows in sorted(recs.items()) if rows[16].status == OK][:2]
    cells = sorted({(iy, ix) for (ix, iy) in recs})[:2]
    assert top and cells
    body.compute_top_rolls(small_empty_scene, FAST, top, progress=True)
    body.compute_alternatives(small_empty_scene, FAST, recs, cells=cells, progress=True)
    err = capsys.readouterr().err
    assert "rolls, the homes" not in err and "other IK branches" not in err, err
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True, raising=False)
    body.compute_alternatives(small_empty_scene, FAST, recs, cells=cells, progress=True)
    assert "other IK branches" in capsys.readouterr().err


def test_rolls_and_homes_in_one_pass_on_two_processes_are_the_same(monkeypatch):
    """The rolls and the home branches computed together on two worker processes (as a new empty map's
    are) are the rows of the two computed apart in this process, in the same order, bit for bit."""
    from ease_of_reach.blocking import body
    from ease_of_reach.exact import ExactOptions, find_empty
    from ease_of_reach.exact.records import OK
    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene().empty()
    opts = ExactOptions()
    recs = find_empty(sc, opts, 0)
    top = [(iy, ix) for (ix, iy), rows in sorted(recs.items()) if rows[16].status == OK][::60]
    homes = body._home_cells(recs)[::70]
    monkeypatch.setattr(body, "PARALLEL_CELLS", 1)  # a few cells, on the processes all the same
    rolls2, homes2, _ = body._rolls_and_homes(sc, opts, top, homes, workers=2)
    rolls1, _ = body.compute_top_rolls(sc, opts, top)
    homes1, _ = body.compute_homes(sc, opts, {(ix, iy): recs[(ix, iy)] for iy, ix in homes})
    assert rolls1 and homes1
    for one, two in ((rolls1, rolls2), (homes1, homes2)):
        assert [k for k, _ in one] == [k for k, _ in two]
        for (_, a), (_, b) in zip(one, two):
            np.testing.assert_array_equal(a, b)


def test_a_cell_is_0_where_the_obstacles_meet_every_home_branch(small_empty, small_empty_scene):
    """``homeless`` is the cells whose every free home branch some obstacle collides with (coal's verdict),
    and the engine makes every direction there ``in_collision`` (it has nowhere to start a path from)."""
    from conftest import FAST
    from ease_of_reach.arm.collision import CollisionChecker, env_objects
    from ease_of_reach.blocking.body import compute_homes
    from ease_of_reach.exact import CellEvaluator
    from ease_of_reach.exact.records import OK

    sc = small_empty_scene
    recs = _records(small_empty)
    rows, _ = compute_homes(sc, FAST, recs)
    homes: dict = {}
    for k, q in rows:
        homes.setdefault(k, []).append(q)
    assert homes and all(len(v) >= 1 for v in homes.values())
    x, y = small_empty.map.x, small_empty.map.y
    b = GraspBodies(sc.arm.name, recs, x, y, tuple(sc.target.position), sc.base_height, sc.table.height, 0.01,
                    homes=homes)
    # a box around the home's hand (every branch puts the hand there) meets every home branch of its cell
    h = b.homes
    (iy, ix) = map(int, h.cells[0])
    hand = h.centres[0][b.cover.joint == b.cover.joint.max()].mean(axis=0) + np.array(tuple(sc.target.position) + (0.0,))
    o = obstacle({"shape": "box", "position": [float(hand[0]), float(hand[1])], "size": [0.06, 0.06, float(hand[2]) + 0.05]})
    scene = make_scene([o.model_dump()])
    cup = tuple(scene.target.position)
    dead = b.homeless(scene.obstacles, cup)
    objs = [obj for obj in env_objects(scene, 0.01) if obj.kind == "obstacle"]
    cc = CollisionChecker(b.arm, objs, self_collision=False)
    for (jy, jx), qs in homes.items():
        cc.set_base(np.array([x[jx], y[jy], sc.base_height]))
        assert dead[jy, jx] == all(cc.in_collision(q[0]) for q in qs)
    far = obstacle({"shape": "box", "position": [5.0, 5.0], "size": [0.1, 0.1, 0.1]})
    assert not b.homeless([far], cup).any()
    assert dead[iy, ix]
    ev = CellEvaluator(scene, FAST)  # the engine agrees: no home there, nothing ok
    try:
        p = np.array([x[ix], y[iy], sc.base_height])
        assert ev.home(p) is None
        assert not any(r.status == OK for r in ev.evaluate(ix, iy, p, 0))
    finally:
        ev.close()


@pytest.mark.parametrize("arm", ["jaco", "panda"])
def test_shipped_homes_are_the_current_engines(arm):
    """The package ships the home branches of each shipped model's default grid under the current
    empty-map key, and they are what the engine computes now."""
    from pathlib import Path

    from ease_of_reach.blocking.body import compute_homes, home_grasps, homes_file_name
    from ease_of_reach.exact import ExactOptions, empty_key, find_empty, packaged_empty_dir

    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene().with_arm(arm).empty()
    opts = ExactOptions()
    assert (Path(str(packaged_empty_dir())) / homes_file_name(empty_key(sc, opts, 0))).is_file()
    recs = find_empty(sc, opts, 0)
    shipped = home_grasps(sc, opts, recs)
    cells = sorted(shipped)[::30]
    fresh, _ = compute_homes(sc, opts, {(ix, iy): recs[(ix, iy)] for iy, ix in cells})
    got: dict = {}
    for key, q in fresh:
        got.setdefault(key, []).append(q)
    assert set(got) == set(cells)
    for key, qs in got.items():
        assert len(qs) == len(shipped[key])
        for a, b in zip(qs, shipped[key]):
            np.testing.assert_allclose(a, b, rtol=0.0, atol=1e-9)


def test_two_threads_on_one_model_get_the_verdicts_of_one():
    """The viewer's thread and the caller's may share a model: the obstacles' cache entries, the
    alternatives' placement and the sphere buffer are shared, so the checks are serialised (a review found
    thousands of wrong verdicts without it)."""
    import threading

    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    model = load_model()
    rng = np.random.default_rng(3)
    boxes = [obstacle({"shape": "box", "position": [float(a), float(b)], "size": [0.1, 0.1, 0.25]})
             for a, b in rng.uniform(-0.5, 0.5, size=(24, 2)) if np.hypot(a, b) > 0.12]
    shared = body_of(model, True)
    got: dict = {}

    def run(k):
        got[k] = [shared.masks([o]) for o in boxes[k::2]]

    threads = [threading.Thread(target=run, args=(k,)) for k in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    alone = body_of(model, True)  # a fresh one, one obstacle after the other
    for k in (0, 1):
        for o, (first, every) in zip(boxes[k::2], got[k]):
            f, e = alone.masks([o])
            np.testing.assert_array_equal(first, f)
            np.testing.assert_array_equal(every, e)


def test_sphere_boxes_compiled_and_numpy_agree(monkeypatch):
    """The configurations' boxes: the compiled kernel gives the NumPy loop's numbers exactly."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.recheck import boxes

    rng = np.random.default_rng(4)
    C, r = rng.normal(size=(500, 44, 3)), rng.uniform(0.01, 0.1, 44)
    got = boxes(C, r)
    monkeypatch.setattr(kernels, "sphere_boxes", lambda C, r: None)
    want = boxes(C, r)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])
    assert (want[0] <= C.min(axis=1)).all() and (want[1] >= C.max(axis=1)).all()
    assert boxes(C[:0], r)[0].shape == (0, 3)


def test_spheres_tested_in_place_are_those_tested_gathered():
    """The body check's sphere test reads the rows' centres where they are (kernels.scene_hit_rows): the
    same verdicts as the test of the gathered copy, for rows in any order and repeated; a row outside the
    array is an error, not a read beyond it."""
    import pinocchio as pin

    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.collision import env_objects
    from ease_of_reach.arm.model import shared_arm
    from ease_of_reach.arm.spheres import SphereCover, SphereScene
    from ease_of_reach.scene import load_default_scene

    arm = shared_arm(None)
    cover = SphereCover.from_arm(arm)
    scene = load_default_scene()
    objects = env_objects(scene, 0.01)
    spheres = SphereScene.from_objects(objects, pin.SE3(np.eye(3), np.array([0.3, -0.4, scene.table.height])),
                                       cover.joint)
    rng = np.random.default_rng(5)
    C = cover.centres(rng.uniform(arm.lower, arm.upper, (400, arm.model.nq)))
    rows = rng.integers(0, len(C), 600)
    got = kernels.scene_hit_rows(spheres.consts, cover.consts, C, rows, cover.radius)
    want = kernels.scene_hit(spheres.consts, cover.consts, C[rows], cover.radius)
    assert np.array_equal(got, want) and 0 < want.sum() < len(rows)
    with pytest.raises(IndexError):
        kernels.scene_hit_rows(spheres.consts, cover.consts, C, np.array([len(C)]), cover.radius)


def _random_obstacles(rng, n: int, distance: tuple, size_hi: tuple, cylinders: bool = False) -> list:
    """``n`` obstacles around the cup at ``distance`` (lo, hi) m: boxes of sizes up to ``size_hi`` (m), every
    other one a cylinder with ``cylinders``."""
    out = []
    for k in range(n):
        a, d = rng.uniform(0, 2 * np.pi), rng.uniform(*distance)
        pos = [float(d * np.cos(a)), float(d * np.sin(a))]
        if cylinders and k % 2:
            out.append(obstacle({"shape": "cylinder", "position": pos, "radius": float(rng.uniform(0.02, 0.06)),
                                 "height": float(rng.uniform(0.08, 0.3))}))
        else:
            out.append(obstacle({"shape": "box", "position": pos, "yaw": float(rng.uniform(0, np.pi)),
                                 "size": [float(v) for v in rng.uniform([0.04, 0.04, 0.08], size_hi)]}))
    return out


def test_the_one_pass_kernel_gives_the_three_tests_verdicts(monkeypatch):
    """The compiled pass (kernels.body_codes: boxes, spheres and hulls' bounds in one loop, a grasp left
    at its first sure collision) gives every tier the verdicts of the three tests run one after the
    other: the same masks and homeless cells, one obstacle at a time and a scene's worth at once."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    model = load_model()
    obs = _random_obstacles(np.random.default_rng(11), 10, (0.12, 0.6), (0.2, 0.2, 0.35), cylinders=True)

    def answers(bodies):
        return ([bodies.masks([o]) + (bodies.homeless([o]),) for o in obs]
                + [bodies.masks(obs) + (bodies.homeless(obs),)])

    fast = answers(body_of(model, True))
    monkeypatch.setattr(kernels, "body_codes", lambda *a, **k: None)
    slow = answers(body_of(model, True))
    blocked = 0
    for f, s in zip(fast, slow):
        for a, b in zip(f, s):
            np.testing.assert_array_equal(a, b)
        blocked += int(f[0].sum())
    assert blocked > 0 and fast[-1][1].sum() < fast[-1][0].sum()  # obstacles block, alternatives rescue some


def test_the_masks_are_those_of_every_grasp_against_every_obstacle():
    """Whatever order the tiers check the obstacles in (the nearest first; each alternative first against
    the obstacles that block its pair's first-tier grasps) and whatever each pass carries from one
    configuration to the next (the hulls' separating hints, GJK's last direction, the joint placements
    computed once), a scene's masks are those of every grasp checked against every obstacle alone: a
    pair is blocked where every one of its grasps is, by some obstacle."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    model = load_model()
    obs = _random_obstacles(np.random.default_rng(5), 5, (0.1, 0.45), (0.2, 0.2, 0.3), cylinders=True)
    first, every = body_of(model, True).masks(obs)
    fresh = body_of(model, True)
    alt = fresh.alternatives
    E = np.zeros(len(fresh.group), dtype=bool)
    for o in obs:
        E |= fresh.blocked(o)
    full = np.bincount(fresh.group[E], minlength=len(fresh.pairs)) == fresh.n_grasps
    np.testing.assert_array_equal(first, fresh._grid(full))
    cand = np.flatnonzero(full[alt.group])  # the alternatives of the blocked pairs, each against every obstacle
    A = np.zeros(len(alt.group), dtype=bool)
    for o in obs:
        A[cand] |= alt.hits(fresh._relative(o, (0.0, 0.0)), cand)
    lost = full & (np.bincount(alt.group[A], minlength=len(fresh.pairs)) == alt.n_grasps)
    np.testing.assert_array_equal(every, fresh._grid(lost))
    assert every.sum() < first.sum()  # the alternatives rescue some


def test_the_cached_joint_placements_give_the_computed_ones_verdicts():
    """The compiled pass reading each configuration's joint placements (``Motions.placements``, computed
    once per grasp file) gives the verdicts, and the hulls that showed them, of computing them."""
    import dataclasses

    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    b = body_of(load_model(), True)
    m = b.motions
    assert m.placements is not None
    rows = np.arange(len(m.q))
    hits = 0
    for o in _random_obstacles(np.random.default_rng(9), 6, (0.15, 0.5), (0.2, 0.2, 0.3), cylinders=True):
        p = b._probe(b._relative(o, (0.0, 0.0)))
        h1, h2 = (np.full(len(b.group), -1, dtype=np.int64) for _ in range(2))
        got = b.recheck.configurations_hit(p, m, rows, h1)
        want = b.recheck.configurations_hit(p, dataclasses.replace(m, placements=None), rows, h2)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(h1, h2)
        hits += int(got.sum())
    assert hits > 0


def test_the_alternatives_kept_joint_placements_give_the_computed_ones_verdicts():
    """The second tier's joint placements, kept as its grasps are placed (``_Alternatives.centres``), are
    those of :func:`~ease_of_reach.arm.kernels.joint_placements`, and the compiled pass reading them gives
    the verdicts of computing them at every check."""
    import dataclasses

    from ease_of_reach.arm import kernels
    from ease_of_reach.arm.recheck import Motions
    from ease_of_reach.blocking.body import _runs
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    b = body_of(load_model(), True)
    alt = b.alternatives
    grasps = np.arange(0, len(alt.group), 7)  # every seventh alternative placed
    m = alt.motions(grasps)
    rows = alt.slots(grasps)
    np.testing.assert_array_equal(m.q[rows], alt.q[_runs(alt.start[grasps], alt.count[grasps])])
    np.testing.assert_array_equal(m.placements[rows], kernels.joint_placements(b.cover.consts, m.q[rows]))
    hits = 0
    for o in _random_obstacles(np.random.default_rng(13), 5, (0.12, 0.5), (0.2, 0.2, 0.3), cylinders=True):
        p = b._probe(b._relative(o, (0.0, 0.0)))
        got = b.recheck.configurations_hit(p, m, rows)
        want = b.recheck.configurations_hit(p, dataclasses.replace(m, placements=None), rows)
        np.testing.assert_array_equal(got, want)
        hits += int(got.sum())
    assert hits > 0


def test_an_obstacles_constants_give_the_verdicts_of_its_arrays():
    """:func:`~ease_of_reach.arm.kernels.body_codes` given an obstacle's constants made once
    (:func:`~ease_of_reach.arm.kernels.obstacle_consts`, what a probe passes) gives the verdicts and the
    undecided rows of its box and primitive passed as arrays; rows or grasps out of range are refused."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    b = body_of(load_model(), True)
    m, rc = b.motions, b.recheck
    rows = np.arange(len(m.q))
    seen = 0
    for o in _random_obstacles(np.random.default_rng(17), 4, (0.12, 0.5), (0.2, 0.2, 0.3), cylinders=True):
        p = b._probe(b._relative(o, (0.0, 0.0)))
        args = (rc.cover.consts, rc.hull_bounds.consts, p.spheres.consts, m.q, rows, m.owner, m.base, m.z)
        kw = dict(C=m.C, lo=m.lo, hi=m.hi, hull_group=rc.hull_group, solid=rc.hull_bounds.solid_consts,
                  placements=m.placements)
        a = kernels.body_codes(*args, (p.lo, p.hi), p.prim, len(m), **kw)
        c = kernels.body_codes(*args, None, kernels.obstacle_consts((p.lo, p.hi), p.prim), len(m), **kw)
        np.testing.assert_array_equal(a[0], c[0])
        np.testing.assert_array_equal(a[1], c[1])
        seen += int(a[0].sum())
    assert seen > 0
    ob = p.body_obstacle
    for bad in ([len(m.q)], [0, -1]):  # checked row by row in the pass: past the end, or negative
        with pytest.raises(IndexError):
            kernels.body_codes(*args[:4], np.array(bad), *args[5:], None, ob, len(m), **kw)
    with pytest.raises(IndexError):  # grasps beyond ``n``: the owners' kept range does not hide them
        kernels.body_codes(*args, None, ob, int(m.owner[-1]), **kw)


def test_the_alternatives_read_from_the_hand_are_the_checked_ones(monkeypatch):
    """Alternatives whose hand takes a blocked first-tier grasp's poses inherit the obstacle that a hand
    hull surely meets (GraspBodies._hand_verdicts): the masks are those of checking every alternative,
    and the hand decides some of them."""
    from ease_of_reach.arm import kernels
    from ease_of_reach.blocking.body import GraspBodies
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    model = load_model()
    rng = np.random.default_rng(3)
    scenes = [_random_obstacles(rng, 6, (0.1, 0.35), (0.15, 0.15, 0.3)) for _ in range(3)]
    read = []
    original = GraspBodies._hand_verdicts

    def counting(self, entries, cand):
        before = sum(int(e[1][cand].sum()) for e in entries)
        original(self, entries, cand)
        read.append(sum(int(e[1][cand].sum()) for e in entries) - before)

    monkeypatch.setattr(GraspBodies, "_hand_verdicts", counting)
    fast = [body_of(model, True).masks(obs) for obs in scenes]
    monkeypatch.setattr(GraspBodies, "_hand_verdicts", lambda self, entries, cand: None)
    slow = [body_of(model, True).masks(obs) for obs in scenes]
    for f, s in zip(fast, slow):
        for a, b in zip(f, s):
            np.testing.assert_array_equal(a, b)
    assert sum(read) > 0 and any(f[0].sum() > f[1].sum() for f in fast)

def test_the_twins_are_found_on_the_hands_spheres_alone():
    """An alternative's twin (``_Alternatives.twins``: the first-tier grasp of its pair whose hand poses it
    takes, step for step) is found from its hand's spheres placed a chunk at a time, not kept: they are the
    numbers its whole placement gives, the twins are those of comparing the whole placements, and no
    alternative is placed for it (only the checks place them)."""
    from ease_of_reach.blocking.directional import body_of
    from ease_of_reach.estimate import load_model

    b = body_of(load_model(), True)
    alt = b.alternatives
    hand = b._hand_spheres
    assert len(hand) >= 3
    grasps = np.arange(len(alt.group))
    got = alt.twins(grasps)
    assert not alt.placed.any()  # nothing placed to find them
    assert (got >= 0).sum() > len(got) // 4
    some = np.arange(0, len(alt.group), 5)
    C, at = alt._hand_centres(some, hand)
    whole = np.zeros((len(alt.q), len(b.cover.radius), 3))
    rows = alt.rows(some)
    whole[rows] = alt.centres(some)  # the whole placement of those, in the order of their rows
    np.testing.assert_array_equal(C[at[rows]], whole[rows][:, hand])
    # the reference: each alternative against each first-tier grasp of its pair, whole placements compared
    first_rows = np.searchsorted(b.owner, np.arange(len(b.group)))
    count = np.bincount(b.owner, minlength=len(b.group))
    for a in some[:400]:
        want = -1
        for e in np.flatnonzero(b.group == alt.group[a]):
            if count[e] != alt.count[a]:
                continue
            mine = whole[alt.start[a]:alt.start[a] + alt.count[a]][:, hand]
            theirs = b.centres[first_rows[e]:first_rows[e] + count[e]][:, hand]
            if np.abs(mine - theirs).max() < 1e-9:
                want = e
                break
        assert got[a] == want


def test_the_path_option_blocks_what_the_approach_does_and_more(small_empty, small_empty_scene, small_obstacle_scene):
    """With the re-check's ``path`` option (measured, not the default: docs/BLOCKING.md) a cached grasp is
    blocked where its approach is, and also where its path home -> pre-grasp meets the obstacle: the
    exact engine's test of that path (the same motions through arm/recheck, every 0.01 rad)."""
    from ease_of_reach.arm.recheck import Motions, RecheckOptions

    x, y = small_empty.map.x, small_empty.map.y
    sc = small_empty_scene
    opts = RecheckOptions(max_joint_step=0.01, path=True)
    args = (sc.arm.name, _records(small_empty), x, y, tuple(sc.target.position), sc.base_height, sc.table.height, 0.01)
    plain, path = GraspBodies(*args), GraspBodies(*args, recheck=opts)
    cup = tuple(small_obstacle_scene.target.position)
    more = 0
    for o in small_obstacle_scene.obstacles:
        a, b = plain.blocked(o, cup), path.blocked(o, cup)
        assert not (a & ~b).any()
        probe = path._probe(path._relative(o, cup))
        for e in np.flatnonzero(b & ~a).tolist():
            p = dict(path._paths)[e]
            alone = Motions(p, np.zeros(len(p), dtype=np.int64), path.base[e:e + 1], path.base_above_table,
                            np.r_[np.ones(len(p) - 1, dtype=bool), False])
            assert path.recheck.blocked([probe], alone, opts)[0]
            more += 1
    assert more > 0


def test_the_empty_map_and_its_grasp_files_in_one_pass(tmp_path, monkeypatch):
    """``empty_map_with_grasps`` keeps the records the engine's map has and the rows the rolls', homes' and
    other branches' passes of their own give (each cell's grasp files from the worker that evaluated it),
    and computes nothing where the map is cached (four bases 0.35 m from the cup)."""
    from conftest import FAST, make_scene
    from ease_of_reach.blocking.body import (alternative_grasps, compute_alternatives, compute_homes,
                                             compute_top_rolls, empty_map_with_grasps, home_grasps, top_roll_grasps)
    from ease_of_reach.exact import find_empty
    from ease_of_reach.exact.engine import empty_records
    from ease_of_reach.exact.records import OK

    sc = make_scene(grid={"cells": 2, "spacing": 0.5})
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    want, _ = empty_records(sc, FAST, 0, workers=1, use_cache=False)
    top = sorted((iy, ix) for (ix, iy), rows in want.items() for r in rows if r.direction == 16 and r.status == OK)
    rolls, _ = compute_top_rolls(sc, FAST, top)
    first: dict = {}
    for (iy, ix), c in rolls:
        first.setdefault((16, iy, ix), []).append(c)
    homes, _ = compute_homes(sc, FAST, want)
    others, _ = compute_alternatives(sc, FAST, want, first)
    assert rolls and homes and others

    assert empty_map_with_grasps(sc, FAST, alternatives=True, workers=1)
    got = find_empty(sc, FAST, 0)
    assert sorted(got) == sorted(want)
    for cell, rows in want.items():
        for a, b in zip(rows, got[cell]):
            assert (a.direction, a.status) == (b.direction, b.status)
            for u, v in ((a.q, b.q), (a.path, b.path), (a.approach, b.approach)):
                assert (u is None) == (v is None) and (u is None or np.array_equal(u, v))

    def same(rows, read):  # a pass's rows against the file read back, key by key, in order
        out: dict = {}
        for k, c in rows:
            out.setdefault(k, []).append(c)
        assert sorted(out) == sorted(read)
        for k in out:
            assert len(out[k]) == len(read[k]) and all(np.array_equal(a, b) for a, b in zip(out[k], read[k]))

    same([((16, *k), c) for k, c in rolls], top_roll_grasps(sc, FAST, got))
    same(homes, home_grasps(sc, FAST, got))
    same(others, alternative_grasps(sc, FAST, got, first))
    assert not empty_map_with_grasps(sc, FAST, alternatives=True, workers=1)  # cached: nothing computed
