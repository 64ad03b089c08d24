"""Tests of ease_of_reach.scene: loading, validation messages, round trips, overlap geometry."""

from __future__ import annotations

import copy
import json
import math
import os

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from ease_of_reach.errors import ErsError, SceneError
from ease_of_reach.scene import (
    Arm,
    BoxObstacle,
    CylinderObstacle,
    Grid,
    Scene,
    Table,
    Target,
    default_scene_path,
    load_default_scene,
    load_scene,
    penetration,
    save_scene,
    scene_from_dict,
    shapes_overlap,
)

BASE = {
    "table": {"height": 0.75},
    "target": {"position": [0.0, 0.0]},
    "obstacles": [
        {"shape": "box", "position": [0.43, 0.0], "size": [0.21, 0.21, 0.21]},
        {"shape": "cylinder", "position": [-0.25, 0.3], "radius": 0.06, "height": 0.25},
    ],
}


def base() -> dict:
    return copy.deepcopy(BASE)


def write(tmp_path, text: str, name: str = "scene.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def expect_error(path, field: str, fragment: str = "") -> str:
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message
    assert field in message, message
    assert fragment in message, message
    return message


# --- good scenes ---------------------------------------------------------------------------


def test_default_scene_loads():
    scene = load_default_scene()
    assert default_scene_path().name == "default.yaml"
    assert scene.table.height == 0.75
    assert scene.table.footprint is not None
    assert scene.target.position == (0.0, 0.0)
    assert len(scene.obstacles) == 3
    assert scene.base_height == 0.75
    # The cup is on the table and every obstacle lies inside the table footprint, on the table side.
    fp = scene.table.footprint
    lo_x, hi_x = fp.center[0] - fp.size[0] / 2, fp.center[0] + fp.size[0] / 2
    lo_y, hi_y = fp.center[1] - fp.size[1] / 2, fp.center[1] + fp.size[1] / 2
    assert lo_x < scene.target.position[0] < hi_x
    for ob in scene.obstacles:
        x, y = ob.position
        r = ob.footprint_radius
        assert lo_x < x - r and x + r < hi_x and lo_y < y - r and y + r < hi_y
        assert x > 0
        assert 0.2 <= math.dist(ob.position, scene.target.position) <= 0.5


def test_empty_scene_file_matches_default_without_obstacles():
    empty = load_scene(default_scene_path().with_name("empty.yaml"))
    assert empty == load_default_scene().empty()
    assert empty.obstacles == ()


def test_defaults():
    scene = scene_from_dict({"table": {"height": 0.7}, "target": {"position": [1, 2]}})
    assert scene.target.radius == 0.04 and scene.target.height == 0.12
    assert scene.obstacles == ()
    assert scene.grid == Grid(cells=20, spacing=0.1)
    assert scene.arm == Arm()
    assert scene.base_height == 0.7
    assert isinstance(scene.target.position[0], float)
    raised = scene_from_dict({**base(), "arm": {"base_height": 0.9}})
    assert raised.base_height == 0.9


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json", ".txt"])
def test_round_trip(tmp_path, suffix):
    scene = load_default_scene()
    path = tmp_path / f"out{suffix}"
    save_scene(scene, path)
    assert load_scene(path) == scene
    assert sorted(os.listdir(tmp_path)) == [f"out{suffix}"]  # no temporary left behind
    if suffix == ".json":
        json.loads(path.read_text())  # really JSON
    assert scene_from_dict(scene.to_dict()) == scene


def test_save_overwrites_atomically(tmp_path):
    path = tmp_path / "s.yaml"
    save_scene(load_default_scene(), path)
    save_scene(load_default_scene().empty(), path)
    assert load_scene(path).obstacles == ()
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]


def test_to_dict_is_plain():
    data = load_default_scene().to_dict()
    assert isinstance(data["target"]["position"], list)
    assert isinstance(data["obstacles"], list)
    yaml.safe_dump(data)  # no python-specific objects


def test_grid_xy():
    scene = scene_from_dict({**base(), "target": {"position": [0.3, -0.2]}, "grid": {"cells": 5, "spacing": 0.25}})
    x, y = scene.grid_xy()
    assert x.shape == (5,) and y.shape == (5,)
    np.testing.assert_allclose(np.diff(x), 0.25)
    np.testing.assert_allclose(np.diff(y), 0.25)
    assert x.mean() == pytest.approx(0.3)
    assert y.mean() == pytest.approx(-0.2)
    np.testing.assert_allclose(x, [-0.2, 0.05, 0.3, 0.55, 0.8])
    x20, y20 = load_default_scene().grid_xy()
    assert len(x20) == len(y20) == 20
    assert x20.mean() == pytest.approx(0.0) and x20[0] == pytest.approx(-0.95)


