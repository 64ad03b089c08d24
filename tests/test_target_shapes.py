"""Targets and mounts other than the trained cup on the table plane: box targets, a table slab when the
arm base is below the table top, and the estimate's own exact empty map for them."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import FAST, SEED
from ease_of_reach.errors import ErsError, SceneError
from ease_of_reach.exact import compute_exact
from ease_of_reach.exact.records import IN_COLLISION, OK
from ease_of_reach.scene import load_default_scene, scene_from_dict

FOOTPRINT = {"center": [0.3, 0.0], "size": [0.8, 1.2], "yaw": 0.0}  # x from -0.1 to 0.7: the cup 0.1 m from the edge


def slab_scene(below: float, grid=None, **target):
    return scene_from_dict({"table": {"height": 0.75, "footprint": FOOTPRINT},
                            "target": {"position": [0.0, 0.0], **target},
                            "arm": {"base_height": 0.75 - below},
                            "grid": grid or {"cells": 4, "spacing": 0.2}})


def test_base_below_the_table_needs_a_footprint():
    with pytest.raises(SceneError, match=r"arm\.base_height: the arm base is 0\.1 m below the table top: give table\.footprint"):
        scene_from_dict({"table": {"height": 0.75}, "target": {"position": [0, 0]}, "arm": {"base_height": 0.65}})
    assert not slab_scene(0.0).table_is_slab and slab_scene(0.1).table_is_slab


def test_slab_is_the_footprint_and_its_thickness():
    from ease_of_reach.arm.collision import env_objects

    table = env_objects(slab_scene(0.1), padding=0.01)[0]
    assert table.name == "table_slab"
    assert np.allclose(2 * np.asarray(table.geometry.halfSide), [0.82, 1.22, 0.06])
    assert np.allclose(table.world_T_obj.translation, [0.3, 0.0, 0.73])
    plane = env_objects(slab_scene(0.0), padding=0.01)[0]
    assert plane.name == "table" and 2 * plane.geometry.halfSide[0] > 5  # the paper's infinite plane


def test_bases_under_a_slab_are_in_collision_and_the_others_reach_over_it():
    """Cells at x = 0.1 and 0.3 stand inside the footprint: every direction in_collision; the cells at
    x = -0.3 reach over the table's edge. With the base on the table plane the same cells are free."""
    below = compute_exact(slab_scene(0.1), FAST, seed=SEED, workers=1, use_cache=False)
    plane = compute_exact(slab_scene(0.0), FAST, seed=SEED, workers=1, use_cache=False)
    x = below.map.x
    by_cell = {}
    for r in below.records:
        by_cell.setdefault((r.ix, r.iy), []).append(r.status)
    for (ix, iy), st in by_cell.items():
        if x[ix] > -0.1:
            assert st == [IN_COLLISION] * 17, (ix, iy)
    assert below.map.cdgt[:, x < -0.1].max() > 0
    assert plane.map.cdgt[:, x > 0].max() > 0  # on the plane these bases would be fine


def test_box_target_collides_as_a_box():
    from ease_of_reach.arm.collision import env_objects

    sc = scene_from_dict({"table": {"height": 0.75}, "target": {"shape": "box", "position": [0.1, 0.2],
                                                                 "size": [0.06, 0.08, 0.15], "yaw": 0.4}})
    t = [o for o in env_objects(sc, padding=0.01) if o.kind == "target"][0]
    assert np.allclose(2 * np.asarray(t.geometry.halfSide), [0.08, 0.10, 0.17])
    assert np.allclose(t.world_T_obj.translation, [0.1, 0.2, 0.825])
    assert np.isclose(np.arctan2(t.world_T_obj.rotation[1, 0], t.world_T_obj.rotation[0, 0]), 0.4)


