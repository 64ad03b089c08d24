"""Scenes of several targets (``target:`` a list): validation, per-target scenes, combined maps,
placement, the CLI's files and the viewer's map choice."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError
from ease_of_reach.estimate import estimate
from ease_of_reach.scene import load_default_scene, scene_from_dict

CUP = {"position": [0.0, 0.0]}
PLATE = {"position": [0.3, -0.45], "radius": 0.03, "height": 0.18, "weight": 0.5}  # a bottle


def scene_dict(targets, obstacles=None, grid=None) -> dict:
    d = load_default_scene().to_dict()
    d["target"] = targets
    if obstacles is not None:
        d["obstacles"] = obstacles
    if grid is not None:
        d["grid"] = grid
    return d


def two(obstacles=None, grid=None, plate=PLATE):
    return scene_from_dict(scene_dict([CUP, plate], obstacles, grid))


# ------------------------------------------------------------------------------------------------
# The scene
# ------------------------------------------------------------------------------------------------


def test_single_target_unchanged() -> None:
    one = load_default_scene()
    assert one.targets == (one.target,)
    assert one.for_target(0) is one
    d = one.to_dict()
    assert isinstance(d["target"], dict) and "center" not in d["grid"]
    listed = scene_from_dict({**d, "target": [d["target"]]})  # a list of one is the same scene
    assert listed == one and listed.to_dict() == d


def test_targets_round_trip() -> None:
    s = two()
    assert len(s.targets) == 2 and s.target == s.targets[0]
    assert s.targets[1].radius == 0.03 and s.targets[1].weight == 0.5
    np.testing.assert_allclose(s.weights, [2 / 3, 1 / 3])
    d = s.to_dict()
    assert isinstance(d["target"], list) and len(d["target"]) == 2
    assert scene_from_dict(d) == s
    assert s.with_obstacles([]).targets == s.targets
    assert s.empty().targets == s.targets and not s.empty().obstacles


def test_for_target_other_targets_are_obstacles_on_the_same_cells() -> None:
    s = two()
    x, y = s.grid_xy()
    for i in range(2):
        si = s.for_target(i)
        assert len(si.targets) == 1 and si.target == s.targets[i]
        assert si.obstacles[:len(s.obstacles)] == s.obstacles
        others = si.obstacles[len(s.obstacles):]
        assert len(others) == 1 and others[0].position == s.targets[1 - i].position
        xi, yi = si.grid_xy()
        np.testing.assert_array_equal(xi, x)
        np.testing.assert_array_equal(yi, y)
    assert s.for_target(0).grid.center is None  # on its own target: the grid entry as before
    assert s.for_target(1).grid.center == (0.0, 0.0)
    own = s.for_target(1, shared_grid=False)
    assert own.grid_xy()[0][0] == pytest.approx(0.3 - 0.95)
    with pytest.raises(IndexError):
        s.for_target(2)


def test_empty_key_of_an_off_centre_grid() -> None:
    from ease_of_reach.exact import ExactOptions, empty_key

    s = two()
    opts = ExactOptions()
    one = load_default_scene()
    assert empty_key(s.for_target(0), opts, 0) == empty_key(one, opts, 0)
    # the plate's scene on the cup's grid is not the plate's scene on its own grid
    assert empty_key(s.for_target(1), opts, 0) != empty_key(s.for_target(1, shared_grid=False), opts, 0)


@pytest.mark.parametrize("targets, field, words", [
    ([], "target", "an empty list"),
    ([CUP] * 9, "target", "at most 8 targets"),
    ([CUP, {"position": [0.3, "a"]}], "target[1].position[1]", "must be a number"),
    ([CUP, 3], "target[1]", "must be a mapping"),
    ([CUP, {"position": [0.05, 0.0]}], "target[1]", "overlaps target[0]"),
    ([CUP, {**PLATE, "weight": 0}], "target[1].weight", "must be > 0"),
    ([CUP, {**PLATE, "weight": -1}], "target[1].weight", "must be > 0"),
    ([CUP, {**PLATE, "weight": "heavy"}], "target[1].weight", "must be a number"),
    ([CUP, {"position": [3.0, 0.0]}], "target[1].position", "stands off the table"),
    ([CUP, {"shape": "box", "position": [0.3, -0.45]}], "target[1].size", "needs size"),
    ([CUP, {**PLATE, "colour": "red"}], "target[1].colour", "unknown field"),
    ([{"position": [0.3, 0.12]}, CUP], "obstacles[0]", "overlaps target[0]"),
    ([CUP, {"position": [0.3, 0.12]}], "obstacles[0]", "overlaps target[1]"),
])
def test_bad_targets_one_line(targets, field: str, words: str) -> None:
    with pytest.raises(ErsError) as e:
        scene_from_dict(scene_dict(targets), source="s.yaml")
    msg = str(e.value)
    assert msg.startswith(f"s.yaml: {field}: ") and words in msg and "\n" not in msg, msg


def test_bad_grid_center() -> None:
    with pytest.raises(ErsError, match=r"^s.yaml: grid.center\[0\]: must be a finite number"):
        scene_from_dict(scene_dict(CUP, grid={"cells": 4, "center": [float("nan"), 0.0]}), source="s.yaml")


def test_grid_center_moves_the_grid() -> None:
    s = scene_from_dict(scene_dict(CUP, grid={"cells": 3, "spacing": 0.1, "center": [0.2, -0.1]}))
    x, y = s.grid_xy()
    np.testing.assert_allclose(x, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(y, [-0.2, -0.1, 0.0])
    assert s.to_dict()["grid"]["center"] == [0.2, -0.1]


# ------------------------------------------------------------------------------------------------
# The viewer
# ------------------------------------------------------------------------------------------------


@pytest.mark.slow  # 260 s: the bottle's fine map (100 x 100 bases) from nothing
def test_viewer_map_per_target():
    from test_viewer import free_port, wait_http  # noqa: E402

    from ease_of_reach.viewer import serve

    scene = two()
    port = free_port()
    server = serve(scene, host="127.0.0.1", port=port, block=False, exact_at_start=False)
    try:
        v = server.ers_viewer
        wait_http(f"http://127.0.0.1:{port}/")
        assert {"/cup", "/targets/1", "/heatmap"} <= v.node_names
        assert v.map_dropdown.options == ("combined", "minimum", "target 0", "target 1")
        assert set(v.target_maps) == set(v.map_dropdown.options)
        assert "targets' ERS_est" in v.status_md.content
        np.testing.assert_allclose(v.target_maps["target 1"].ers, estimate(scene.for_target(1)).ers)
        v.map_dropdown.value = "target 1"
        v._show_map()
        assert v._selected_target() == 1
        # the exact check is the shown target's (the cup as an obstacle)
        assert v.arm_ready.wait(60)
        recs = v.run_exact()
        assert recs is not None and len(recs) == 17 and "of target 1" in v.exact_md.content
    finally:
        server.ers_viewer.close()
        server.stop()


# ------------------------------------------------------------------------------------------------
# Maps: each target's is its own scene's, on the same cells; combined = weighted mean, and the minimum
# ------------------------------------------------------------------------------------------------


def test_estimate_targets_maps() -> None:
    from ease_of_reach.targets import estimate_targets

    s = two()
    tm = estimate_targets(s, provenance=True)
    assert len(tm.maps) == 2
    for i, m in enumerate(tm.maps):
        alone = estimate(s.for_target(i))
        np.testing.assert_array_equal(m.x, tm.combined.x)
        np.testing.assert_array_equal(m.y, tm.combined.y)
        np.testing.assert_array_equal(m.ers, alone.ers)
    # the plate is an obstacle of the cup's map: the cup's map is not the map without it
    assert not np.array_equal(tm.maps[0].ers, estimate(scene_from_dict(scene_dict(CUP))).ers)
    np.testing.assert_allclose(tm.combined.ers, (1.0 * tm.maps[0].ers + 0.5 * tm.maps[1].ers) / 1.5)
    np.testing.assert_array_equal(tm.minimum, np.minimum(tm.maps[0].ers, tm.maps[1].ers))
    d = tm.combined.to_dict()
    assert d["kind"] == "estimate" and d["cdgt"] is None
    assert d["combined"]["targets"] == 2 and d["combined"]["weights"] == [1.0, 0.5]
    assert d["combined"]["maps"] == ["target-0/map.json", "target-1/map.json"]
    np.testing.assert_array_equal(np.array(d["ers_min"]), tm.minimum)
    assert isinstance(d["scene"]["target"], list)
    np.testing.assert_array_equal(estimate(s).ers, tm.combined.ers)  # the API's estimate: the combined map


def test_exact_targets_are_each_targets_scene(cache_root) -> None:
    from conftest import FAST, SEED

    from ease_of_reach.exact import compute_exact
    from ease_of_reach.targets import compute_exact_targets

    s = two(obstacles=[], grid={"cells": 3, "spacing": 0.3},
            plate={"position": [0.3, -0.33], "radius": 0.04, "height": 0.12, "weight": 2.0})
    with pytest.raises(ErsError, match="2 targets"):
        compute_exact(s, FAST, SEED, workers=1, cache_dir=cache_root)
    tm = compute_exact_targets(s, FAST, SEED, workers=1, cache_dir=cache_root)
    for i in range(2):
        alone = compute_exact(s.for_target(i), FAST, SEED, workers=1, cache_dir=cache_root)
        np.testing.assert_array_equal(tm.maps[i].cdgt, alone.map.cdgt)
        np.testing.assert_array_equal(tm.maps[i].x, tm.maps[0].x)
        np.testing.assert_array_equal(tm.maps[i].y, tm.maps[0].y)
    assert tm.maps[0].cdgt.max() > 0 and tm.maps[1].cdgt.max() > 0
    np.testing.assert_allclose(tm.combined.ers, (tm.maps[0].ers + 2.0 * tm.maps[1].ers) / 3.0)
    assert tm.combined.kind == "exact" and tm.combined.cdgt is None
    assert tm.combined.meta["combined"]["cdgt_max_empty"] == [m.cdgt_max_empty for m in tm.maps]


# ------------------------------------------------------------------------------------------------
# Placement
# ------------------------------------------------------------------------------------------------

#: Two cups 1.3 m apart across the table, nothing else on it.
FAR = ([{"position": [0.0, 0.65]}, {"position": [0.0, -0.65]}], [])


def far(w0: float = 1.0, w1: float = 1.0):
    (a, b), obstacles = FAR
    return scene_from_dict(scene_dict([{**a, "weight": w0}, {**b, "weight": w1}], obstacles))


def test_placement_between_two_far_targets() -> None:
    from ease_of_reach.placement import place

    both = place(far(), objective="min").best
    assert both is not None
    alone = [place(scene_from_dict(scene_dict(t, []))).best for t in FAR[0]]
    # each target alone: its base on its side; both: the base between them, every target reachable
    assert alone[0].base_xy[1] > 0.25 and alone[1].base_xy[1] < -0.25
    assert abs(both.base_xy[1]) < 0.2
    ers = [t["ers"] for t in both.per_target["targets"]]
    assert min(ers) > 0.3 and both.ers == pytest.approx(min(ers))
    # the robust score of the minimum is better than from either lone target's best base
    s = far()
    from ease_of_reach.estimate import ers_estimate_at

    for a in alone:
        at = [float(ers_estimate_at(s.for_target(i), np.array([a.base_xy]))[0]) for i in range(2)]
        assert min(at) < min(ers)


def test_weights_pull_and_min_objective_keeps_every_target() -> None:
    from ease_of_reach.placement import place

    light = far(1.0, 0.05)
    w = place(light).best  # weighted: the heavy target's side, the light one unreachable
    assert w.base_xy[1] > 0.2 and w.per_target["targets"][1]["ers"] == 0.0
    assert w.per_target["objective"] == "weighted"
    assert w.ers == pytest.approx((w.per_target["targets"][0]["ers"] + 0.05 * 0.0) / 1.05)
    m = place(light, objective="min").best  # some base reaches both: min never picks a zero
    assert all(t["ers"] > 0 for t in m.per_target["targets"])
    assert m.per_target["ers_min"] == pytest.approx(m.ers)
    heavy_other = place(far(0.05, 1.0)).best  # the weights swapped: the other side
    assert heavy_other.base_xy[1] < -0.2
    with pytest.raises(ErsError, match="objective"):
        place(light, objective="max")


def test_single_target_pose_has_no_per_target_fields() -> None:
    from ease_of_reach.placement import place_report

    d = place_report(scene_from_dict(scene_dict(CUP))).to_dict()
    assert "objective" not in d and "targets" not in d["best"] and "ers_min" not in d["best"]
    assert "directions_est" in d["best"]


# ------------------------------------------------------------------------------------------------
# The command line
# ------------------------------------------------------------------------------------------------


def write_scene(path: Path, targets, obstacles=None, grid=None) -> Path:
    path.write_text(yaml.safe_dump(scene_dict(targets, obstacles, grid), sort_keys=False))
    return path


def test_cli_estimate_files(tmp_path: Path, capsys) -> None:
    scene = write_scene(tmp_path / "two.yaml", [CUP, PLATE])
    out = tmp_path / "out"
    assert main(["estimate", str(scene), "--out", str(out)]) == 0
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == ["heatmap.png", "map.json", "target-0/heatmap.png", "target-0/map.json",
                     "target-1/heatmap.png", "target-1/map.json"]
    combined = json.loads((out / "map.json").read_text())
    assert combined["kind"] == "estimate" and combined["combined"]["targets"] == 2
    t1 = json.loads((out / "target-1" / "map.json").read_text())
    assert t1["x"] == combined["x"] and t1["y"] == combined["y"]
    assert t1["scene"]["target"]["radius"] == 0.03  # the bottle's own scene, the cup an obstacle
    assert t1["scene"]["obstacles"][-1]["position"] == [0.0, 0.0]
    text = capsys.readouterr()
    assert "target 1 (weight 0.5)" in text.out and "warning" not in text.err  # a bottle: within the measured targets


def test_cli_exact_files(tmp_path: Path, capsys) -> None:
    plate = {"position": [0.3, -0.33], "radius": 0.04, "height": 0.12}
    scene = write_scene(tmp_path / "two.yaml", [CUP, plate], [], {"cells": 3, "spacing": 0.3})
    out = tmp_path / "out"
    assert main(["exact", str(scene), "--out", str(out), "--workers", "2", "--no-progress",
                 "--cache-dir", str(tmp_path / "cache"), "--planning-time", "1"]) == 0
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert files == ["heatmap.png", "map.json", *(f"target-{i}/{f}" for i in range(2)
                                                  for f in ("grasps.jsonl", "heatmap.png", "map.json"))]
    c = json.loads((out / "map.json").read_text())
    maps = [json.loads((out / f"target-{i}" / "map.json").read_text()) for i in range(2)]
    assert c["kind"] == "exact" and c["cdgt"] is None and c["combined"]["weights"] == [1.0, 1.0]
    np.testing.assert_allclose(c["ers"], (np.array(maps[0]["ers"]) + np.array(maps[1]["ers"])) / 2)
    assert all(m["kind"] == "exact" and m["cdgt"] is not None for m in maps)
    assert "max CDGT" in capsys.readouterr().out


def test_cli_place_json(tmp_path: Path, capsys) -> None:
    (a, b), _ = FAR
    scene = write_scene(tmp_path / "far.yaml", [a, {**b, "weight": 0.05}], [])
    for objective in ("weighted", "min"):
        out = tmp_path / objective
        assert main(["place", str(scene), "--out", str(out), "--objective", objective]) == 0
        d = json.loads((out / "place.json").read_text())
        assert d["objective"] == objective and d["feasible"]
        best = d["best"]
        assert {"ers_weighted", "ers_min", "targets"} <= set(best)
        assert [t["index"] for t in best["targets"]] == [0, 1]
        assert all({"ers", "robust_ers", "weight", "directions_est"} <= set(t) for t in best["targets"])
        assert (out / "placement.png").is_file()
    assert json.loads((tmp_path / "min" / "place.json").read_text())["best"]["ers_min"] > 0
    assert json.loads((tmp_path / "weighted" / "place.json").read_text())["best"]["ers_min"] == 0


def test_cli_place_verify_each_target(tmp_path: Path, capsys) -> None:
    second = {"position": [0.3, -0.33], "radius": 0.04, "height": 0.12}
    scene = write_scene(tmp_path / "two.yaml", [CUP, second], [], {"cells": 4, "spacing": 0.3})
    out = tmp_path / "out"
    assert main(["place", str(scene), "--out", str(out), "--verify"]) == 0, capsys.readouterr()
    v = json.loads((out / "place.json").read_text())["verify"]
    assert v["objective"] == "weighted" and len(v["targets"]) == 2
    for t in v["targets"]:
        assert {"cdgt", "cdgt_max_empty", "ers", "statuses"} <= set(t) and len(t["statuses"]) == 17
    ers = [t["ers"] for t in v["targets"]]
    assert v["ers_weighted"] == pytest.approx(sum(ers) / 2) and v["ers_min"] == pytest.approx(min(ers))
    assert "verify: target 1: exact CDGT" in capsys.readouterr().out


@pytest.mark.parametrize("command", ["estimate", "exact", "place"])
@pytest.mark.parametrize("targets, field", [
    ([CUP, {**PLATE, "weight": 0}], "target[1].weight"),
    ([CUP, {"position": [0.05, 0.0]}], "target[1]"),
    ([CUP, {"position": [0.3, 0.12]}], "obstacles[0]"),
    ([CUP, {"position": [-0.5, 0.0]}], "target[1].position"),
    ([], "target"),
])
def test_cli_bad_targets_exit_2_nothing_written(tmp_path: Path, capsys, command: str, targets, field: str) -> None:
    scene = write_scene(tmp_path / "bad.yaml", targets)
    out = tmp_path / "out"
    argv = [command, str(scene), "--out", str(out)] + (["--no-progress"] if command == "exact" else [])
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ers: error: {scene}: {field}: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and not out.exists()


def test_cli_bad_objective(tmp_path: Path, capsys) -> None:
    assert main(["place", "default", "--out", str(tmp_path / "o"), "--objective", "max"]) == 2
    assert "--objective" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_cli_write_failure_leaves_nothing(tmp_path: Path, monkeypatch, capsys) -> None:
    import ease_of_reach.plots as plots

    calls = []
    real = plots.plot_heatmap

    def failing(*a, **k):
        calls.append(1)
        if len(calls) == 3:  # the second target's heat map
            raise OSError(28, "No space left on device")
        return real(*a, **k)

    monkeypatch.setattr(plots, "plot_heatmap", failing)
    scene = write_scene(tmp_path / "two.yaml", [CUP, PLATE])
    out = tmp_path / "out"
    assert main(["estimate", str(scene), "--out", str(out)]) == 2
    assert "cannot write output: No space left on device" in capsys.readouterr().err
    assert not out.exists()


def test_cli_evaluate_refuses_several_targets_up_front(tmp_path: Path, capsys) -> None:
    scene = write_scene(tmp_path / "two.yaml", [CUP, PLATE])
    out = tmp_path / "out"
    assert main(["evaluate", str(scene), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"{scene}: target: ers evaluate compares one target's maps" in err
    assert not out.exists()


@pytest.mark.slow  # the same bottle's fine map, which the viewer test computes otherwise
def test_each_target_is_estimated_on_its_own_empty_map_whichever_is_first() -> None:
    """With a bottle first and the cup second, the cup's map is the cup's own estimate (the trained
    cup's empty map), not one on the bottle's empty map; and the placement scores each on its own."""
    from ease_of_reach.estimate import ers_estimate_at, estimator
    from ease_of_reach.placement import place
    from ease_of_reach.targets import estimate_targets

    s = scene_from_dict(scene_dict([{**PLATE, "position": [0.0, 0.0]}, {**CUP, "position": [0.3, -0.45]}]))
    tm = estimate_targets(s)
    for i in range(2):
        np.testing.assert_allclose(tm.maps[i].ers, estimate(s.for_target(i)).ers, atol=1e-12)
    # the cup on the scene's cells (0.25 m and 0.4 m from them: one axis off a map centred on it): the
    # trained cup's map on cells through the scene's, not the model's own nor the bottle's
    cup = estimator(scene=s.for_target(1))
    bottle = estimator(scene=s.for_target(0))
    assert cup is not estimator() and bottle is not estimator() and cup is not bottle
    x, y = s.grid_xy()
    rel = np.column_stack([np.repeat(x, len(y)), np.tile(y, len(x))]) - [0.3, -0.45]
    assert cup.empty.at_cells(rel) and not estimator().empty.at_cells(rel)
    np.testing.assert_allclose(cup.cell_centres[0], estimator().cell_centres[0], atol=1e-12)
    np.testing.assert_allclose(cup.cell_centres[1], estimator().cell_centres[1] - 0.05, atol=1e-12)
    on = scene_from_dict(scene_dict([{**PLATE, "position": [0.0, 0.0]}, {**CUP, "position": [0.3, -0.4]}]))
    assert estimator(scene=on.for_target(1)) is estimator()  # on the cells: the model's own map
    best = place(s).best
    for k, entry in enumerate(best.per_target["targets"]):
        want = float(ers_estimate_at(s.for_target(k), np.array([best.base_xy]))[0])
        assert entry["ers"] == pytest.approx(want, abs=1e-9)


def test_grid_shift_moves_a_centred_grid_through_the_scenes_cells() -> None:
    """A target off the cells of a grid centred on it gets the shift (m, each in [-s/2, s/2)) that puts
    the scene's cells among them, as does a centred grid whose cells lie between the map's; none on the
    cells or for a scene spacing no shift can match; a scene spacing twice the map's still lines up."""
    from ease_of_reach.blocking.estimator import grid_shift

    cells = ((np.arange(20) - 9.5) * 0.1, (np.arange(20) - 9.5) * 0.1)
    two = scene_from_dict(scene_dict([{**CUP, "position": [0.0, 0.0]}, {**CUP, "position": [0.353, -0.362]}]))
    sx, sy = grid_shift(two.for_target(1), cells)
    assert sx == pytest.approx(0.047) and sy == pytest.approx(-0.038)
    x, y = two.grid_xy()
    for v, d, t in ((x, cells[0] + sx, 0.353), (y, cells[1] + sy, -0.362)):  # every scene cell is a shifted cell
        k = (v - t - d[0]) / 0.1
        assert np.allclose(k, np.rint(k), atol=1e-9)
    assert grid_shift(two.for_target(0), cells) is None
    on = scene_from_dict(scene_dict([{**CUP, "position": [0.0, 0.0]}, {**CUP, "position": [0.3, 0.4]}]))
    assert grid_shift(on.for_target(1), cells) is None
    half = on.model_copy(update={"grid": on.grid.model_copy(update={"spacing": 0.05})})
    assert grid_shift(half.for_target(1), cells) is None
    double = two.model_copy(update={"grid": two.grid.model_copy(update={"spacing": 0.2, "cells": 10})})
    assert grid_shift(double.for_target(1), cells) == pytest.approx((-0.003, 0.012))
    assert grid_shift(two.for_target(1), None) is None
    for n, spacing in ((20, 0.1), (6, 0.3), (2, 0.1)):  # a target at its grid's centre, the cells on the map's
        one = scene_from_dict(scene_dict([CUP], grid={"cells": n, "spacing": spacing}))
        assert grid_shift(one, cells) is None
    for n, spacing in ((3, 0.3), (4, 0.2), (21, 0.1)):  # ... between them: through the scene's cells
        one = scene_from_dict(scene_dict([CUP], grid={"cells": n, "spacing": spacing}))
        assert grid_shift(one, cells) == pytest.approx((-0.05, -0.05))
    off = scene_from_dict(scene_dict([CUP], grid={"cells": 4, "spacing": 0.2, "center": [0.0, 0.0]}))
    assert grid_shift(off, cells) == pytest.approx((-0.05, -0.05))  # the centre given, on the target
    off = scene_from_dict(scene_dict([CUP], grid={"cells": 4, "spacing": 0.2, "center": [0.02, 0.0]}))
    assert grid_shift(off, cells) == pytest.approx((-0.03, -0.05))  # off it: its cells through the scene's


def test_another_target_gets_the_hand_sweep_of_its_own_contact_stop() -> None:
    """The hand's sweep stops where the open hand touches the scene's own target, as the engine's
    approach does: a thinner, taller bottle lets the side directions' hand come nearer the axis pose
    and stops the top grasp's higher than the trained cup does, and the estimator specialised for the
    bottle carries that sweep (and its own obstacle rows), the cup's estimator the model file's."""
    from ease_of_reach.blocking.hand import contact_stops, sweep_target_key, urdf_sweep
    from ease_of_reach.estimate import estimator

    bottle = scene_from_dict(scene_dict([{**PLATE, "position": [0.0, 0.0]}]))
    key = sweep_target_key(bottle)
    assert key is not None and sweep_target_key(load_default_scene()) is None
    cup, mine = contact_stops(), contact_stops(target_json=key)
    assert (mine[:16] < cup[:16] - 1e-3).all() and mine[16] > cup[16] + 1e-3
    est = estimator(scene=bottle)
    assert est is not estimator()
    want = urdf_sweep(est.options["standoff"], est.options["approach_step"], bottle.arm.name, key)
    assert est.sweep_ is want and estimator().sweep_ is not want
    assert est.memo is not estimator().memo and est.specialised_from is estimator()
    from test_estimate import protocol_members

    assert not [n for n in protocol_members() if not hasattr(est, n)]  # a whole estimator, built anew


def test_another_targets_hand_sweep_is_kept_on_disk(tmp_path, monkeypatch) -> None:
    """A new process reads another target's hand sweep from the cache folder instead of computing it
    again (about a second a command): the same arrays; a file of another key or a damaged one is
    computed again and rewritten."""
    from ease_of_reach.blocking import hand
    from ease_of_reach.blocking.hand import HandSweep, sweep_target_key, urdf_sweep

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    key = sweep_target_key(scene_from_dict(scene_dict([{**PLATE, "position": [0.0, 0.0]}])))
    hand._urdf_sweep.cache_clear()
    first = urdf_sweep(0.1, 0.01, None, key)
    files = sorted(tmp_path.glob("sweep-*.npz"))
    assert len(files) == 1
    hand._urdf_sweep.cache_clear()  # as a new process
    calls = []
    real = HandSweep.from_urdf
    monkeypatch.setattr(HandSweep, "from_urdf", classmethod(lambda cls, *a, **k: calls.append(1) or real(*a, **k)))
    again = urdf_sweep(0.1, 0.01, None, key)
    assert not calls and again is not first
    for a, b in ((again.xy, first.xy), (again.z, first.z), (again.column, first.column)):
        np.testing.assert_array_equal(a, b)
    files[0].write_bytes(b"not an npz")  # damaged: computed again
    hand._urdf_sweep.cache_clear()
    np.testing.assert_array_equal(urdf_sweep(0.1, 0.01, None, key).z, first.z)
    assert calls == [1]
    hand._urdf_sweep.cache_clear()
    other = urdf_sweep(0.1, 0.02, None, key)  # another setting: its own file
    assert calls == [1, 1] and len(list(tmp_path.glob("sweep-*.npz"))) == 2 and len(other.z) != len(first.z)
    hand._urdf_sweep.cache_clear()


def test_a_model_asked_about_another_target_reads_that_targets_empty_map() -> None:
    """The README's Python API (``load_model().ers_at(scene, p)``, ``direction_survival``, ``prepare``)
    gives for a scene with another target what ``estimate(scene)`` gives: the model prepares the scene
    on that target's own empty map (it read the trained cup's before, 0.28 off at a mug's cells), and a
    scene it prepared so is read by that estimator, whichever of the two it is handed to."""
    from ease_of_reach.estimate import OWN_EMPTIES, estimator, load_model

    bottle = scene_from_dict(scene_dict([{**PLATE, "position": [0.0, 0.0]}]))
    model = load_model()
    own = estimator(scene=bottle)
    assert own is not model
    m = estimate(bottle)
    X, Y = np.meshgrid(m.x, m.y)
    p = np.column_stack([X.ravel(), Y.ravel()])
    np.testing.assert_allclose(model.ers_at(bottle, p), own.ers_at(bottle, p), atol=1e-12)
    np.testing.assert_allclose(model.direction_survival(bottle, p), own.direction_survival(bottle, p), atol=1e-12)
    assert np.abs(model.ers_at(bottle, p) - model.ers_at(load_default_scene(), p)).max() > 0.05  # not the cup's
    s = model.prepare(bottle)
    assert s.estimator is own
    np.testing.assert_allclose(model.ers_at(s, p), own.ers_at(s, p), atol=1e-12)
    np.testing.assert_allclose(own.ers_at(model.prepare(load_default_scene()), p),
                               model.ers_at(load_default_scene(), p), atol=1e-12)  # and back to the cup's
    assert 1 <= model.memo.size("own") <= OWN_EMPTIES