def test_obstacle_properties():
    box = BoxObstacle(shape="box", position=(0, 0), size=(0.3, 0.4, 0.5))
    cyl = CylinderObstacle(shape="cylinder", position=(0, 0), radius=0.06, height=0.25)
    assert box.footprint_radius == pytest.approx(0.25)
    assert box.height_z == 0.5 and box.size_m == 0.4
    assert cyl.footprint_radius == 0.06 and cyl.height_z == 0.25 and cyl.size_m == pytest.approx(0.12)


def test_with_obstacles_validates_and_is_frozen():
    scene = scene_from_dict(base())
    moved = scene.with_obstacles([{"shape": "cylinder", "position": [0.5, 0.5], "radius": 0.1, "height": 0.1}])
    assert len(moved.obstacles) == 1 and isinstance(moved.obstacles[0], CylinderObstacle)
    assert len(scene.obstacles) == 2
    with pytest.raises(ValidationError, match="overlaps the target"):
        scene.with_obstacles([CylinderObstacle(shape="cylinder", position=(0.05, 0), radius=0.05, height=0.1)])
    with pytest.raises(ValidationError):
        scene.table = Table(height=1.0)  # type: ignore[misc]


def test_touching_is_allowed():
    # cylinder touching the cup exactly; box edge touching the cup
    scene_from_dict({**base(), "obstacles": [{"shape": "cylinder", "position": [0.1, 0.0], "radius": 0.06, "height": 0.1}]})
    scene_from_dict({**base(), "obstacles": [{"shape": "box", "position": [0.09, 0.0], "size": [0.1, 0.1, 0.1]}]})


# --- bad inputs: one line, file path and field path in the message -------------------------


def test_malformed_yaml(tmp_path):
    path = write(tmp_path, "table:\n  height: 0.75\n target: [1, 2\n")
    message = expect_error(path, "line ", "invalid YAML")
    assert "line 3" in message or "line 4" in message


def test_malformed_json(tmp_path):
    path = write(tmp_path, '{"table": {"height": 0.75},\n "target": }', name="s.json")
    expect_error(path, "line 2", "invalid JSON")


def test_duplicate_yaml_key(tmp_path):
    path = write(tmp_path, "table: {height: 0.75}\ntable: {height: 0.8}\ntarget: {position: [0, 0]}\n")
    expect_error(path, "line 2", "duplicate key 'table'")


@pytest.mark.parametrize("text", ["- 1\n- 2\n", "just a string\n", "", "42\n"])
def test_not_a_mapping(tmp_path, text):
    expect_error(write(tmp_path, text), "<top level>", "must be a mapping")


def test_scene_from_dict_not_a_mapping():
    with pytest.raises(SceneError, match=r"^<scene>: <top level>: must be a mapping \(got list\)$"):
        scene_from_dict([1, 2])  # type: ignore[arg-type]


def bad(tmp_path, data, field, fragment="", as_json=False):
    if as_json:
        path = write(tmp_path, json.dumps(data), name="scene.json")
    else:
        path = write(tmp_path, yaml.safe_dump(data))
    message = expect_error(path, field, fragment)
    # same message from scene_from_dict, with the given source
    with pytest.raises(SceneError) as info:
        scene_from_dict(data, source="SRC")
    assert str(info.value) == message.replace(str(path), "SRC", 1)
    return message


def test_unknown_top_level_key(tmp_path):
    msg = bad(tmp_path, {**base(), "kitchen": {"x": 1}}, "kitchen", "unknown field")
    assert msg.endswith(": kitchen: unknown field")


def test_unknown_wheelchair_key(tmp_path):
    msg = bad(tmp_path, {**base(), "wheelchair": {"x": 1}}, "wheelchair.x", "unknown field")
    assert msg.endswith(": wheelchair.x: unknown field")


def test_unknown_obstacle_key(tmp_path):
    data = base()
    data["obstacles"][1]["colour"] = "red"
    msg = bad(tmp_path, data, "obstacles[1].colour", "unknown field")
    assert "cylinder" not in msg


def test_unknown_nested_key_in_box(tmp_path):
    data = base()
    data["obstacles"][0]["mass"] = 1.0
    bad(tmp_path, data, "obstacles[0].mass", "unknown field")


