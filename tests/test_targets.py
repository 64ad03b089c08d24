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
PLATE = {"position": [0.3, -0.45], "radius": 0.11, "height": 0.02, "weight": 0.5}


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
    assert s.targets[1].radius == 0.11 and s.targets[1].weight == 0.5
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
