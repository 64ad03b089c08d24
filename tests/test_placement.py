"""Wheelchair placement: chosen poses are possible (checked independently), consistent and well spread.

The exact engine runs twice (``verify`` and ``ers place --verify``, ~2 s each); everything else uses the
shipped estimate. Random scenes use a coarser search than the default to keep the file fast.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ease_of_reach.cli import main
from ease_of_reach.estimate import ers_estimate_at
from ease_of_reach.placement import (Placement, PlacementOptions, Pose, chair_from_base, footprint_corners, place_report,
                                     place, pose_is_free, robust_ers)
from ease_of_reach.exact import verify
from ease_of_reach.scene import load_default_scene, scene_from_dict
from ease_of_reach.errors import ErsError, SceneError

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
COARSE = PlacementOptions(xy_step=0.04, yaws=12)


# ---------------------------------------------------------------------------------------------
# An independent overlap test: sample points of one shape, see whether any lies inside the other.
# ---------------------------------------------------------------------------------------------

def rect_samples(cx, cy, yaw, hx, hy, step=0.005):
    """Points covering an oriented rectangle (interior grid plus a dense boundary), world frame."""
    nx, ny = max(2, int(math.ceil(2 * hx / step)) + 1), max(2, int(math.ceil(2 * hy / step)) + 1)
    u, v = np.meshgrid(np.linspace(-hx, hx, nx), np.linspace(-hy, hy, ny))
    c, s = math.cos(yaw), math.sin(yaw)
    return np.stack([cx + c * u.ravel() - s * v.ravel(), cy + s * u.ravel() + c * v.ravel()], -1)


def circle_samples(cx, cy, r, step=0.005):
    rr = np.linspace(0, r, max(2, int(math.ceil(r / step)) + 1))
    th = np.linspace(0, 2 * math.pi, max(16, int(math.ceil(2 * math.pi * r / step))), endpoint=False)
    R, T = np.meshgrid(rr, th)
    return np.stack([cx + R.ravel() * np.cos(T.ravel()), cy + R.ravel() * np.sin(T.ravel())], -1)


def inside_rect(pts, cx, cy, yaw, hx, hy, eps=1e-9):
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
    lx, ly = c * dx + s * dy, -s * dx + c * dy
    return (np.abs(lx) < hx - eps) & (np.abs(ly) < hy - eps)


def inside_circle(pts, cx, cy, r, eps=1e-9):
    return np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) < r - eps


def blockers(scene):
    """(kind, params) of every floor shape the wheelchair must avoid: the table footprint and the obstacles."""
    out = []
    fp = scene.table.footprint
    if fp is not None:
        out.append(("rect", (fp.center[0], fp.center[1], fp.yaw, fp.size[0] / 2, fp.size[1] / 2)))
    for o in scene.obstacles:
        if o.shape == "box":
            out.append(("rect", (o.position[0], o.position[1], o.yaw, o.size[0] / 2, o.size[1] / 2)))
        else:
            out.append(("circle", (o.position[0], o.position[1], o.radius)))
    return out


def brute_force_overlaps(scene, x, y, yaw, grow=0.0) -> list[str]:
    """Which floor shapes the footprint (grown by ``grow``) at pose (x, y, yaw) overlaps, by point sampling."""
    L, W = scene.wheelchair.size
    hx, hy = L / 2 + grow, W / 2 + grow
    chair_pts = rect_samples(x, y, yaw, hx, hy)
    hits = []
    for i, (kind, prm) in enumerate(blockers(scene)):
        if kind == "rect":
            a = inside_rect(chair_pts, *prm).any()
            b = inside_rect(rect_samples(*prm), x, y, yaw, hx, hy).any()
        else:
            a = inside_circle(chair_pts, *prm).any()
            b = inside_rect(circle_samples(*prm), x, y, yaw, hx, hy).any()
        if a or b:
            hits.append(f"{kind} #{i} {prm}")
    return hits


def test_brute_force_overlap_checker_itself():
    """The checker finds an overlap where there obviously is one and none where there is none."""
    scene = load_default_scene()  # table footprint x in [-0.05, 0.85], y in [-0.7, 0.7]
    L, W = scene.wheelchair.size
    assert brute_force_overlaps(scene, 0.0, 0.0, 0.0)  # the chair under the table
    assert not brute_force_overlaps(scene, -0.05 - L / 2 - 0.01, 0.0, 0.0)  # 1 cm in front of the edge
    assert brute_force_overlaps(scene, -0.05 - L / 2 + 0.01, 0.0, 0.0)  # 1 cm into it
    # agrees with pose_is_free on a sweep across the edge
    for gap in np.linspace(-0.1, 0.1, 21):
        x = -0.05 - L / 2 - gap
        free = bool(pose_is_free(scene, x, 0.3, 0.0)[0])
        if abs(gap) > 0.006:
            assert free == (not brute_force_overlaps(scene, x, 0.3, 0.0)), gap


# ---------------------------------------------------------------------------------------------
# Scenes.
# ---------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def default_scene():
    return load_default_scene()


@pytest.fixture(scope="module")
def default_placement(default_scene) -> Placement:
    return place(default_scene)


def random_scene(seed: int):
    """The default table and cup with 1-6 random obstacles, a random wheelchair, sometimes no table footprint."""
    rng = np.random.default_rng(seed)
    d = load_default_scene().to_dict()
    obstacles = []
    for _ in range(40):
        if len(obstacles) >= rng.integers(1, 7):
            break
        r, th = rng.uniform(0.15, 0.8), rng.uniform(-math.pi, math.pi)
        pos = [float(r * math.cos(th)), float(r * math.sin(th))]
        if rng.random() < 0.5:
            o = {"shape": "box", "position": pos, "size": [float(rng.uniform(0.05, 0.25)),
                 float(rng.uniform(0.05, 0.25)), 0.2], "yaw": float(rng.uniform(-math.pi, math.pi))}
        else:
            o = {"shape": "cylinder", "position": pos, "radius": float(rng.uniform(0.03, 0.12)), "height": 0.2}
        try:
            scene_from_dict({**d, "obstacles": [*obstacles, o]})
        except SceneError:
            continue
        obstacles.append(o)
    d["obstacles"] = obstacles
    d["wheelchair"] = {"size": [float(rng.uniform(0.8, 1.3)), float(rng.uniform(0.5, 0.8))],
                       "arm_offset": [float(rng.uniform(-0.3, 0.4)), float(rng.uniform(-0.4, 0.4))]}
    if seed % 2:
        d["table"]["footprint"] = None  # then only the obstacles constrain the wheelchair
    return scene_from_dict(d)


def poses(result: Placement) -> list[Pose]:
    return ([result.best] if result.best is not None else []) + list(result.runners_up)


def check_placement(scene, result: Placement, opts: PlacementOptions):
    """Every reported pose is possible, consistent, scored as reported, and well separated."""
    ps = poses(result)
    assert len(result.runners_up) <= opts.runners_up
    for p in ps:
        # free: the code's own test, also with the clearance the search used
        assert pose_is_free(scene, p.x, p.y, p.yaw, grow=0.0).all(), p
        assert pose_is_free(scene, p.x, p.y, p.yaw, grow=opts.clearance).all(), p
        # free: an independent point-sampling test (with a bit less than the clearance as margin)
        assert brute_force_overlaps(scene, p.x, p.y, p.yaw, grow=0.0) == [], p
        assert brute_force_overlaps(scene, p.x, p.y, p.yaw, grow=0.9 * opts.clearance) == [], p
        # base_xy is the arm base of the pose: world_T_chair · arm_offset, and chair_from_base inverts it
        ox, oy = scene.wheelchair.arm_offset
        c, s = math.cos(p.yaw), math.sin(p.yaw)
        assert p.base_xy[0] == pytest.approx(p.x + c * ox - s * oy, abs=1e-9)
        assert p.base_xy[1] == pytest.approx(p.y + s * ox + c * oy, abs=1e-9)
        ch = chair_from_base(scene, np.array([p.base_xy]), np.array([p.yaw]))[0]
        assert (ch[0], ch[1]) == (pytest.approx(p.x, abs=1e-9), pytest.approx(p.y, abs=1e-9))
        # the reported scores are the estimate and the robust estimate at the base
        assert p.ers == pytest.approx(float(ers_estimate_at(scene, np.array([p.base_xy]))[0]), abs=1e-9)
        assert p.robust_ers == pytest.approx(
            float(robust_ers(scene, np.array([p.base_xy]), opts.localisation_sigma)[0]), abs=1e-9)
        assert p.ers > 0 and p.robust_ers > 0
        assert -math.pi - 1e-9 <= p.yaw < math.pi + 1e-9
        assert math.hypot(p.base_xy[0] - scene.target.position[0],
                          p.base_xy[1] - scene.target.position[1]) <= opts.search_radius + 1e-9
    # separated by at least min_separation, in non-increasing robust score
    for i in range(len(ps)):
        for j in range(i):
            dist = math.hypot(ps[i].base_xy[0] - ps[j].base_xy[0], ps[i].base_xy[1] - ps[j].base_xy[1])
            assert dist >= opts.min_separation - 1e-9, (i, j, dist)
    # ranked by the robust score, a base at one of the estimate's cells raised by cell_preference
    from ease_of_reach.estimate import estimator
    from ease_of_reach.placement import at_cells

    c = np.asarray(scene.target.position, dtype=float)
    est = estimator(None, scene=scene)
    weight = lambda xy: 1.0 + opts.cell_preference * at_cells(scene, c, xy, est)  # noqa: E731
    rs = [p.robust_ers * weight(np.array([p.base_xy]))[0] for p in ps]
    assert rs == sorted(rs, reverse=True)
    # the best is the best candidate that is possible and reaches the cup
    BX, BY = np.meshgrid(result.base_x, result.base_y)
    grid = np.stack([BX.ravel(), BY.ravel()], -1)
    e = ers_estimate_at(scene, grid).reshape(BX.shape)
    inside = np.hypot(BX - scene.target.position[0], BY - scene.target.position[1]) <= opts.search_radius
    good = result.feasible & (e > 0) & inside
    if result.best is None:
        assert not good.any(), "reported infeasible although a possible pose has ERS_est > 0"
    else:
        rank = result.robust * weight(grid).reshape(BX.shape)
        assert result.best.robust_ers * weight(np.array([result.best.base_xy]))[0] == pytest.approx(
            float(rank[good].max()), abs=1e-12)


# ---------------------------------------------------------------------------------------------
# Tests.
# ---------------------------------------------------------------------------------------------

def test_default_scene_placement(default_scene, default_placement):
    r = default_placement
    assert r.best is not None
    assert len(r.runners_up) == PlacementOptions().runners_up
    assert r.robust.shape == r.feasible.shape == (len(r.base_y), len(r.base_x))
    check_placement(default_scene, r, PlacementOptions())
    # the arm base is on the near side of the table (x < -0.05) and the chair does not stand under it
    assert r.best.base_xy[0] < 0


def test_the_search_lattice_passes_through_every_cell_centre(default_scene, default_placement):
    """The candidate bases include every cell centre of the map within the search radius (the cells
    are where the map knows the ERS; a lattice laid from the cup passes 1 cm from each), also for a
    grid not centred on the cup and a step that does not divide the cells (then every cell still has a
    candidate within half a step)."""
    from ease_of_reach.placement import lattice_shift

    r = default_placement
    x, y = default_scene.grid_xy()
    c = np.asarray(default_scene.target.position[:2])
    near = lambda v, grid: np.min(np.abs(grid[None, :] - v[:, None]), axis=1)  # noqa: E731
    inside_x = x[np.abs(x - c[0]) < PlacementOptions().search_radius - 0.02]
    inside_y = y[np.abs(y - c[1]) < PlacementOptions().search_radius - 0.02]
    assert near(inside_x, r.base_x).max() < 1e-9 and near(inside_y, r.base_y).max() < 1e-9
    d = default_scene.to_dict()
    moved = scene_from_dict({**d, "grid": {**d["grid"], "center": [c[0] + 0.033, c[1] - 0.071]}})
    sx, sy = lattice_shift(moved, c, 0.02)
    gx, gy = moved.grid_xy()
    for g, s0, c0 in ((gx, sx, c[0]), (gy, sy, c[1])):
        assert abs(s0) <= 0.01 + 1e-12
        k = (g - c0 - s0) / 0.02
        np.testing.assert_allclose(k, np.round(k), atol=1e-9)
    sx, sy = lattice_shift(moved, c, 0.03)
    assert abs(sx) <= 0.015 + 1e-12 and abs(sy) <= 0.015 + 1e-12


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 6])
def test_random_scene_placement(seed):
    scene = random_scene(seed)
    r = place(scene, COARSE)
    check_placement(scene, r, COARSE)


def test_min_separation_option_is_respected(default_scene):
    opts = PlacementOptions(xy_step=0.04, yaws=12, runners_up=5, min_separation=0.3)
    r = place(default_scene, opts)
    check_placement(default_scene, r, opts)


def test_pose_is_free_and_footprint_corners(default_scene):
    L, W = default_scene.wheelchair.size
    C = footprint_corners(default_scene, -1.5, 0.0, 0.0)
    assert C.shape == (1, 4, 2)
    np.testing.assert_allclose(np.sort(C[0, :, 0]), [-1.5 - L / 2] * 2 + [-1.5 + L / 2] * 2)
    np.testing.assert_allclose(np.sort(C[0, :, 1]), [-W / 2] * 2 + [W / 2] * 2)
    G = footprint_corners(default_scene, -1.5, 0.0, 0.0, grow=0.1)
    assert np.ptp(G[0, :, 0]) == pytest.approx(L + 0.2)
    # vectorised: far away free, under the table not
    free = pose_is_free(default_scene, np.array([-2.0, 0.4]), np.array([0.0, 0.0]), np.array([0.3, 0.0]))
    assert free.tolist() == [True, False]


def test_infeasible_wheelchair_too_large():
    d = load_default_scene().to_dict()
    d["wheelchair"] = {"size": [3.0, 3.0]}
    scene = scene_from_dict(d)
    r = place(scene, COARSE)
    assert r.best is None
    assert r.runners_up == []
    check_placement(scene, r, COARSE)


def test_infeasible_table_too_large():
    d = load_default_scene().to_dict()
    d["table"]["footprint"] = {"center": [0.0, 0.0], "size": [3.5, 3.5], "yaw": 0.0}
    r = place(scene_from_dict(d), COARSE)
    assert r.best is None and r.runners_up == []
    assert not r.feasible.any()


def test_cli_place_infeasible_exits_1_plainly(tmp_path, capsys):
    d = load_default_scene().to_dict()
    d["wheelchair"] = {"size": [3.0, 3.0]}
    d["obstacles"] = []
    path = tmp_path / "huge-chair.json"
    path.write_text(json.dumps(d))
    out = tmp_path / "out"
    code = main(["place", str(path), "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 1
    assert "infeasible" in cap.out or "no wheelchair pose" in cap.out
    assert "Traceback" not in cap.out + cap.err
    assert len((cap.out + cap.err).strip().splitlines()) == 1
    j = json.loads((out / "place.json").read_text())
    assert j["feasible"] is False and j["best"] is None and j["runners_up"] == []


# ---------------------------------------------------------------------------------------------
# The robust score.
# ---------------------------------------------------------------------------------------------

def test_robust_score_bounded_by_the_estimate_around(default_scene):
    sigma = 0.03
    rng = np.random.default_rng(3)
    P = np.column_stack([rng.uniform(-0.9, 0.2, 200), rng.uniform(-0.8, 0.8, 200)])
    rob = robust_ers(default_scene, P, sigma)
    h = math.sqrt(3) * sigma  # the Gauss-Hermite nodes lie in the square [-h, h]^2 around p
    off = np.linspace(-h, h, 7)  # contains -h, 0, h
    OX, OY = np.meshgrid(off, off)
    around = np.stack([OX.ravel(), OY.ravel()], -1)
    for p, r in zip(P, rob):
        vals = ers_estimate_at(default_scene, p + around)
        assert vals.min() - 1e-12 <= r <= vals.max() + 1e-12
    assert (rob >= 0).all()


def test_robust_score_with_sigma_to_zero_is_the_point_estimate(default_scene):
    rng = np.random.default_rng(4)
    P = np.column_stack([rng.uniform(-0.9, 0.2, 300), rng.uniform(-0.8, 0.8, 300)])
    point = ers_estimate_at(default_scene, P)
    np.testing.assert_array_equal(robust_ers(default_scene, P, 0.0), point)
    for sigma in (1e-6, 1e-9):
        np.testing.assert_allclose(robust_ers(default_scene, P, sigma), point, atol=1e-4)
    r = place(default_scene, PlacementOptions(xy_step=0.04, yaws=12, localisation_sigma=1e-9))
    assert r.best.robust_ers == pytest.approx(r.best.ers, abs=1e-6)


# ---------------------------------------------------------------------------------------------
# The exact check of the chosen base, and the command line.
# ---------------------------------------------------------------------------------------------

def test_verify_default_placement(default_scene, default_placement):
    v = verify(default_scene, default_placement.best.base_xy, seed=0)
    assert v["cdgt"] > 0
    assert 0 < v["cdgt"] <= v["cdgt_max_empty"]
    assert v["ers"] == pytest.approx(v["cdgt"] / v["cdgt_max_empty"])
    assert v["base_xy"] == pytest.approx(list(default_placement.best.base_xy))
    assert len(v["statuses"]) == 17


def test_cli_place_default_with_verify(tmp_path, capsys):
    out = tmp_path / "place"
    assert main(["place", "default", "--out", str(out), "--verify"]) == 0
    j = json.loads((out / "place.json").read_text())
    assert j["feasible"] is True and j["estimator"] == "recheck"
    d = j["best"]["directions_est"]  # the estimate's chance for each approach direction at the arm base
    assert len(d) == 17 and all(0 <= v <= 1 for v in d)
    assert sum(d) == pytest.approx(j["best"]["ers"] * j["verify"]["cdgt_max_empty"], abs=1e-3)
    for key in ("x", "y", "yaw", "base_xy", "ers", "robust_ers"):
        assert key in j["best"], key
    assert len(j["best"]["base_xy"]) == 2
    assert isinstance(j["runners_up"], list) and len(j["runners_up"]) == PlacementOptions().runners_up
    assert j["verify"]["cdgt"] > 0
    assert (out / "placement.png").read_bytes()[:8] == PNG_MAGIC
    # the same pose as the Python API
    best = place(load_default_scene()).best
    assert j["best"]["base_xy"] == pytest.approx(list(best.base_xy))
    assert "verify: exact CDGT" in capsys.readouterr().out


def test_place_report_rerank_keeps_the_best_exact_pose_and_matches_place_json(default_scene, tmp_path):
    report = place_report(default_scene, rerank=True)
    checks = [r["verify"]["ers"] for r in report.reranked]
    assert len(report.reranked) == 1 + PlacementOptions().runners_up
    k = max(range(len(checks)), key=lambda i: (checks[i], -i))  # ties: the estimate's order
    assert report.verify == report.reranked[k]["verify"]
    assert list(report.placement.best.base_xy) == report.reranked[k]["pose"]["base_xy"]
    # the best and the runners-up are still the same four poses
    poses = sorted(tuple(r["pose"]["base_xy"]) for r in report.reranked)
    mine = sorted(tuple(p.base_xy) for p in [report.placement.best, *report.placement.runners_up])
    assert poses == mine
    d = report.to_dict()
    assert d["best"]["base_xy"] == list(report.placement.best.base_xy)
    assert len(d["best"]["directions_est"]) == 17
    # the CLI writes the same report
    assert main(["place", "default", "--out", str(tmp_path / "p"), "--rerank"]) == 0
    j = json.loads((tmp_path / "p" / "place.json").read_text())
    d.pop("seconds"), j.pop("seconds")
    assert j == json.loads(json.dumps(d))


def test_a_cell_centre_is_preferred_within_the_cell_preference():
    """The search prefers a base at one of the estimate's cells (where it is measured) over a base between
    cells whose robust score is less than ``cell_preference`` higher; with no preference the best robust
    score wins. In the default scene the two differ: the exact count between two cells of 12 directions
    is 11 there (docs/RESULTS.md, 2026-12-18)."""
    from ease_of_reach.estimate import estimator
    from ease_of_reach.placement import PlacementOptions, at_cells, place
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()
    c = np.asarray(scene.target.position, dtype=float)
    est = estimator(None, scene=scene)
    free = place(scene, PlacementOptions(cell_preference=0.0)).best
    pref = place(scene).best
    on = lambda p: bool(at_cells(scene, c, np.array([p.base_xy]), est)[0])  # noqa: E731
    assert not on(free) and on(pref)
    assert free.robust_ers / (1 + PlacementOptions().cell_preference) <= pref.robust_ers < free.robust_ers
    # the cells are the estimate's map's: 10 cm apart, at odd multiples of 5 cm from the cup
    pts = c + np.array([[-0.45, -0.05], [-0.45, -0.01], [0.05, 0.95], [0.05, 1.05]])
    assert at_cells(scene, c, pts, est).tolist() == [True, False, True, False]


def test_cell_preference_must_be_a_non_negative_number():
    from ease_of_reach.placement import place

    for bad in (-0.01, float("nan")):
        with pytest.raises(ErsError, match="cell_preference"):
            place(load_default_scene(), PlacementOptions(cell_preference=bad))
