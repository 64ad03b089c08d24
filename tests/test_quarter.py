"""One quadrant of an empty scene's map and its quarter turns: the fine map of a scene that looks the
same from every quarter turn about its target costs a quarter of the engine's work."""

from __future__ import annotations

import json

import numpy as np

from ease_of_reach.grasps import approach_directions, quarter_turn, quarter_turn_permutation
from ease_of_reach.scene import load_default_scene, scene_from_dict


def test_quarter_turn_moves_bases_and_directions_together() -> None:
    """The permutation turns each approach vector by +π/2 (the top one stays); four turns are none; a
    base's values move to the base turned about the centre, direction by direction."""
    d, perm = approach_directions(), quarter_turn_permutation()
    np.testing.assert_allclose(d[perm][:, :2], np.column_stack([-d[:, 1], d[:, 0]]), atol=1e-12)
    assert perm[16] == 16 and sorted(perm) == list(range(17))
    rng = np.random.default_rng(0)
    ok = rng.integers(0, 2, (17, 6, 6)).astype(float)
    t = ok
    for _ in range(4):
        t = quarter_turn(t)
    np.testing.assert_array_equal(t, ok)
    x = (np.arange(6) - 2.5)  # cell centres (any spacing)
    turned = quarter_turn(ok)
    for k, iy, ix in [(0, 1, 4), (9, 5, 0), (16, 2, 2)]:
        jx, jy = int(np.argmin(np.abs(x + x[iy]))), int(np.argmin(np.abs(x - x[ix])))  # (x, y) -> (-y, x)
        assert turned[perm[k], jy, jx] == ok[k, iy, ix]


def test_which_scenes_turn_alike() -> None:
    """The JACO's shipped map of the default cup equals its quarter turn, cell by cell (a fact of the
    engine the shortcut checks each time); a slab, a box target or a map that does not turn are refused."""
    from ease_of_reach.estimate import load_model, turns_alike
    from ease_of_reach.exact.empty import empty_scene_for

    ok = load_model().empty.ok
    cup = empty_scene_for(load_default_scene(), 20, 0.1)
    assert turns_alike(cup, ok)
    bad = ok.copy()
    bad[3, 4, 5] = 1 - bad[3, 4, 5]
    assert not turns_alike(cup, bad)
    d = cup.to_dict()
    box = scene_from_dict({**d, "target": {"shape": "box", "position": d["target"]["position"], "size": [0.06, 0.06, 0.12]}})
    assert not turns_alike(box, ok)
    slab = load_default_scene().to_dict()
    slab["arm"]["base_height"] = slab["table"]["height"] - 0.1
    slab["table"]["footprint"] = {"center": [0.0, 0.3], "size": [1.0, 0.6], "yaw": 0.0}
    assert not turns_alike(empty_scene_for(scene_from_dict(slab), 20, 0.1), ok)


def test_a_quadrant_turned_is_the_whole_map(tmp_path, monkeypatch) -> None:
    """A map from one quadrant (:func:`~ease_of_reach.exact.empty.quarter_scene`, turned by
    :func:`~ease_of_reach.estimate.turned_quadrant`, as the fine map is made): the engine's map of the
    whole grid in the quadrant computed (x > 0, y > 0), its quarter turns in the three others."""
    from ease_of_reach.estimate import _ok_of, turned_quadrant
    from ease_of_reach.exact.empty import _empty_scene_records, empty_scene_for, quarter_scene

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    scene = empty_scene_for(load_default_scene(), 8, 0.14)  # 8 x 8 bases, out to 0.49 m from the cup
    opts = json.dumps({"padding": 0.01, "standoff": 0.1, "approach_step": 0.01}, sort_keys=True)
    q = turned_quadrant(_ok_of(_empty_scene_records(json.dumps(quarter_scene(scene).to_dict(), sort_keys=True), opts,
                                                    False), 4))
    whole = _ok_of(_empty_scene_records(json.dumps(scene.to_dict(), sort_keys=True), opts, False), 8)
    assert whole.sum() > 20
    np.testing.assert_array_equal(q[:, 4:, 4:], whole[:, 4:, 4:])
    # each other quadrant is the computed one turned: it differs from the whole map exactly where the
    # whole map differs from its own turn (bases near the cup, where the base link's shape shows)
    turned, quadrants = whole, [(slice(4, 8), slice(0, 4)), (slice(0, 4), slice(0, 4)), (slice(0, 4), slice(4, 8))]
    for iy, ix in quadrants:
        turned = quarter_turn(turned)
        np.testing.assert_array_equal(q[:, iy, ix], turned[:, iy, ix])
    assert (q != whole).sum() <= 0.02 * whole.size