def test_the_estimate_of_another_target_starts_from_its_own_exact_empty_map():
    """With no obstacles the per-direction estimate of a bottle is the bottle's exact empty map, cell by
    cell; not the cup's. The default cup keeps the model's own map (the same object)."""
    from ease_of_reach.estimate import estimate, estimator, own_geometry

    bottle = scene_from_dict({"table": {"height": 0.75}, "target": {"position": [0.0, 0.0], "radius": 0.03,
                                                                     "height": 0.18}})
    assert own_geometry(bottle) == ["target"]
    est = estimate(bottle)
    exact = compute_exact(bottle, workers=2, progress=False)  # the cache the estimate filled: the same records
    np.testing.assert_allclose(est.ers, exact.map.ers, atol=1e-12)
    # its fine map (for readings between the cells) is to be computed on the first of those, not for a map on the cells
    own = estimator(scene=bottle).empty
    assert own.has_fine and own._fine is None
    cup = bottle.model_copy(update={"target": bottle.target.model_copy(update={"radius": 0.04, "height": 0.12})})
    assert own_geometry(cup) == []
    assert estimator(scene=cup) is estimator()
    assert np.abs(estimate(cup).ers - est.ers).max() > 0.05  # the bottle's map is not the cup's


def test_an_unreachable_mount_is_one_error():
    from ease_of_reach.estimate import estimate

    sc = scene_from_dict({"table": {"height": 1.5, "footprint": FOOTPRINT}, "target": {"position": [0.0, 0.0]},
                          "arm": {"base_height": 0.2}})  # 1.36 m below the grasp point: beyond the JACO's reach
    with pytest.raises(ErsError, match=r"arm\.base_height: from no base"):
        estimate(sc)


def test_hand_openings_are_the_gaps_between_the_finger_tips():
    from ease_of_reach.arm.opening import hand_opening

    assert hand_opening("jaco") == pytest.approx(0.122, abs=0.002)
    assert hand_opening("panda") == pytest.approx(0.080, abs=0.002)  # fingers held 4 cm open each
    assert hand_opening("ur5") == pytest.approx(0.055, abs=0.002)  # the plates at +-3 cm, 5 mm thick


def test_target_width_across_the_fingers():
    from ease_of_reach.arm.opening import target_width

    box = scene_from_dict({"table": {"height": 0.75}, "target": {"shape": "box", "position": [0, 0],
                                                                 "size": [0.06, 0.10, 0.15], "yaw": 0.0}}).target
    assert target_width(box, [1.0, 0.0]) == pytest.approx(0.06)
    assert target_width(box, [0.0, 1.0, 0.0]) == pytest.approx(0.10)
    assert target_width(box, [1.0, 1.0]) == pytest.approx(0.16 / np.sqrt(2))
    cup = scene_from_dict({"table": {"height": 0.75}, "target": {"position": [0, 0]}}).target
    assert target_width(cup, [0.3, 0.4]) == pytest.approx(0.08)


def test_a_target_wider_than_the_open_hand_is_one_error():
    from ease_of_reach.arm.opening import check_target_fits

    wide = scene_from_dict({"table": {"height": 0.75}, "target": {"position": [0, 0], "radius": 0.065}})
    with pytest.raises(ErsError, match=r"^s\.yaml: target\.radius: the target is 0\.13 m across .* wider than the jaco arm's open hand \(0\.122 m"):
        check_target_fits(wide, "s.yaml")
    check_target_fits(scene_from_dict({"table": {"height": 0.75}, "target": {"position": [0, 0], "radius": 0.06}}))
    box = scene_from_dict({"table": {"height": 0.75}, "target": {"shape": "box", "position": [0, 0],
                                                                 "size": [0.20, 0.10, 0.1], "yaw": 0.0}})
    check_target_fits(box)  # 0.10 m across one way: fits
    with pytest.raises(ErsError, match=r"target\.size"):
        check_target_fits(box.with_arm("ur5"))


