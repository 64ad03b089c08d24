"""The real-time estimate (the paper's Eq. 4): ERS_est = max(0, ERS(p, ∅) − Σ_i B(p, c, o_i)).

Uses the shipped blocking model and empty-scene map; no exact engine runs here (the whole file takes
a few seconds).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ease_of_reach.cli import main
from ease_of_reach.errors import ErsError, SceneError
from ease_of_reach.estimate import EmptyMap, ers_estimate_at, estimate, load_model
from ease_of_reach.grasps import approach_directions
from ease_of_reach.grid import ErsMap
from ease_of_reach.scene import default_scene_path, load_default_scene, scene_from_dict

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@pytest.fixture(scope="module")
def default_scene():
    return load_default_scene()


@pytest.fixture(scope="module")
def empty_map():
    return EmptyMap.load()


@pytest.fixture(scope="module")
def model():
    return load_model()


@pytest.fixture(scope="module")
def eq4_model():
    return both_models()[1]


def both_models():
    """The shipped models: the default (per-direction) and the paper's Eq. 4."""
    from ease_of_reach.estimate import shipped_model_path

    return load_model(), load_model(shipped_model_path(None, "eq4"))


def with_obstacles(obstacles, **overrides):
    """The default scene with ``obstacles`` (and other top-level fields replaced)."""
    d = load_default_scene().to_dict()
    d["obstacles"] = list(obstacles)
    d.update(overrides)
    return scene_from_dict(d)


# ---------------------------------------------------------------------------------------------
# Random obstacle sets: 1-8 non-overlapping boxes / cylinders 0.15-0.8 m from the cup.
# ---------------------------------------------------------------------------------------------

@st.composite
def obstacle_dicts(draw):
    r = draw(st.floats(0.15, 0.8))
    th = draw(st.floats(-math.pi, math.pi))
    pos = [r * math.cos(th), r * math.sin(th)]
    if draw(st.booleans()):
        return {"shape": "box", "position": pos,
                "size": [draw(st.floats(0.03, 0.25)), draw(st.floats(0.03, 0.25)), draw(st.floats(0.05, 0.35))],
                "yaw": draw(st.floats(-math.pi, math.pi))}
    return {"shape": "cylinder", "position": pos, "radius": draw(st.floats(0.015, 0.13)),
            "height": draw(st.floats(0.05, 0.35))}


def non_overlapping(candidates):
    """Keep the candidates (in order) that the scene model accepts together: a valid obstacle list."""
    kept = []
    for o in candidates:
        try:
            with_obstacles([*kept, o])
        except SceneError:
            continue
        kept.append(o)
    return kept


obstacle_sets = st.lists(obstacle_dicts(), min_size=1, max_size=12).map(non_overlapping).filter(
    lambda k: 1 <= len(k) <= 8)


# ---------------------------------------------------------------------------------------------
# The empty scene and the map's layout.
# ---------------------------------------------------------------------------------------------

def test_no_obstacles_equals_shipped_empty_map(default_scene, empty_map):
    m = estimate(default_scene.empty())
    assert m.kind == "estimate"
    assert m.ers.shape == empty_map.ers.shape == (20, 20)
    np.testing.assert_allclose(m.x, empty_map.map.x, atol=1e-12)
    np.testing.assert_allclose(m.y, empty_map.map.y, atol=1e-12)
    # At the shipped grid the bilinear interpolation returns the nodes (up to rounding of fx, fy).
    np.testing.assert_allclose(m.ers, empty_map.ers, rtol=0, atol=1e-12)
    assert (m.ers > 0).any() and m.ers.max() <= 1.0 + 1e-12
    assert m.cdgt is None
    assert m.cdgt_max_empty == empty_map.cdgt_max_empty