def test_missing_target(tmp_path):
    data = base()
    del data["target"]
    assert bad(tmp_path, data, "target", "field required").endswith(": target: field required")


def test_missing_target_position(tmp_path):
    data = base()
    data["target"] = {"radius": 0.05}
    bad(tmp_path, data, "target.position", "field required")


def test_nan_height_yaml(tmp_path):
    path = write(tmp_path, "table: {height: .nan}\ntarget: {position: [0, 0]}\n")
    msg = expect_error(path, "table.height", "must be a finite number")
    assert msg == f"{path}: table.height: must be a finite number"


def test_bare_nan_yaml_rejected(tmp_path):
    # YAML 1.1 reads a bare `nan` as a string: rejected as not a number
    expect_error(write(tmp_path, "table: {height: nan}\ntarget: {position: [0, 0]}\n"), "table.height", "number")


@pytest.mark.parametrize("value", [".inf", "-.inf"])
def test_inf_rejected(tmp_path, value):
    path = write(tmp_path, f"table: {{height: 0.75}}\ntarget: {{position: [{value}, 0]}}\n")
    expect_error(path, "target.position[0]", "must be a finite number")


def test_json_nan_and_infinity(tmp_path):
    path = write(tmp_path, '{"table": {"height": NaN}, "target": {"position": [0, Infinity]}}', name="s.json")
    expect_error(path, "table.height", "must be a finite number")


@pytest.mark.parametrize("size", [[0.2, -0.1, 0.2], [0.2, 0.2, 0.0]])
def test_non_positive_box_size(tmp_path, size):
    data = base()
    data["obstacles"][0]["size"] = size
    index = 1 if size[1] < 0 else 2
    bad(tmp_path, data, f"obstacles[0].size[{index}]", "must be > 0")


def test_zero_radius(tmp_path):
    data = base()
    data["obstacles"][1]["radius"] = 0
    bad(tmp_path, data, "obstacles[1].radius", "must be > 0")


@pytest.mark.parametrize(
    ("section", "key", "value", "field"),
    [
        ("table", "height", 0.0, "table.height"),
        ("table", "height", -0.75, "table.height"),
        ("target", "radius", -0.01, "target.radius"),
        ("grid", "spacing", 0.0, "grid.spacing"),
        ("grid", "cells", 0, "grid.cells"),
        ("arm", "base_height", 0.0, "arm.base_height"),
    ],
)
def test_non_positive_scalars(tmp_path, section, key, value, field):
    data = base()
    data.setdefault(section, {})[key] = value
    bad(tmp_path, data, field)


def test_wrong_type_string_height(tmp_path):
    data = base()
    data["table"]["height"] = "tall"
    bad(tmp_path, data, "table.height", "must be a number")


def test_wrong_type_numeric_string_rejected(tmp_path):
    data = base()
    data["table"]["height"] = "0.75"
    bad(tmp_path, data, "table.height", "must be a number", as_json=True)


def test_wrong_type_bool_and_float_cells(tmp_path):
    data = base()
    data["grid"] = {"cells": 2.5}
    bad(tmp_path, data, "grid.cells", "must be an integer")
    data["grid"] = {"cells": True}
    bad(tmp_path, data, "grid.cells", "must be an integer")


def test_wrong_position_length(tmp_path):
    data = base()
    data["target"]["position"] = [0.0, 0.0, 0.0]
    bad(tmp_path, data, "target.position", "too many values")
    data["target"]["position"] = [0.0]
    bad(tmp_path, data, "target.position", "too few values")


def test_obstacles_not_a_list(tmp_path):
    data = base()
    data["obstacles"] = {"shape": "box"}
    bad(tmp_path, data, "obstacles", "must be a list")


def test_obstacle_not_a_mapping(tmp_path):
    data = base()
    data["obstacles"][0] = 3
    bad(tmp_path, data, "obstacles[0]", "must be a mapping")


def test_bad_shape_tag(tmp_path):
    data = base()
    data["obstacles"][1]["shape"] = "sphere"
    bad(tmp_path, data, "obstacles[1].shape", "unknown shape 'sphere'")


def test_missing_shape_tag(tmp_path):
    data = base()
    del data["obstacles"][0]["shape"]
    bad(tmp_path, data, "obstacles[0].shape", "field required")


