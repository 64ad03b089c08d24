"""The estimate's re-plan (``body.paths``, :mod:`ease_of_reach.blocking.paths`): the exact engine's own
re-check at the pairs the body check counts, and its model-file section."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ease_of_reach.blocking.directional import DirectionalModel
from ease_of_reach.blocking.paths import PathCheck, lost_pairs
from ease_of_reach.errors import ErsError
from ease_of_reach.exact import ExactOptions, compute_exact
from ease_of_reach.exact.records import OK


def _empty_reached(empty) -> tuple:
    """The empty-map key of ``empty`` (a 3 x 3 empty scene) with the engine settings of the shipped model,
    and the (direction, iy, ix) pairs its map reaches."""
    from ease_of_reach.exact.empty import empty_scene_records

    key = (json.dumps(empty.to_dict(), sort_keys=True),
           json.dumps({"padding": 0.01, "standoff": 0.1, "approach_step": 0.01}, sort_keys=True))
    reached = np.zeros((17, 3, 3), dtype=bool)
    for (ix, iy), rows in empty_scene_records(*key, False).items():
        for r in rows:
            reached[r.direction, iy, ix] = r.status == OK
    return key, reached


def test_the_re_plan_loses_what_the_engine_does_not_reach(small_obstacle_scene, monkeypatch, capsys):
    """On the small scene (3 x 3 cells, three obstacles) the pairs :func:`lost_pairs` drops of every pair
    the empty map reaches are exactly those the exact map (default settings, seed 0) does not find
    ``ok``: the same re-check, planner and seeds, whichever other pairs are asked at the cell."""
    from ease_of_reach.exact.empty import empty_scene_for

    scene = small_obstacle_scene
    exact = compute_exact(scene, ExactOptions(), seed=0, workers=1, progress=False)
    status = np.full((17, 3, 3), -1)
    for r in exact.records:
        status[r.direction, r.iy, r.ix] = r.status
    key, reached = _empty_reached(empty_scene_for(scene, scene.grid.cells, scene.grid.spacing))
    want = reached & (status != OK)
    assert want.any() and (reached & (status == OK)).any()  # some pairs lost, some kept: a real test
    capsys.readouterr()
    lost = lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(), workers=1)
    np.testing.assert_array_equal(lost, want)
    said = capsys.readouterr().err  # the wait is said in one line before the planner runs
    assert said.count("\n") == 1 and "re-plans" in said and f"{int(reached.sum())} grasps at {int(reached.any(axis=0).sum())} bases" in said, said
    # asked about one pair alone, the same verdict for it (another seed of a pair is its own)
    d, iy, ix = map(int, np.argwhere(want)[0])
    one = np.zeros_like(reached)
    one[d, iy, ix] = True
    assert lost_pairs(key, scene.obstacles, tuple(scene.target.position), one, PathCheck())[d, iy, ix]
    # the cells shared among two processes: the same answer (the engine's seeds are per cell and direction)
    np.testing.assert_array_equal(lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(),
                                             keep=False, progress=False, workers=2), want)
    # kept in the user cache: a later process plans nothing (here: the engine cannot be run)
    import ease_of_reach.exact.engine as engine

    def no_engine(*a, **k):
        raise AssertionError("planned again")

    monkeypatch.setattr(engine, "run_cells", no_engine)
    capsys.readouterr()
    np.testing.assert_array_equal(lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck()),
                                  want)
    assert "re-plans" not in capsys.readouterr().err  # read back: nothing planned, nothing said
    with pytest.raises(AssertionError, match="planned again"):  # another budget is another answer
        lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(iterations=10))
    # nothing asked, or no obstacle: nothing lost, nothing planned
    assert not lost_pairs(key, scene.obstacles, (0.0, 0.0), np.zeros_like(reached), PathCheck()).any()
    assert not lost_pairs(key, [], (0.0, 0.0), reached, PathCheck()).any()


def test_no_shipped_model_re_plans_and_the_setting_round_trips():
    """No shipped model re-plans (a new scene's estimate would take seconds: docs/ARMS.md); a model
    given the engine's budget keeps it through the file's round trip, and drops it again."""
    from ease_of_reach.estimate import load_model, shipped_model_path

    for arm in ("jaco", "panda", "ur5"):
        assert load_model(shipped_model_path(arm=arm)).paths is None
    ur5 = load_model(shipped_model_path(arm="ur5")).with_paths(PathCheck())
    assert ur5.paths == PathCheck(iterations=1500, seed=0)
    assert DirectionalModel.from_dict(json.loads(json.dumps(ur5.to_dict()))).paths == ur5.paths
    assert ur5.to_dict()["body"]["paths"] == {"iterations": 1500, "seed": 0}
    assert ur5.with_paths(None).paths is None and ur5.with_paths(None).to_dict()["body"] == {"alternatives": True}


def test_the_map_says_whether_the_estimate_re_planned():
    """``map.json``'s ``model`` gives the re-plan's setting where the model has it (the kind is
    ``recheck`` either way), and has no ``paths`` where it has none."""
    from ease_of_reach.estimate import estimate, load_model
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene().empty()  # no obstacle: nothing to re-plan, the setting is recorded all the same
    on = estimate(scene, load_model().with_paths(PathCheck(iterations=300, seed=2)), provenance=True)
    off = estimate(scene, load_model(), provenance=True)
    assert on.meta["model"]["paths"] == {"iterations": 300, "seed": 2} and on.meta["model"]["kind"] == "recheck"
    assert "paths" not in off.meta["model"]
    np.testing.assert_array_equal(on.ers, off.ers)


@pytest.mark.parametrize("paths, field", [({"iterations": 0}, "body.paths.iterations"),
                                          ({"iterations": 1.5}, "body.paths.iterations"),
                                          ({"seed": -1}, "body.paths.seed"),
                                          ({"budget": 10}, "body.paths.budget")])
def test_a_bad_paths_section_is_one_line_naming_the_field(tmp_path, paths, field):
    from ease_of_reach.estimate import shipped_model_path

    d = json.loads(shipped_model_path(arm="ur5").read_text())
    d["body"]["paths"] = paths
    p = tmp_path / "m.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ErsError) as e:
        DirectionalModel.load(p)
    assert str(e.value).startswith(f"{p}: {field}: ") and "\n" not in str(e.value), str(e.value)


def test_path_check_refuses_no_budget():
    with pytest.raises(ValueError, match="iterations"):
        PathCheck(iterations=0)


def test_the_re_plan_checks_a_mesh_as_the_engine_does(tmp_path, monkeypatch):
    """The estimate reads a mesh as its hull's towers, which overlap one another, so a scene of them is
    refused; its re-plan (``lost_pairs``) is handed the scene's own obstacles, the mesh itself, as the
    exact engine checks them; and the re-plan's cached answer is keyed by the mesh file's contents (a new
    scan at the same path plans again)."""
    import trimesh

    import ease_of_reach.blocking.paths as paths
    from ease_of_reach.estimate import estimate, load_model
    from ease_of_reach.scene import scene_from_dict

    from conftest import make_scene

    cone = trimesh.creation.cone(radius=0.06, height=0.2)
    cone.export(tmp_path / "cone.stl")
    mesh = {"shape": "mesh", "file": str(tmp_path / "cone.stl"), "position": [0.16, 0.1]}
    scene = make_scene([mesh])
    assert len(scene.for_estimate().obstacles) > 1  # read as several towers
    seen = []

    def record(empty_key, obstacles, cup_xy, counted, check, **kw):
        seen.append([o.shape for o in obstacles])
        return np.zeros(counted.shape, dtype=bool)

    monkeypatch.setattr(paths, "lost_pairs", record)
    model = load_model().with_paths(PathCheck(iterations=50))
    estimate(scene, model)
    assert seen == [["mesh"]]
    monkeypatch.undo()
    # the engine's re-plan of that mesh, cached; the file rewritten (a new scan): planned again
    from ease_of_reach.exact.empty import empty_scene_for

    key, reached = _empty_reached(empty_scene_for(scene_from_dict({**scene.to_dict(), "obstacles": []}), 3,
                                                  scene.grid.spacing))
    lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(iterations=50), progress=False,
               workers=1)
    import ease_of_reach.exact.engine as engine

    calls = []
    real = engine.run_cells
    monkeypatch.setattr(engine, "run_cells", lambda *a, **k: calls.append(1) or real(*a, **k))
    lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(iterations=50), progress=False,
               workers=1)
    assert calls == []  # the same file: read from the cache
    trimesh.creation.cone(radius=0.05, height=0.2).export(tmp_path / "cone.stl")
    lost_pairs(key, scene.obstacles, tuple(scene.target.position), reached, PathCheck(iterations=50), progress=False,
               workers=1)
    assert calls == [1]  # new contents at the same path: planned again