def test_cli_names_the_scene_file_when_no_base_reaches_the_target(tmp_path, capsys):
    from ease_of_reach.cli import main

    f = tmp_path / "deep.yaml"
    f.write_text("table: {height: 1.5, footprint: {center: [0.4, 0.0], size: [0.9, 1.4]}}\n"
                 "target: {position: [0.0, 0.0]}\narm: {base_height: 0.2}\n")
    assert main(["estimate", str(f), "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f"ers: error: {f}: arm.base_height: from no base") and not (tmp_path / "e").exists()
    assert main(["exact", str(f), "--cells", "3", "--out", str(tmp_path / "x"), "--workers", "1", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "grid.cells, grid.spacing, arm.base_height: from no base of the grid does the arm reach" in err
    assert "every ERS is 0 (the 3 x 3 cells 0.1 m apart reach 0.10 m from the target); a wider grid" in err


def test_a_box_the_top_grasp_can_hold_is_not_refused():
    """A box 13 x 5 cm turned by π/8 is 9.6 cm across every side grasp's fingers, too wide for the
    Panda's 8 cm, but the top grasp closes across the bearing + roll: across its 5 cm at some base."""
    from ease_of_reach.arm.opening import check_widths

    box = scene_from_dict({"table": {"height": 0.75}, "target": {"shape": "box", "position": [0, 0],
                                                                 "size": [0.13, 0.05, 0.15], "yaw": np.pi / 8}})
    check_widths(box, 0.080)
    with pytest.raises(ErsError, match="target.size"):
        check_widths(box, 0.045)


def test_a_scan_of_a_box_target_samples_the_box():
    from ease_of_reach.scan import sample_scan

    sc = scene_from_dict({"table": {"height": 0.75, "footprint": FOOTPRINT},
                          "target": {"shape": "box", "position": [0.0, 0.0], "size": [0.06, 0.06, 0.15], "yaw": 0.3}})
    pts = sample_scan(sc, seed=3, floor=False)
    on_box = pts[(np.hypot(pts[:, 0], pts[:, 1]) < 0.06) & (pts[:, 2] > 0.76)]
    assert len(on_box) > 100 and on_box[:, 2].max() == pytest.approx(0.90, abs=0.01)


def test_cli_estimate_refuses_a_target_wider_than_the_hand_in_one_line(tmp_path, capsys):
    from ease_of_reach.cli import main

    f = tmp_path / "wide.yaml"
    f.write_text("table: {height: 0.75}\ntarget: {position: [0.0, 0.0], radius: 0.065}\n")
    for cmd in ("estimate", "place", "exact"):
        assert main([cmd, str(f), "--out", str(tmp_path / cmd)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith(f"ers: error: {f}: target.radius: the target is 0.13 m"), err
        assert not (tmp_path / cmd).exists()


def test_the_void_beside_a_slab_is_where_the_home_meets_it():
    """``slab_void``: the cells under the slab and those near it where every home branch collides; its
    clearance, found by bisection with the engine's home test, has the home colliding just inside it and
    free just outside, on every live-dead segment; no live cell is ever in the void."""
    from ease_of_reach.blocking.slab import slab_void
    from ease_of_reach.exact import CellEvaluator
    from ease_of_reach.exact.records import ExactOptions

    sc = slab_scene(0.2, grid={"cells": 6, "spacing": 0.1}).empty()
    x, y = sc.grid_xy()
    X, Y = np.meshgrid(x, y)
    P = np.column_stack([X.ravel(), Y.ravel()])
    under = sc.base_under_table(P).reshape(X.shape)
    fp = sc.table.footprint
    edge = fp.center[0] - fp.size[0] / 2  # the slab's near edge (x), m
    # a made-up empty map: every cell more than 8 cm from the edge live, the others nothing reached
    ok = np.zeros((17, *X.shape))
    ok[:, X < edge - 0.08] = 1.0
    void, cells = slab_void(sc, ok, x, y, {"padding": 0.01, "standoff": 0.1, "approach_step": 0.01})
    assert void is not None and (cells & under).sum() == under.sum()
    assert 0.0 < void.clearance <= edge - X[X < edge - 0.08].max()  # short of the nearest live cell
    assert not void.near(P[(ok.sum(axis=0) > 0).ravel()]).any()  # no live cell is void
    ev = CellEvaluator(sc, ExactOptions())
    try:
        z = sc.base_height
        for yy in y:
            assert ev.home(np.array([edge - void.clearance + 0.002, yy, z])) is None  # just inside: dead
            assert ev.home(np.array([edge - void.clearance - 0.002, yy, z])) is not None  # just outside: free
    finally:
        ev.close()
    # without a slab: no void
    flat = slab_scene(0.0, grid={"cells": 6, "spacing": 0.1}).empty()
    none, cells = slab_void(flat, ok, x, y, {"padding": 0.01, "standoff": 0.1, "approach_step": 0.01})
    assert none is None and not cells.any()


def test_cells_no_base_can_stand_on_read_as_their_nearest_neighbour():
    from ease_of_reach.blocking.estimator import CupGrid, fill_from_nearest

    void = np.zeros((3, 4), dtype=bool)
    void[:, 3] = True  # the last column: under a slab, say
    fill = fill_from_nearest(void)
    assert fill.reshape(3, 4)[1, 3] == 1 * 4 + 2 and fill.reshape(3, 4)[0, 0] == 0  # its row's last live cell; itself
    assert fill_from_nearest(np.zeros((2, 2), dtype=bool)) is None and fill_from_nearest(np.ones((2, 2), dtype=bool)) is None
    values = np.arange(12, dtype=float).reshape(3, 4)
    values[:, 3] = 0.0
    g, plain = CupGrid(np.arange(4) * 0.1, np.arange(3) * 0.1, values, fill), CupGrid(np.arange(4) * 0.1, np.arange(3) * 0.1, values)
    p = np.array([[0.25, 0.1]])  # halfway between the live cell (x 0.2) and the void one (x 0.3)
    assert g.at(p)[0] == pytest.approx(values[1, 2]) and plain.at(p)[0] == pytest.approx(values[1, 2] / 2)


@pytest.mark.slow  # 65 s: the slab mount's fine map from nothing
def test_the_estimate_is_0_where_the_home_meets_the_slab_and_reads_the_live_side_beside_it():
    from ease_of_reach.estimate import ers_estimate_at, estimator

    sc = scene_from_dict({"table": {"height": 0.75, "footprint": FOOTPRINT}, "target": {"position": [0.0, 0.0]},
                          "arm": {"base_height": 0.55}})  # the default 20 x 20 grid, the base 0.2 m below
    est = estimator(scene=sc)
    v = est.void_
    assert v is not None and 0.0 < v.clearance < 0.1
    edge = FOOTPRINT["center"][0] - FOOTPRINT["size"][0] / 2
    live = np.array([[edge - 0.15, 0.05]])  # a cell centre 15 cm from the edge
    inside = np.array([[edge - v.clearance + 0.003, 0.05]])
    beside = np.array([[edge - v.clearance - 0.01, 0.05]])  # between the live cell and the void
    e_live = ers_estimate_at(sc, live, est)[0]
    assert e_live > 0 and ers_estimate_at(sc, inside, est)[0] == 0.0
    assert ers_estimate_at(sc, beside, est)[0] == pytest.approx(e_live)  # its live neighbour's, not half of a 0


def test_a_cup_a_few_millimetres_off_the_trained_one_reads_its_map():
    """A scan reads a cup's radius and height to a few millimetres: within TARGET_TOLERANCE of the
    trained cup the estimate is the trained cup's (no empty map of its own computed); beyond it, its own."""
    from ease_of_reach.blocking.estimator import TARGET_TOLERANCE, own_geometry
    from ease_of_reach.blocking.training_scene import TARGET
    from ease_of_reach.estimate import estimator

    d = load_default_scene().to_dict()
    r, h = float(TARGET["radius"]), float(TARGET["height"])
    near = scene_from_dict({**d, "target": {**d["target"], "radius": r + TARGET_TOLERANCE["radius"],
                                            "height": h - TARGET_TOLERANCE["height"]}})
    assert own_geometry(near) == [] and estimator(scene=near) is estimator()
    for t in ({"radius": r + TARGET_TOLERANCE["radius"] + 0.001}, {"height": h + TARGET_TOLERANCE["height"] + 0.001},
              {"grasp_height": h / 2 + TARGET_TOLERANCE["height"]}):
        assert own_geometry(scene_from_dict({**d, "target": {**d["target"], **t}})) == ["target"], t