@pytest.mark.parametrize(
    "obstacle",
    [
        {"shape": "box", "position": [0.1, 0.0], "size": [0.15, 0.15, 0.1]},  # box over the cup's edge
        {"shape": "box", "position": [0.0, 0.0], "size": [0.02, 0.02, 0.1]},  # box inside the cup
        {"shape": "cylinder", "position": [0.09, 0.0], "radius": 0.06, "height": 0.1},
        # axis-aligned this box is 1 cm clear of the cup; rotated 45 deg its corner reaches into it
        {"shape": "box", "position": [0.11, 0.0], "size": [0.12, 0.12, 0.1], "yaw": math.pi / 4},
    ],
)
def test_obstacle_overlaps_target(tmp_path, obstacle):
    data = base()
    data["obstacles"].insert(0, obstacle)
    msg = bad(tmp_path, data, "obstacles[0]", "overlaps the target")
    assert msg.endswith(": obstacles[0]: overlaps the target")


def test_rotated_box_case_is_clear_when_not_rotated():
    box = BoxObstacle(shape="box", position=(0.11, 0.0), size=(0.12, 0.12, 0.1))
    cup = Target(position=(0.0, 0.0))
    assert not shapes_overlap(box, cup)
    assert shapes_overlap(box.model_copy(update={"yaw": math.pi / 4}), cup)


def test_two_obstacles_overlap(tmp_path):
    data = base()
    data["obstacles"].append({"shape": "box", "position": [0.3, 0.35], "size": [0.1, 0.1, 0.1], "yaw": 0.3})
    data["obstacles"].append({"shape": "box", "position": [0.5, 0.05], "size": [0.1, 0.2, 0.1], "yaw": 1.0})
    msg = bad(tmp_path, data, "obstacles[3]", "overlaps obstacles[0]")
    assert msg.endswith(": obstacles[3]: overlaps obstacles[0]")


def test_two_cylinders_overlap(tmp_path):
    data = base()
    data["obstacles"].append({"shape": "cylinder", "position": [-0.2, 0.35], "radius": 0.05, "height": 0.1})
    bad(tmp_path, data, "obstacles[2]", "overlaps obstacles[1]")


def test_file_not_found(tmp_path):
    path = tmp_path / "missing.yaml"
    msg = expect_error(path, "cannot read file", "No such file")
    assert msg == f"{path}: cannot read file: No such file"


def test_directory_given(tmp_path):
    expect_error(tmp_path, "cannot read file", "directory")


def test_scene_error_is_ers_error():
    assert issubclass(SceneError, ErsError)
    err = SceneError("a\nb", source="f", field="x")
    assert str(err) == "a b" and err.source == "f" and err.field == "x"


# --- overlap geometry ----------------------------------------------------------------------


def _box(x, y, sx, sy, yaw):
    return BoxObstacle(shape="box", position=(x, y), size=(sx, sy, 0.1), yaw=yaw)


def _sample_points(box: BoxObstacle, n: int = 61) -> np.ndarray:
    """Dense grid of points covering the box's rectangle, boundary included (world frame)."""
    u = np.linspace(-0.5, 0.5, n)
    gx, gy = np.meshgrid(u * box.size[0], u * box.size[1])
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    wx = box.position[0] + c * gx - s * gy
    wy = box.position[1] + s * gx + c * gy
    return np.stack([wx.ravel(), wy.ravel()], axis=1)


