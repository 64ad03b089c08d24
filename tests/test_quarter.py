"""One quadrant of an empty scene's map and its quarter turns: the fine map of a scene that looks the
same from every quarter turn about its target costs a quarter of the engine's work."""

from __future__ import annotations

import json

import numpy as np
import pytest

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
    """The fine map from one quadrant (:func:`~ease_of_reach.estimate._quarter_fine`): the engine's map
    of the whole grid in the quadrant computed (x > 0, y > 0), its quarter turns in the three others."""
    from ease_of_reach.estimate import _ok_of, _quarter_fine
    from ease_of_reach.exact.empty import _empty_scene_records, empty_scene_for

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    scene = empty_scene_for(load_default_scene(), 8, 0.14)  # 8 x 8 bases, out to 0.49 m from the cup
    opts = json.dumps({"padding": 0.01, "standoff": 0.1, "approach_step": 0.01}, sort_keys=True)
    q = _quarter_fine(scene, opts, False)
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


def test_turned_obstacles() -> None:
    """A box a quarter turn about the cup: its centre (x, y) -> (-y, x) about the cup, its yaw + π/2; a
    cylinder moves alike and keeps no yaw."""
    from ease_of_reach.blocking.body import TurnedBodies
    from ease_of_reach.scene import BoxObstacle, CylinderObstacle

    box = BoxObstacle(shape="box", position=(1.3, 2.0), size=(0.1, 0.2, 0.3), yaw=0.1)
    cyl = CylinderObstacle(shape="cylinder", position=(1.0, 2.4), radius=0.05, height=0.2)
    b, c = TurnedBodies._turned([box, cyl], (1.0, 2.0), 1)
    np.testing.assert_allclose(b.position, (1.0, 2.3), atol=1e-12)
    assert b.yaw == pytest.approx(0.1 + np.pi / 2) and b.size == box.size
    np.testing.assert_allclose(c.position, (0.6, 2.0), atol=1e-12)
    back = TurnedBodies._turned(TurnedBodies._turned([box], (1.0, 2.0), 1), (1.0, 2.0), -1)[0]
    np.testing.assert_allclose(back.position, box.position, atol=1e-12)


def test_the_quadrants_body_check_is_the_whole_grids(tmp_path, monkeypatch) -> None:
    """:class:`~ease_of_reach.blocking.body.TurnedBodies` of a grid's quadrant gives the masks and the
    homeless cells of the whole grid's :class:`~ease_of_reach.blocking.body.GraspBodies`: exactly on the
    quadrant, and on the others wherever the engine's records turn alike (measured: all 32 benchmark
    scenes of the default cup give the same estimate)."""
    from ease_of_reach.blocking.body import GraspBodies, TurnedBodies, alternative_grasps, home_grasps, top_roll_grasps
    from ease_of_reach.exact.empty import _empty_scene_records, empty_scene_for, quarter_scene
    from ease_of_reach.exact.records import ExactOptions
    from ease_of_reach.scene import BoxObstacle, CylinderObstacle

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    opts = {"padding": 0.01, "standoff": 0.1, "approach_step": 0.01}
    options = ExactOptions(**opts)

    def bodies(scene):
        recs = _empty_scene_records(json.dumps(scene.to_dict(), sort_keys=True), json.dumps(opts, sort_keys=True), False)
        rolls = top_roll_grasps(scene, options, recs)
        x, y = scene.grid_xy()
        return GraspBodies(scene.arm.name, recs, x, y, tuple(scene.target.position), scene.base_height,
                           scene.table.height, 0.01, rolls, alternative_grasps(scene, options, recs, rolls),
                           home_grasps(scene, options, recs))

    whole_scene = empty_scene_for(load_default_scene(), 4, 0.36)  # bases 0.25, 0.57 and 0.76 m from the cup
    whole, turned = bodies(whole_scene), TurnedBodies(bodies(quarter_scene(whole_scene)))
    cup = tuple(whole_scene.target.position)
    rng = np.random.default_rng(3)
    agree, total, blocked = 0, 0, 0
    for _ in range(12):
        obs = []
        for _ in range(3):
            p = (cup[0] + rng.uniform(-0.4, 0.4), cup[1] + rng.uniform(-0.4, 0.4))
            obs.append(BoxObstacle(shape="box", position=p, size=tuple(rng.uniform(0.05, 0.2, 3)), yaw=rng.uniform(0, np.pi))
                       if rng.random() < 0.5 else CylinderObstacle(shape="cylinder", position=p, radius=rng.uniform(0.02, 0.08),
                                                                   height=rng.uniform(0.05, 0.3)))
        for a, b in zip(whole.masks(obs, cup), turned.masks(obs, cup)):
            np.testing.assert_array_equal(a[:, 2:, 2:], b[:, 2:, 2:])
            agree, total, blocked = agree + int((a == b).sum()), total + a.size, blocked + int(a.sum())
        np.testing.assert_array_equal(whole.homeless(obs, cup)[2:, 2:], turned.homeless(obs, cup)[2:, 2:])
    assert blocked > 20  # the obstacles block something
    assert agree >= 0.98 * total