def test_the_fine_map_is_computed_on_the_quadrant_where_the_scene_turns_alike() -> None:
    """The estimate and ``ers train`` compute the same scene for a fine map
    (:func:`~ease_of_reach.estimate.fine_map_scene_for`): the default cup's 100 x 100 grid's quadrant,
    50 x 50 cells from 0.01 m beside the cup; a box target's whole grid; the whole grid when asked."""
    from ease_of_reach.estimate import fine_map_scene_for, load_model
    from ease_of_reach.exact.empty import empty_scene_for
    from ease_of_reach.training import fine_map_scene

    model = load_model()
    cup = empty_scene_for(load_default_scene(), 20, 0.1)
    q, turned = fine_map_scene_for(cup, model.empty.ok)
    assert turned and q.grid.cells == 50
    x, y = q.grid_xy()
    assert np.isclose(x.min() - cup.target.position[0], 0.01) and np.isclose(y.min() - cup.target.position[1], 0.01)
    assert fine_map_scene(model, load_default_scene())[0].to_dict() == q.to_dict()  # what train computes
    whole, turned = fine_map_scene_for(cup, model.empty.ok, quarter=False)
    assert not turned and whole.grid.cells == 100
    d = cup.to_dict()
    box = scene_from_dict({**d, "target": {"shape": "box", "position": d["target"]["position"], "size": [0.06, 0.06, 0.12]}})
    assert fine_map_scene_for(box, model.empty.ok)[0].grid.cells == 100


def test_the_empty_map_with_grasps_from_a_quadrant_is_the_engines(tmp_path, monkeypatch) -> None:
    """With ``quarter_turns`` the estimate's empty map and its grasp files (the top grasp's rolls, the
    homes, the other IK branches) are computed on one quadrant and turned where the engine's homes agree:
    the same map, rolls and branches as every cell computed (the homes the same branches, each joint to
    2π), for the JACO, whose first joint turns the arm; the default options' key has no trace of the
    option, and the Panda, whose first joint stops short, is never turned."""
    from ease_of_reach.blocking import body as B
    from ease_of_reach.exact.cache import empty_key, find_empty
    from ease_of_reach.exact.empty import empty_scene_for
    from ease_of_reach.exact.records import OK, ExactOptions

    assert "quarter_turns" not in ExactOptions().to_dict()
    assert ExactOptions.from_dict(ExactOptions(quarter_turns=True).to_dict()).quarter_turns
    assert B.first_joint_turns(None) and not B.first_joint_turns("panda")
    d = load_default_scene().to_dict()
    d.update(obstacles=[], target={"position": [0.0, 0.0], "radius": 0.03, "height": 0.16})
    scene = empty_scene_for(scene_from_dict(d), 8, 0.14)  # 8 x 8 bases, out to 0.49 m from the cup
    assert B.quarter_turnable(scene)
    turned, clipped, add = [], [], B._add_turned

    def counting(recs, *a, **k):  # the cells each quadrant cell gave by its turns
        before, pending = len(recs), a[-1]
        n_pending = len(pending)
        add(recs, *a, **k)
        turned.append(len(recs) - before)
        clipped.append(len(pending) - n_pending)

    monkeypatch.setattr(B, "_add_turned", counting)
    got = {}
    for quarter in (False, True):
        monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / str(quarter)))
        opts = ExactOptions(quarter_turns=quarter)
        assert B.empty_map_with_grasps(scene, opts, True, workers=1)
        key = empty_key(scene, opts, 0)
        recs = find_empty(scene, opts, 0)
        ok = {(ix, iy, r.direction): r.status == OK for (ix, iy), rows in recs.items() for r in rows}
        files = [B._read_grasps(name, key, field) for name, field in ((B.rolls_file_name(key), "cell"),
                                                                      (B.homes_file_name(key), "home"),
                                                                      (B.branches_file_name(key), "pair"))]
        got[quarter] = ok, files
    (ok0, (r0, h0, a0)), (ok1, (r1, h1, a1)) = got[False], got[True]
    assert sum(turned) >= 12  # most of the 48 cells outside the quadrant, the nearest computed
    # some of them where the home's half-turn window meets the first joint's limit (their other IK
    # branches computed there)
    assert 0 < sum(clipped) < sum(turned)
    assert ok0 == ok1 and sum(ok0.values()) > 100
    for whole, turned, two_pi in ((r0, r1, False), (a0, a1, False), (h0, h1, True)):
        assert whole.keys() == turned.keys() and len(whole) > 10
        for k in whole:
            assert len(whole[k]) == len(turned[k])
            for a, b in zip(whole[k], turned[k]):
                diff = np.abs(np.asarray(a) - np.asarray(b))
                if two_pi:  # a home branch's first joint may be the same angle a whole turn away
                    diff = np.minimum(diff, np.abs(diff - 2 * np.pi))
                assert diff.max() < 1e-9