def _signed_distance(box: BoxObstacle, pts: np.ndarray) -> np.ndarray:
    """Exact signed distance of points to the box's rectangle (negative inside)."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    d = pts - np.asarray(box.position)
    lx = np.abs(c * d[:, 0] + s * d[:, 1]) - box.size[0] / 2
    ly = np.abs(-s * d[:, 0] + c * d[:, 1]) - box.size[1] / 2
    outside = np.hypot(np.maximum(lx, 0), np.maximum(ly, 0))
    inside = np.minimum(np.maximum(lx, ly), 0)
    return outside + inside


_coord = st.floats(-0.25, 0.25)
_edge = st.floats(0.02, 0.25)
_yaw = st.floats(-math.pi, math.pi)
MARGIN = 0.005  # m; sampling error is at most half a cell diagonal: 0.25/60 * 0.71 < 3 mm


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(_coord, _coord, _edge, _edge, _yaw, _coord, _coord, _edge, _edge, _yaw)
def test_sat_matches_brute_force(x1, y1, sx1, sy1, t1, x2, y2, sx2, sy2, t2):
    a, b = _box(x1, y1, sx1, sy1, t1), _box(x2, y2, sx2, sy2, t2)
    sd = _signed_distance(b, _sample_points(a))
    lowest = float(sd.min())
    # Skip boundary cases: keep only clear overlaps (a point of a deep inside b) or clear gaps.
    assume(lowest < -MARGIN or lowest > MARGIN)
    clearly_overlapping = lowest < -MARGIN
    assert shapes_overlap(a, b) == clearly_overlapping
    assert shapes_overlap(b, a) == clearly_overlapping
    assert (penetration(a, b) > MARGIN) == clearly_overlapping  # point depth d implies penetration >= d


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(_coord, _coord, _edge, _edge, _yaw, _coord, _coord, st.floats(0.01, 0.15))
def test_box_circle_matches_brute_force(x1, y1, sx1, sy1, t1, x2, y2, r):
    box = _box(x1, y1, sx1, sy1, t1)
    cyl = CylinderObstacle(shape="cylinder", position=(x2, y2), radius=r, height=0.1)
    # distance from the circle centre to the rectangle, by sampling the rectangle densely
    gap = float(np.hypot(*(_sample_points(box) - np.asarray(cyl.position)).T).min()) - r
    inside = float(_signed_distance(box, np.asarray([cyl.position]))[0]) < 0
    assume(inside or abs(gap) > MARGIN)
    assert shapes_overlap(box, cyl) == (inside or gap < 0)
    assert shapes_overlap(cyl, box) == (inside or gap < 0)


def test_penetration_values():
    a = _box(0, 0, 0.2, 0.2, 0)
    assert penetration(a, _box(0.15, 0, 0.2, 0.2, 0)) == pytest.approx(0.05)
    assert penetration(a, _box(0.2, 0, 0.2, 0.2, 0)) == pytest.approx(0.0)
    c1 = CylinderObstacle(shape="cylinder", position=(0, 0), radius=0.1, height=0.1)
    c2 = CylinderObstacle(shape="cylinder", position=(0.15, 0), radius=0.1, height=0.1)
    assert penetration(c1, c2) == pytest.approx(0.05)
    assert penetration(a, c2) == pytest.approx(0.05)
    # circle centre inside the box: depth to nearest edge plus radius
    assert penetration(a, CylinderObstacle(shape="cylinder", position=(0.08, 0), radius=0.01, height=0.1)) == (
        pytest.approx(0.03)
    )


def test_scene_constructed_in_python_validates_overlap():
    with pytest.raises(ValidationError, match=r"obstacles\[1\]: overlaps obstacles\[0\]"):
        Scene(
            table=Table(height=0.7),
            target=Target(position=(0, 0)),
            obstacles=(_box(0.3, 0, 0.1, 0.1, 0), _box(0.35, 0.02, 0.1, 0.1, 0.5)),
        )


def test_save_failure_leaves_nothing_and_names_the_file(tmp_path):
    path = tmp_path / "s.yaml"
    path.mkdir()  # the rename onto a (non-empty) directory fails
    (path / "keep").write_text("x")
    with pytest.raises(SceneError, match=r"s\.yaml: cannot write file"):
        save_scene(load_default_scene(), path)
    assert sorted(os.listdir(tmp_path)) == ["s.yaml"]  # the temporary was removed
    assert sorted(os.listdir(path)) == ["keep"]


def test_grid_too_large_to_compute_is_one_line(capsys):
    from ease_of_reach.cli import main
    from ease_of_reach.scene import MAX_GRID_CELLS

    with pytest.raises(SceneError, match=r"grid\.cells: at most 200 cells a side"):
        scene_from_dict({**base(), "grid": {"cells": 10**8}})
    assert scene_from_dict({**base(), "grid": {"cells": MAX_GRID_CELLS}}).grid.cells == MAX_GRID_CELLS
    assert main(["exact", "default", "--cells", str(10**8), "--out", "/nonexistent/never"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "at most 200 cells a side" in err


def test_target_off_the_table_is_one_line():
    d = base()
    d["table"] = {"height": 0.75, "footprint": {"center": [0.4, 0.0], "size": [0.9, 1.4], "yaw": 0.0}}
    d["target"] = {"position": [-0.2, 0.0]}  # the table's near edge is x = -0.05
    with pytest.raises(SceneError, match=r"target\.position: stands off the table"):
        scene_from_dict(d)
    d["target"] = {"position": [-0.04, 0.0]}
    assert scene_from_dict(d).target.position == (-0.04, 0.0)


# -- target shapes ------------------------------------------------------------------------------------


def test_box_target_round_trips_and_has_its_height():
    d = base()
    d["target"] = {"shape": "box", "position": [0.0, 0.0], "size": [0.06, 0.06, 0.15], "yaw": 0.3}
    s = scene_from_dict(d)
    assert s.target.height == pytest.approx(0.15) and s.target.radius is None
    assert s.target.grasp_z == pytest.approx(0.075)
    assert scene_from_dict(s.to_dict()) == s
    # the cup's entry is what it always was
    assert load_default_scene().to_dict()["target"].keys() == {"position", "radius", "height"}


def test_box_target_overlap_is_its_rectangle():
    d = base()
    d["obstacles"] = [{"shape": "box", "position": [0.08, 0.0], "size": [0.1, 0.1, 0.1]}]
    d["target"] = {"shape": "box", "position": [0.0, 0.0], "size": [0.06, 0.06, 0.15]}
    assert scene_from_dict(d)  # 0.03 + 0.05 = 0.08: touching
    d["target"]["yaw"] = math.pi / 4  # its corner now reaches 0.042 m
    with pytest.raises(SceneError, match=r"obstacles\[0\]: overlaps the target"):
        scene_from_dict(d)


@pytest.mark.parametrize("target, field, fragment", [
    ({"shape": "box", "position": [0, 0]}, "target.size", "needs size"),
    ({"shape": "box", "position": [0, 0], "size": [0.1, 0.1, 0.1], "radius": 0.04}, "target.radius", "no radius"),
    ({"shape": "box", "position": [0, 0], "size": [0.1, 0.1, 0.1], "height": 0.2}, "target.height", "size[2]"),
    ({"position": [0, 0], "size": [0.1, 0.1, 0.1]}, "target.size", "cylinder"),
    ({"position": [0, 0], "yaw": 0.5}, "target.yaw", "only a box"),
    ({"position": [0, 0], "grasp_height": 0.2}, "target.grasp_height", "above the target's top"),
    ({"shape": "sphere", "position": [0, 0]}, "target.shape", "'cylinder' or 'box'"),
    ({"position": [0, 0], "weight": 0}, "target.weight", "> 0"),
])
def test_bad_target_fields_are_one_line(tmp_path, target, field, fragment):
    d = base()
    d["target"] = target
    path = write(tmp_path, json.dumps(d), "scene.json")
    expect_error(path, field, fragment)


def test_grasp_height_moves_the_grasp_point():
    from ease_of_reach.grasps import grasp_point

    d = base()
    d["target"]["grasp_height"] = 0.03
    assert grasp_point(scene_from_dict(d))[2] == pytest.approx(0.78)
    assert grasp_point(scene_from_dict(base()))[2] == pytest.approx(0.81)


def test_a_misspelt_required_field_is_named_beside_the_missing_one(tmp_path):
    """``table: {heigth: 0.75}``: the missing ``table.height`` is reported with the unknown field beside
    it (a misspelling, not an omission), in one line."""
    from ease_of_reach.errors import SceneError
    from ease_of_reach.scene import load_scene

    p = tmp_path / "typo.yaml"
    p.write_text("table: {heigth: 0.75}\ntarget: {position: [0, 0]}\n")
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert str(e.value) == f"{p}: table.height: field required (table.heigth is there, an unknown field: a misspelling?)"
    p.write_text("table: {}\ntarget: {position: [0, 0]}\n")  # nothing beside it: the plain words
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert str(e.value) == f"{p}: table.height: field required"
    # an unknown field where nothing is missing: the known field it is closest to, if one is close
    for text, said in (("target: {position: [0, 0], heigth: 0.12}", "target.heigth: unknown field (a misspelling of height?)"),
                       ("target: [{position: [0, 0], raduis: 0.04}]", "target[0].raduis: unknown field (a misspelling of radius?)"),
                       ("target: {position: [0, 0]}\nobstacles: [{shape: box, position: [0.3, 0.1], size: [0.1, 0.1, 0.1], "
                        "yaww: 0.2}]", "obstacles[0].yaww: unknown field (a misspelling of yaw?)"),
                       ("target: {position: [0, 0], colour: red}", "target.colour: unknown field")):
        p.write_text("table: {height: 0.75}\n" + text + "\n")
        with pytest.raises(SceneError) as e:
            load_scene(p)
        assert str(e.value) == f"{p}: {said}"