def test_map_layout_is_iy_ix_at_cell_centres(default_scene):
    m = estimate(default_scene)
    assert isinstance(m, ErsMap)
    assert isinstance(m.ers, np.ndarray) and m.ers.dtype == float
    n, s = default_scene.grid.cells, default_scene.grid.spacing
    cx, cy = default_scene.target.position
    expected = (np.arange(n) - (n - 1) / 2) * s
    np.testing.assert_allclose(m.x, cx + expected, atol=1e-12)
    np.testing.assert_allclose(m.y, cy + expected, atol=1e-12)
    assert m.shape == (len(m.y), len(m.x))
    # ers[iy, ix] is the estimate at (x[ix], y[iy]); the default scene is not symmetric in x <-> y.
    assert not np.allclose(m.ers, m.ers.T)
    rng = np.random.default_rng(0)
    from ease_of_reach.estimate import estimator, rounded_count

    est = estimator(scene=default_scene)
    for iy, ix in rng.integers(0, n, size=(25, 2)):
        v = ers_estimate_at(default_scene, np.array([[m.x[ix], m.y[iy]]]))
        assert m.ers[iy, ix] == pytest.approx(rounded_count(est, v)[0], abs=1e-12)  # the map: whole directions
        assert abs(m.ers[iy, ix] - v[0]) <= 0.5 / est.cdgt_max_empty + 1e-12
    np.testing.assert_allclose(m.directions, approach_directions())
    assert m.seconds >= 0


def test_matches_eq4_computed_independently(default_scene, empty_map, eq4_model):
    """max(0, E(p) − Σ A·exp(−|p − o|² / 2σ²)) with A, σ from the model's tables at (dist(o, c), size(o))."""
    model = eq4_model.gaussian  # the learned tables
    m = estimate(default_scene, eq4_model)
    X, Y = np.meshgrid(m.x, m.y)
    c = np.asarray(default_scene.target.position)
    total = np.zeros_like(X)
    for o in default_scene.obstacles:
        d = math.hypot(o.position[0] - c[0], o.position[1] - c[1])
        A, sigma = model.predict(np.array([[d, o.size_m]]))[0]
        centre = o.position if model.centre == "obstacle" else c
        total += A * np.exp(-((X - centre[0]) ** 2 + (Y - centre[1]) ** 2) / (2 * sigma ** 2))
    expected = np.maximum(0.0, empty_map.ers - total)  # the default grid is the shipped grid
    # ... and 0 where the arm's base link stands in an obstacle (blocking/footprint.py)
    from ease_of_reach.blocking.footprint import base_regions, blocked

    regions = base_regions(default_scene, eq4_model.provenance_["arm"]["base_ring"], 0.01)
    inside = blocked(regions, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    assert inside.any() and (expected[inside] > 0).any()  # the rule changes something here
    expected[inside] = 0.0
    np.testing.assert_allclose(m.ers, expected, atol=1e-9)
    assert (m.ers < empty_map.ers - 1e-6).any()  # the obstacles block something


# ---------------------------------------------------------------------------------------------
# Properties over random scenes.
# ---------------------------------------------------------------------------------------------

@SETTINGS
@given(obstacle_sets)
def test_never_above_empty_and_never_negative(obstacles):
    scene = with_obstacles(obstacles)
    for model in both_models():
        m = estimate(scene, model)
        e = estimate(scene.empty(), model)
        assert m.ers.shape == e.ers.shape
        assert np.isfinite(m.ers).all()
        assert (m.ers >= 0.0).all()
        assert (m.ers <= e.ers + 1e-12).all()


@SETTINGS
@given(obstacle_sets)
def test_adding_an_obstacle_never_raises_the_estimate(obstacles):
    for model in both_models():
        prev = estimate(with_obstacles([]), model).ers
        for k in range(1, len(obstacles) + 1):
            cur = estimate(with_obstacles(obstacles[:k]), model).ers
            assert (cur <= prev + 1e-12).all(), f"obstacle {k - 1} raised ERS_est by {float((cur - prev).max())}"
            prev = cur


@SETTINGS
@given(obstacle_sets, st.randoms(use_true_random=False))
def test_obstacle_order_does_not_matter(obstacles, rnd):
    shuffled = list(obstacles)
    rnd.shuffle(shuffled)
    for model in both_models():
        np.testing.assert_allclose(estimate(with_obstacles(shuffled), model).ers,
                                   estimate(with_obstacles(obstacles), model).ers, atol=1e-12)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(obstacle_sets, st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_translation_invariant(obstacles, tx, ty):
    """Moving the cup, the obstacles (and so the grid, centred on the cup) together changes no value."""
    base = with_obstacles(obstacles)
    moved_obs = [dict(o, position=[o["position"][0] + tx, o["position"][1] + ty]) for o in obstacles]
    d = base.to_dict()
    d["target"]["position"] = [tx, ty]
    d["obstacles"] = moved_obs
    if d["table"].get("footprint"):  # the table moves with them
        c = d["table"]["footprint"]["center"]
        d["table"]["footprint"]["center"] = [c[0] + tx, c[1] + ty]
    moved = scene_from_dict(d)
    for model in both_models():
        a, b = estimate(base, model), estimate(moved, model)
        np.testing.assert_allclose(b.x, a.x + tx, atol=1e-12)
        np.testing.assert_allclose(b.y, a.y + ty, atol=1e-12)
        np.testing.assert_allclose(b.ers, a.ers, atol=1e-9)


@pytest.mark.parametrize("pos", [[3.0, 0.0], [-3.0, 0.0], [0.0, 3.0], [2.2, -2.2]])
@pytest.mark.parametrize("size", [0.1, 0.3])
def test_far_obstacle_changes_almost_nothing(default_scene, pos, size):
    near = [o.model_dump() for o in default_scene.obstacles]
    far = {"shape": "box", "position": pos, "size": [size, size, 0.2], "yaw": 0.0}
    for model in both_models():
        a = estimate(with_obstacles(near), model).ers
        b = estimate(with_obstacles([*near, far]), model).ers
        assert (b <= a + 1e-12).all()
        assert np.abs(b - a).max() < 1e-6
        e = estimate(default_scene.empty(), model).ers
        assert np.abs(estimate(with_obstacles([far]), model).ers - e).max() < 1e-6


def test_blocking_everything_gives_zero_not_negative():
    """Many big obstacles around the cup: Eq. 4's sum of blocking functions exceeds ERS(∅) and max(0, ·)
    clips; the per-direction model loses every direction to the hands' sweeps."""
    obstacles = [{"shape": "cylinder", "position": [0.3 * math.cos(a), 0.3 * math.sin(a)], "radius": 0.09,
                  "height": 0.3} for a in np.linspace(0, 2 * math.pi, 8, endpoint=False)]
    for model in both_models():
        m = estimate(with_obstacles(obstacles), model)
        assert (m.ers >= 0).all()
        e = estimate(with_obstacles([]), model).ers
        assert m.ers.sum() < 0.5 * e.sum()
        assert (m.ers == 0).sum() > (e == 0).sum()  # zero on cells that were reachable


def test_explicit_model_and_empty_arguments(default_scene, model, eq4_model, empty_map):
    from ease_of_reach.blocking.directional import DirectionalModel
    from ease_of_reach.blocking.model import BlockingModel
    from ease_of_reach.estimate import Eq4Estimator

    assert isinstance(model, DirectionalModel) and isinstance(eq4_model, Eq4Estimator)
    assert isinstance(eq4_model.gaussian, BlockingModel) and eq4_model.kind == "eq4" and model.kind == "recheck"
    # a map shows the re-check's count rounded to whole directions, Eq. 4's estimate as it is
    assert model.counts_directions and not eq4_model.counts_directions
    a = estimate(default_scene)
    b = estimate(default_scene, model=model, empty=empty_map)
    np.testing.assert_array_equal(a.ers, b.ers)
    c = estimate(default_scene, model=eq4_model, empty=empty_map)
    assert not np.allclose(a.ers, c.ers)  # two different estimators
    # the per-direction model carries its own empty map, the same exact map as the shipped one
    np.testing.assert_allclose(model.empty.ers(), empty_map.ers, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# A finer grid.
# ---------------------------------------------------------------------------------------------

def test_fine_grid_interpolates_the_empty_maps(default_scene, empty_map, model):
    """With no obstacle the estimate on a 1 cm grid is the bilinear interpolation of the empty map's fine
    map (2 cm cells, the same engine: DirectionalEmpty); a model without one, of the coarse map."""

    from scipy.interpolate import RegularGridInterpolator

    fine = scene_from_dict({**default_scene.empty().to_dict(), "grid": {"cells": 200, "spacing": 0.01}})
    m = estimate(fine)
    assert m.ers.shape == (200, 200)
    np.testing.assert_allclose(m.x, (np.arange(200) - 99.5) * 0.01, atol=1e-12)
    X, Y = np.meshgrid(m.x, m.y)
    P = np.column_stack([X.ravel(), Y.ravel()])
    coarse_model = model.with_empty(model.empty.on_cells())
    cx, cy = np.asarray(empty_map.map.x), np.asarray(empty_map.map.y)
    E = empty_map.ers
    e = model.empty
    cup = np.asarray(default_scene.target.position)
    F = e.fine.sum(axis=0) / e.cdgt_max_empty
    for est, gx, gy, G in ((model, e.fdx + cup[0], e.fdy + cup[1], F), (coarse_model, cx, cy, E)):
        ers = ers_estimate_at(fine, P, est).reshape(X.shape)  # the estimator's own values (the map rounds them)
        inside_x = (m.x >= gx[0]) & (m.x <= gx[-1])
        inside_y = (m.y >= gy[0]) & (m.y <= gy[-1])
        # Inside the map: exactly the bilinear interpolation of its values...
        interp = RegularGridInterpolator((gy, gx), G, method="linear")
        Yi, Xi = np.meshgrid(m.y[inside_y], m.x[inside_x], indexing="ij")
        ref = interp(np.stack([Yi.ravel(), Xi.ravel()], -1)).reshape(Yi.shape)
        np.testing.assert_allclose(ers[np.ix_(inside_y, inside_x)], ref, atol=1e-12)
        # ... so between the four surrounding values.
        for iy in np.nonzero(inside_y)[0][::7]:
            for ix in np.nonzero(inside_x)[0][::7]:
                j = min(np.searchsorted(gy, m.y[iy]), len(gy) - 1)
                i = min(np.searchsorted(gx, m.x[ix]), len(gx) - 1)
                block = G[max(j - 1, 0):j + 1, max(i - 1, 0):i + 1]
                assert block.min() - 1e-12 <= ers[iy, ix] <= block.max() + 1e-12
        # Beyond the map's edge it fades towards 0, never above the edge value.
        outside = ~inside_x
        edge = np.maximum(G[:, 0].max(), G[:, -1].max())
        assert (ers[:, outside] <= edge + 1e-12).all()
        assert (ers >= 0).all()
    # The coarse map is the fine one's at its cells.
    np.testing.assert_array_equal(F[2::5, 2::5], E)


def test_fine_grid_with_obstacles_agrees_with_coarse_at_shared_points(default_scene):
    """191 cells of 0.01 m contain every 0.1 m cell centre (every 10th point): same values there."""
    coarse = estimate(default_scene)
    fine = estimate(scene_from_dict({**default_scene.to_dict(), "grid": {"cells": 191, "spacing": 0.01}}))
    np.testing.assert_allclose(fine.x[::10], coarse.x, atol=1e-12)
    np.testing.assert_allclose(fine.ers[::10, ::10], coarse.ers, atol=1e-9)
    assert (fine.ers >= 0).all()


# ---------------------------------------------------------------------------------------------
# The Python API of the issue: ease_of_reach.load_scene(path), ease_of_reach.estimate(scene).
# ---------------------------------------------------------------------------------------------

def test_top_level_api(tmp_path):
    import ease_of_reach

    assert hasattr(ease_of_reach, "load_scene"), "missing export: ease_of_reach.load_scene"
    assert callable(getattr(ease_of_reach, "estimate", None)), "missing export: ease_of_reach.estimate"
    from ease_of_reach import estimate as api_estimate
    from ease_of_reach import load_scene as api_load_scene

    scene = api_load_scene(default_scene_path())
    m = api_estimate(scene)
    assert isinstance(m, ErsMap) and m.ers.shape == (20, 20)
    np.testing.assert_array_equal(m.ers, estimate(load_default_scene()).ers)
    # the submodule stays importable by its full name
    import importlib

    mod = importlib.import_module("ease_of_reach.estimate")
    assert mod.EmptyMap is EmptyMap


# ---------------------------------------------------------------------------------------------
# The command line.
# ---------------------------------------------------------------------------------------------

def test_cli_estimate_writes_map_and_heatmap(tmp_path, capsys):
    out = tmp_path / "est"
    assert main(["estimate", "default", "--out", str(out)]) == 0
    d = json.loads((out / "map.json").read_text())
    for key in ("kind", "x", "y", "ers", "cdgt", "cdgt_max_empty", "directions", "seconds"):
        assert key in d, key
    assert d["kind"] == "estimate"
    assert d["cdgt"] is None
    assert isinstance(d["cdgt_max_empty"], int) and d["cdgt_max_empty"] > 0
    assert len(d["x"]) == len(d["y"]) == 20
    assert np.asarray(d["ers"]).shape == (20, 20)
    assert len(d["directions"]) == len(approach_directions())
    assert d["seconds"] >= 0
    np.testing.assert_allclose(np.asarray(d["ers"]), estimate(load_default_scene()).ers, atol=1e-12)
    assert (out / "heatmap.png").read_bytes()[:8] == PNG_MAGIC
    # the map reads back
    m = ErsMap.load(out / "map.json")
    assert m.kind == "estimate" and m.cdgt is None
    assert "ERS_est" in capsys.readouterr().out


def test_cli_estimate_grid_override(tmp_path):
    out = tmp_path / "fine"
    assert main(["estimate", "default", "--out", str(out), "--cells", "40", "--spacing", "0.05"]) == 0
    d = json.loads((out / "map.json").read_text())
    assert np.asarray(d["ers"]).shape == (40, 40)


def test_cli_estimate_with_explicit_good_model(tmp_path):
    from ease_of_reach.estimate import shipped_model_path

    for name in ("recheck", "eq4"):
        out = tmp_path / name
        assert main(["estimate", "default", "--out", str(out), "--model", str(shipped_model_path(None, name))]) == 0
        kind = json.loads((out / "map.json").read_text())["model"]["kind"]
        assert kind == name


def test_cli_model_words_name_the_shipped_models(tmp_path):
    # each estimator's name, and the re-check's former name (scripts written before keep working)
    for word, kind in (("eq4", "eq4"), ("recheck", "recheck"), ("directional", "recheck")):
        out = tmp_path / word
        assert main(["estimate", "default", "--out", str(out), "--model", word]) == 0
        assert json.loads((out / "map.json").read_text())["model"]["kind"] == kind


BAD_MODELS = {
    "garbage.json": b"\x00\x01 this is not json {{{",
    "not-utf8.json": b"\xff\xfe\xfa\x80",
    "list.json": b"[1, 2, 3]\n",
    "wrong-format.json": json.dumps({"format": "something.else", "version": 1}).encode(),
    "no-format.json": json.dumps({"kind": "estimate", "x": [0, 1], "y": [0, 1], "ers": [[0, 0], [0, 0]]}).encode(),
    "bad-version.json": json.dumps({"format": "ease_of_reach.blocking_model", "version": 99}).encode(),
    "empty.json": b"",
}


@pytest.mark.parametrize("name", sorted(BAD_MODELS))
def test_cli_estimate_bad_model_exits_2_one_line(tmp_path, capsys, name):
    bad = tmp_path / name
    bad.write_bytes(BAD_MODELS[name])
    out = tmp_path / "out"
    code = main(["estimate", "default", "--out", str(out), "--model", str(bad)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("ers: error:")
    assert str(bad) in lines[0]
    assert "Traceback" not in err
    assert not (out / "map.json").exists()


def test_cli_estimate_missing_or_directory_model(tmp_path, capsys):
    for path in (tmp_path / "nope.json", tmp_path):
        code = main(["estimate", "default", "--out", str(tmp_path / "o"), "--model", str(path)])
        err = capsys.readouterr().err
        assert code == 2
        assert len(err.strip().splitlines()) == 1 and str(path) in err


def test_load_model_bad_file_raises_ers_error(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ErsError, match="bad.json"):
        load_model(bad)


def test_training_geometry_matches_the_dataset_and_mismatches_are_reported(tmp_path, capsys):
    from ease_of_reach.blocking.training_scene import TARGET
    from ease_of_reach.estimate import TRAINED_CUP_HEIGHT, TRAINED_CUP_RADIUS, training_mismatch

    assert (TARGET["radius"], TARGET["height"]) == (TRAINED_CUP_RADIUS, TRAINED_CUP_HEIGHT)
    assert training_mismatch(load_default_scene()) == []
    d = load_default_scene().to_dict()
    d["target"]["radius"] = 0.025  # a 5 cm bottle: measured (benchmarks/ur5_bottle_are.py)
    assert training_mismatch(scene_from_dict(d)) == []
    d["target"]["radius"] = 0.02
    assert [m.split(";")[0] for m in training_mismatch(scene_from_dict(d))] == [
        "target: a cylinder of radius 0.02 m and height 0.12 m"]
    assert "the estimate was measured on targets" in training_mismatch(scene_from_dict(d))[0]
    # the ranges are the JACO's: another arm's line says whose they are
    assert "measured with the JACO (not this arm)" in training_mismatch(scene_from_dict({**d, "arm": {"name": "ur5"}}))[0]
    d["target"]["radius"] = 0.06
    d["arm"] = {"base_height": d["table"]["height"] + 0.1}
    scene_file = tmp_path / "odd.json"
    scene_file.write_text(json.dumps(d))
    msgs = training_mismatch(scene_from_dict(d))
    assert [m.split(":")[0] for m in msgs] == ["target", "arm.base_height"]
    out = tmp_path / "est"
    assert main(["estimate", str(scene_file), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert sum(line.startswith(f"ers: warning: {scene_file}: ") for line in err) == 2  # naming the file
    assert any("exact empty-scene map of this target and mount" in line for line in err)  # computed once, said
    assert json.loads((out / "map.json").read_text())["warnings"] == msgs
    assert main(["place", str(scene_file), "--out", str(tmp_path / "place")]) == 0  # place.json keeps them too
    assert json.loads((tmp_path / "place" / "place.json").read_text())["warnings"] == msgs


def test_a_model_of_another_arm_or_no_model_for_the_arm_is_a_one_line_error(tmp_path, capsys):
    # no model ships for an arm file of the user's (the Panda's file under another name): say so and how
    from ease_of_reach.arm.catalog import describe_arm

    copy = tmp_path / "pandac.yaml"
    copy.write_text(describe_arm("panda").source.read_text().replace("name: panda", "name: pandac"))
    # a kind no first use trains, asked for by name (with no --model, or --model recheck, the command line
    # trains one on first use: test_arms_files)
    assert main(["estimate", "default", "--arm", str(copy), "--model", "eq4", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no Eq. 4 model ships for the arm 'pandac'" in err and len(err.splitlines()) == 1
    # the JACO's model for the Panda: refused, naming both arms
    from ease_of_reach.estimate import shipped_model_path

    assert main(["place", "default", "--arm", "panda", "--model", str(shipped_model_path(None)),
                 "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err.strip()
    assert "trained for the arm 'jaco'" in err and "'panda'" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "a").exists() and not (tmp_path / "b" / "place.json").exists()


def test_map_json_keeps_the_unrounded_count(default_scene, tmp_path):
    from ease_of_reach.grid import ErsMap

    m = estimate(default_scene, provenance=True)
    m.save(tmp_path / "map.json")
    back = ErsMap.load(tmp_path / "map.json")
    raw = np.asarray(back.meta["cdgt_est"])
    np.testing.assert_allclose(np.round(raw) / m.cdgt_max_empty, m.ers, atol=1e-12)
    assert raw.max() > 3  # a count, not an ERS
    # the grasp re-check learns nothing: at its own cells every direction is 0 or 1, so is the count
    np.testing.assert_allclose(raw, np.round(raw), atol=1e-9)


def test_memo_keeps_each_kind_within_its_bound_least_recently_used_out():
    from ease_of_reach.memo import Memo

    m = Memo({"a": 2, "b": 1})
    calls = []
    for k in (1, 2, 1, 3):  # 1 is used again before 3 comes: 2 goes
        m.get("a", k, lambda k=k: calls.append(k) or k * 10)
    assert calls == [1, 2, 3] and m.size("a") == 2
    assert m.peek("a", 2) is None and m.peek("a", 1) == 10 and m.peek("a", 3) == 30
    m.put("b", "x", None)  # None is a value like any other
    assert m.peek("b", "x", "missing") is None and m.size("b") == 1
    m.put("b", "y", 1)
    assert m.peek("b", "x", "missing") == "missing"  # its own kind's bound only
    assert m.get("a", [1, 2], lambda: "fresh") == "fresh" and m.size("a") == 2  # unhashable: computed, not kept
    import copy
    import pickle

    for c in (copy.deepcopy(m), pickle.loads(pickle.dumps(m))):  # a copy starts empty, its bounds kept
        assert c.bounds == m.bounds and c.size("a") == 0 and c.get("a", 1, lambda: 5) == 5
    m.clear()
    assert m.size("a") == m.size("b") == 0


def protocol_members() -> set:
    """Every name the estimator protocol declares, attributes and methods alike."""
    from ease_of_reach.blocking.estimator import Estimator

    return set(Estimator.__annotations__) | {n for n in vars(Estimator) if not n.startswith("_")}


def test_every_estimator_has_what_the_protocol_declares():
    """Callers read an estimator through the protocol alone: both shipped kinds have every declared
    member, and so has the Eq. 4 estimator built for a scene of another target (the re-check's:
    test_targets.py), a new object (its own memo) that knows which estimator it was built from."""
    from ease_of_reach.estimate import estimator

    members = protocol_members()
    assert {"cell_centres", "engine_options", "specialised_from", "memo", "on_own_empty", "prepare"} <= members
    # test_targets.py's bottle: its empty map is computed once per test run
    bottle = scene_from_dict({**load_default_scene().to_dict(), "target": {
        "shape": "cylinder", "position": [0.0, 0.0], "radius": 0.03, "height": 0.18}})
    eq4 = load_model("eq4")
    own = estimator(eq4, scene=bottle)
    assert own is not eq4 and own.specialised_from is eq4 and own.memo is not eq4.memo
    assert estimator(eq4, scene=bottle) is own  # kept in the model's memo
    for est in (load_model(), eq4, own):
        assert est is own or est.specialised_from is None
        missing = sorted(n for n in members if not hasattr(est, n))
        assert not missing, (type(est).__name__, missing)
    np.testing.assert_allclose(own.cell_centres[0], eq4.cell_centres[0])  # the model's grid, the scene's map
