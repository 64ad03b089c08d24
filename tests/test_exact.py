"""The exact engine (ease_of_reach.exact): valid paths, Eq. 1 monotonicity, ring shape, determinism, cache."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import FAST, SEED, SMALL_OBSTACLES, make_scene
from ease_of_reach.arm.collision import CollisionChecker, env_objects
from ease_of_reach.arm.model import load_arm
from ease_of_reach.errors import SceneError
from ease_of_reach.exact import (
    IN_COLLISION,
    NO_PATH,
    OK,
    STATUSES,
    CellEvaluator,
    compute_exact,
    empty_key,
)
from ease_of_reach.grasps import N_DIRECTIONS
from ease_of_reach.grid import ErsMap, ers_from_cdgt

DENSE_STEP = 0.0025  # rad, re-check resolution of the paths (4x finer than the engine's)


@pytest.fixture(scope="module")
def arm():
    return load_arm()


def records_by_cell(result):
    out = {}
    for r in result.records:
        out.setdefault((r.ix, r.iy), {})[r.direction] = r
    return out


def check_map_consistency(result, empty_max):
    n = result.map.x.size
    assert result.map.cdgt.shape == (n, n)
    by_cell = records_by_cell(result)
    assert set(by_cell) == {(ix, iy) for ix in range(n) for iy in range(n)}
    for (ix, iy), recs in by_cell.items():
        assert sorted(recs) == list(range(N_DIRECTIONS))
        assert result.map.cdgt[iy, ix] == sum(r.status == OK for r in recs.values())
    assert result.map.cdgt_max_empty == empty_max
    np.testing.assert_array_equal(result.map.ers, ers_from_cdgt(result.map.cdgt, empty_max))
    assert result.map.ers.min() >= 0.0


# --------------------------------------------------------------------------------------------------
# 1. Every ok record is a collision-free motion from home to the pre-grasp.
# --------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("which", ["obstacles", "empty"])
def test_ok_records_are_valid_motions(which, request, small_empty, arm):
    sc = request.getfixturevalue("small_obstacle_scene" if which == "obstacles" else "small_empty_scene")
    res = request.getfixturevalue("small_obstacle" if which == "obstacles" else "small_empty")
    check_map_consistency(res, int(small_empty.map.cdgt.max()))
    checker = CollisionChecker(arm, env_objects(sc, padding=0.0))
    ev = CellEvaluator(sc, FAST, arm=arm)
    x, y = res.map.x, res.map.y
    oks = [r for r in res.records if r.status == OK]
    assert len(oks) >= 20, len(oks)
    if which == "obstacles":
        assert len(oks) < sum(r.status == OK for r in small_empty.records)  # the obstacles remove some
    homes = {}
    bad = []
    n_checks = 0
    for r in oks:
        base = np.array([x[r.ix], y[r.iy], sc.base_height])
        checker.set_base(base)
        assert r.q.shape == (6,) and r.path.ndim == 2 and r.path.shape[1] == 6 and len(r.path) >= 2
        assert np.all(r.path >= arm.lower) and np.all(r.path <= arm.upper)
        # Ends: home, then the record's pre-grasp configuration.
        if (r.ix, r.iy) not in homes:
            ev.checker.set_base(base)
            homes[(r.ix, r.iy)] = ev.home(base)
        assert homes[(r.ix, r.iy)] is not None
        np.testing.assert_allclose(r.path[0], homes[(r.ix, r.iy)], atol=1e-12)
        np.testing.assert_array_equal(r.path[-1], r.q)
        # q is the pre-grasp pose of its direction (of one of its rolls, for the top grasp), grasp_q
        # its contact pose, the approach's last configuration.
        P = ev.column_poses(base)[[c for c, (k, _) in enumerate(ev.columns) if k == r.direction]]
        M, G = arm.base_T_ee(r.q), arm.base_T_ee(r.grasp_q)
        err = [max(np.abs(M.translation + base - T[0, :3, 3]).max(), np.abs(M.rotation - T[0, :3, :3]).max(),
                   np.abs(G.translation + base - T[-1, :3, 3]).max(), np.abs(G.rotation - T[-1, :3, :3]).max())
               for T in P]
        assert min(err) < 1e-6, (r.direction, err)
        np.testing.assert_array_equal(r.approach[0], r.q)
        np.testing.assert_array_equal(r.approach[-1], r.grasp_q)
        # Collision-free at q and densely along every segment, against the unpadded scene.
        if checker.in_collision(r.q) or checker.in_collision_pairwise(r.q):
            bad.append((r.ix, r.iy, r.direction, "q", checker.colliding_pairs(r.q)))
            continue
        for a, b in zip(r.path[:-1], r.path[1:]):
            m = max(1, int(np.ceil(np.linalg.norm(b - a) / DENSE_STEP)))
            for t in np.linspace(0.0, 1.0, m + 1):
                n_checks += 1
                qt = a + t * (b - a)
                if checker.in_collision(qt):
                    bad.append((r.ix, r.iy, r.direction, float(t), checker.colliding_pairs(qt)))
                    break
    print(f"{len(oks)} ok records, {n_checks} dense checks")
    assert not bad, bad[:5]


# --------------------------------------------------------------------------------------------------
# 2. Eq. 1: adding an obstacle never raises CDGT.
# --------------------------------------------------------------------------------------------------

def obstacle_dict(shape, s1, s2, h, dist, bearing, yaw):
    pos = [dist * np.cos(bearing), dist * np.sin(bearing)]
    if shape == "box":
        return {"shape": "box", "position": pos, "size": [s1, s2, h], "yaw": yaw}
    return {"shape": "cylinder", "position": pos, "radius": s1 / 2, "height": h}


def scene_or_reject(obstacles):
    try:
        return make_scene(obstacles)
    except SceneError:
        assume(False)


@settings(max_examples=6, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    shape=st.sampled_from(["box", "cylinder"]),
    s1=st.floats(0.05, 0.3), s2=st.floats(0.05, 0.3), h=st.floats(0.05, 0.3),
    dist=st.floats(0.15, 0.6), bearing=st.floats(-np.pi, np.pi), yaw=st.floats(0.0, np.pi),
)
def test_obstacle_never_raises_cdgt(small_empty, cache_root, arm, shape, s1, s2, h, dist, bearing, yaw):
    sc = scene_or_reject([obstacle_dict(shape, s1, s2, h, dist, bearing, yaw)])
    res = compute_exact(sc, FAST, seed=SEED, workers=1, progress=False, cache_dir=cache_root)
    assert res.empty_from_cache
    np.testing.assert_array_equal(res.empty_cdgt, small_empty.map.cdgt)
    assert np.all(res.map.cdgt <= small_empty.map.cdgt), (res.map.cdgt, small_empty.map.cdgt)
    check_map_consistency(res, int(small_empty.map.cdgt.max()))
    # Failed directions keep their status; every ok pre-grasp is free of the (padded) obstacle.
    empty_recs = records_by_cell(small_empty)
    checker = CollisionChecker(arm, env_objects(sc, FAST.padding))
    for r in res.records:
        e = empty_recs[(r.ix, r.iy)][r.direction]
        if e.status != OK:
            assert r.status == e.status
        elif r.status == OK:
            checker.set_base([res.map.x[r.ix], res.map.y[r.iy], sc.base_height])
            assert not checker.in_collision(r.q)


def _geometric_progress(status):
    """How far a direction got through the geometric checks (the planner aside): 0..3."""
    return {STATUSES.index("unreachable"): 0, IN_COLLISION: 1, STATUSES.index("approach_blocked"): 2,
            NO_PATH: 3, OK: 3}[status]


def test_obstacle_never_raises_cdgt_without_cache(small_empty, tmp_path_factory, arm):
    """One obstacle, the cache disabled: the empty map is recomputed, and the obstacle scene is also
    evaluated cell by cell from scratch (no Eq. 1 shortcut) for the geometric checks."""
    cache = tmp_path_factory.mktemp("no_cache")
    sc = make_scene([obstacle_dict("box", 0.15, 0.1, 0.2, 0.25, 2.6, 0.5)])
    res = compute_exact(sc, FAST, seed=SEED, workers=1, progress=False, cache_dir=cache, use_cache=False)
    assert not res.empty_from_cache
    assert not any(cache.iterdir())  # nothing written
    np.testing.assert_array_equal(res.empty_cdgt, small_empty.map.cdgt)  # from scratch == cached
    assert np.all(res.map.cdgt <= small_empty.map.cdgt)
    assert (res.map.cdgt < small_empty.map.cdgt).any()  # this obstacle matters
    # From scratch, without the empty map: an obstacle can only stop a direction earlier.
    ev = CellEvaluator(sc, FAST, arm=arm)
    empty_recs = records_by_cell(small_empty)
    scratch_cdgt = np.zeros_like(res.map.cdgt)
    flips = 0
    try:
        for iy, yy in enumerate(res.map.y):
            for ix, xx in enumerate(res.map.x):
                for r in ev.evaluate(ix, iy, ev.base_world(xx, yy), SEED):
                    e = empty_recs[(ix, iy)][r.direction]
                    assert _geometric_progress(r.status) <= _geometric_progress(e.status), (ix, iy, r.direction,
                                                                                          r.status, e.status)
                    scratch_cdgt[iy, ix] += r.status == OK
                    flips += r.status == OK and e.status != OK
    finally:
        ev.close()
    print(f"from scratch: cdgt {scratch_cdgt.sum()} (Eq. 1: {res.map.cdgt.sum()}, empty {small_empty.map.cdgt.sum()}); "
          f"planner no_path->ok flips: {flips}")
    assert flips <= 2


# --------------------------------------------------------------------------------------------------
# 3. The empty map is a ring.
# --------------------------------------------------------------------------------------------------

def test_empty_map_is_ring_shaped(tmp_path_factory):
    """Fig. 3 of the paper: a ring around the cup, 0 far away and where the base stands on the cup."""
    sc = make_scene(grid={"cells": 11, "spacing": 0.2})  # +-1.0 m, one cell on the cup
    t0 = time.perf_counter()
    res = compute_exact(sc, FAST, seed=SEED, workers=1, progress=False, cache_dir=tmp_path_factory.mktemp("ring"))
    print(f"ring map: {time.perf_counter() - t0:.1f} s")
    m = res.map
    X, Y = np.meshgrid(m.x - sc.target.position[0], m.y - sc.target.position[1])
    R = np.hypot(X, Y)
    radii = np.unique(np.round(R, 6))
    prof = np.array([m.ers[np.isclose(R, r)].mean() for r in radii])
    print("radius (m) -> mean ERS:", {float(np.round(r, 3)): float(np.round(v, 3)) for r, v in zip(radii, prof)})
    assert m.ers.max() == 1.0
    assert m.cdgt.max() == res.empty_cdgt.max() == m.cdgt_max_empty > 0
    # The base on the cup (within 0.1 m: only the centre cell on this grid) grasps nothing.
    assert (R <= 0.1).any() and np.all(m.ers[R <= 0.1] == 0.0)
    # Beyond reach: nothing.
    assert (R > 1.1).sum() >= 8 and np.all(m.ers[R > 1.1] == 0.0)
    r_best = R[m.ers == m.ers.max()]
    # (Since the grasp stops at the hand's contact, 1-4.5 cm before the cup's axis, the bases 0.2 m from
    # the cup reach every direction too: 0.87 of the best before, 1.0 now.)
    assert np.all((r_best >= 0.15) & (r_best <= 0.65)), r_best
    # A ring: the mean over each radius rises from the centre to its maximum, then falls off.
    i_max = int(np.argmax(prof))
    assert 0 < i_max < len(radii) - 1
    assert prof[0] < prof[i_max]
    assert prof[radii > 0.85].max() < 0.5 * prof[i_max]
    # Symmetric under the grid's quarter turns about the cup (the engine is rotation-invariant; the
    # 17 directions are symmetric under multiples of pi/4, the grid under pi/2).
    np.testing.assert_array_equal(m.cdgt, np.rot90(m.cdgt))


# --------------------------------------------------------------------------------------------------
# 4. Worker-count independence.
# --------------------------------------------------------------------------------------------------

def test_same_map_whatever_the_number_of_workers(small_obstacle, small_obstacle_scene, tmp_path_factory):
    w1 = compute_exact(small_obstacle_scene, FAST, seed=SEED, workers=1, progress=False,
                       cache_dir=tmp_path_factory.mktemp("w1"))
    w2 = compute_exact(small_obstacle_scene, FAST, seed=SEED, workers=2, progress=False,
                       cache_dir=tmp_path_factory.mktemp("w2"))
    assert not w1.empty_from_cache and not w2.empty_from_cache
    assert w2.map.meta["workers"] == 2
    np.testing.assert_array_equal(w1.empty_cdgt, w2.empty_cdgt)
    np.testing.assert_array_equal(w1.map.cdgt, w2.map.cdgt)
    assert w1.grasps_jsonl() == w2.grasps_jsonl()
    # And the session's map, whose empty reference came from the cache, is the same as well.
    np.testing.assert_array_equal(small_obstacle.map.cdgt, w1.map.cdgt)
    assert small_obstacle.grasps_jsonl() == w1.grasps_jsonl()


# --------------------------------------------------------------------------------------------------
# 5. The empty-map cache.
# --------------------------------------------------------------------------------------------------

def test_cache_second_call_loads_same_map(small_empty, small_empty_scene, tmp_path):
    """The first map of an empty cache computes the empty scene and keeps it; the second reads it back, the
    same map and records (its own cache folder: the session's may hold the map already, as another test
    file run first computes it there)."""
    first = compute_exact(small_empty_scene, FAST, seed=SEED, workers=1, progress=False, cache_dir=tmp_path)
    assert not first.empty_from_cache
    key = empty_key(small_empty_scene, FAST, SEED)
    assert (tmp_path / f"empty-{key}.npz").is_file()
    again = compute_exact(small_empty_scene, FAST, seed=SEED, workers=1, progress=False, cache_dir=tmp_path)
    assert again.empty_from_cache and again.map.meta["empty_from_cache"]
    for other in (first, small_empty):
        np.testing.assert_array_equal(again.map.cdgt, other.map.cdgt)
        np.testing.assert_array_equal(again.map.ers, other.map.ers)
        assert again.grasps_jsonl() == other.grasps_jsonl()
    assert again.map.cdgt.max() > 0


def test_cache_key_depends_on_what_matters(small_empty_scene):
    k = empty_key(small_empty_scene, FAST, SEED)
    others = {
        "standoff": empty_key(small_empty_scene, dataclasses.replace(FAST, standoff=0.12), SEED),
        "padding": empty_key(small_empty_scene, dataclasses.replace(FAST, padding=0.02), SEED),
        "planning_time": empty_key(small_empty_scene, dataclasses.replace(FAST, planning_time=0.4), SEED),
        "seed": empty_key(small_empty_scene, FAST, SEED + 1),
        "grid": empty_key(make_scene(grid={"cells": 4, "spacing": 0.25}), FAST, SEED),
    }
    d = small_empty_scene.to_dict()
    d["target"]["radius"] = 0.05
    others["cup"] = empty_key(type(small_empty_scene).model_validate(d), FAST, SEED)
    d = small_empty_scene.to_dict()
    d["arm"]["base_height"] = 0.8
    others["base height"] = empty_key(type(small_empty_scene).model_validate(d), FAST, SEED)
    for name, other in others.items():
        assert other != k, name
    assert len(set(others.values())) == len(others)
    # The key ignores obstacles and where the cup stands (maps are cup-relative).
    assert empty_key(make_scene(SMALL_OBSTACLES), FAST, SEED) == k
    d = small_empty_scene.to_dict()
    d["target"]["position"] = [0.3, -0.2]
    assert empty_key(type(small_empty_scene).model_validate(d), FAST, SEED) == k


def test_cache_different_options_recompute(tmp_path_factory):
    """On a one-cell grid (cheap): other options miss the cache, a corrupt cache file is recomputed."""
    cache = tmp_path_factory.mktemp("opts")
    sc = make_scene(grid={"cells": 1, "spacing": 0.2})
    a = compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache)
    assert not a.empty_from_cache
    assert compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache).empty_from_cache
    other = dataclasses.replace(FAST, standoff=0.12)
    b = compute_exact(sc, other, seed=SEED, workers=1, cache_dir=cache)
    assert not b.empty_from_cache
    assert len(list(cache.glob("empty-*.npz"))) == 2
    assert compute_exact(sc, other, seed=SEED, workers=1, cache_dir=cache).empty_from_cache
    # A corrupt cache file is ignored and replaced.
    path = cache / f"empty-{empty_key(sc, FAST, SEED)}.npz"
    path.write_bytes(b"not an npz file")
    c = compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache)
    assert not c.empty_from_cache
    assert c.grasps_jsonl() == a.grasps_jsonl()
    assert compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache).empty_from_cache


# --------------------------------------------------------------------------------------------------
# 6. map.json round trip.
# --------------------------------------------------------------------------------------------------

def test_map_json_round_trip(small_obstacle, tmp_path):
    m = small_obstacle.map
    path = tmp_path / "map.json"
    m.save(path)
    back = ErsMap.load(path)
    assert back.kind == m.kind == "exact"
    np.testing.assert_allclose(back.x, m.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(back.y, m.y, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(back.ers, m.ers)
    np.testing.assert_array_equal(back.cdgt, m.cdgt)
    assert back.cdgt.dtype.kind == "i"
    assert back.cdgt_max_empty == m.cdgt_max_empty
    np.testing.assert_allclose(back.directions, m.directions, rtol=0, atol=1e-12)
    assert back.seconds == m.seconds
    assert back.meta == json.loads(json.dumps(m.meta))
    assert back.to_dict() == m.to_dict()
    # Saving the loaded map again gives the same file.
    path2 = tmp_path / "map2.json"
    back.save(path2)
    assert path2.read_text() == path.read_text()


def test_cache_truncated_file_is_recomputed(tmp_path_factory):
    cache = tmp_path_factory.mktemp("truncated")
    sc = make_scene(grid={"cells": 1, "spacing": 0.2})
    a = compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache)
    path = cache / f"empty-{empty_key(sc, FAST, SEED)}.npz"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # e.g. a copy interrupted, a full disk
    c = compute_exact(sc, FAST, seed=SEED, workers=1, cache_dir=cache)
    assert not c.empty_from_cache
    assert c.grasps_jsonl() == a.grasps_jsonl()


def test_shipped_empty_map_matches_the_current_engine():
    """The package ships the empty-scene map for the default settings and seed 0, under the key the
    current engine computes (a stale file would silently never be used)."""
    from ease_of_reach.exact import ExactOptions, empty_key, load_empty, packaged_empty_dir
    from ease_of_reach.scene import load_default_scene

    sc = load_default_scene()
    key = empty_key(sc, ExactOptions(), 0)
    path = Path(str(packaged_empty_dir())) / f"empty-{key}.npz"
    assert path.is_file(), f"no shipped empty map {path.name}: regenerate it (docs/BENCHMARKS.md)"
    recs = load_empty(path, sc.grid.cells, key)
    assert recs is not None and len(recs) == sc.grid.cells**2
    cdgt = np.array([[sum(r.status == 0 for r in recs[(ix, iy)]) for ix in range(sc.grid.cells)]
                     for iy in range(sc.grid.cells)])
    assert 10 <= cdgt.max() <= 17
    # Ring: nothing at the cup (the four cells around it are 0.07 m away) and nothing at the corners.
    n = sc.grid.cells
    assert cdgt[n // 2, n // 2] == 0 and cdgt[0, 0] == 0 and cdgt[-1, -1] == 0


# --------------------------------------------------------------------------------------------------
# 7. The package's seams: the cache without the planner, one executor for every caller.
# --------------------------------------------------------------------------------------------------


def test_options_and_cache_format_load_without_the_planner():
    """``ExactOptions`` and the cache format are read without OMPL or coal (e.g. by the dataset)."""
    import subprocess
    import sys

    code = ("import sys; import ease_of_reach.exact.cache; from ease_of_reach.exact import ExactOptions, empty_key; "
            "import ease_of_reach.blocking.dataset; "
            "print(sorted(m for m in ('ompl', 'coal') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _no_state():
    return None


def _die(state, task):
    import os

    os._exit(1)  # what the kernel's OOM killer does to a worker


def test_check_bases_same_in_this_process_and_on_two_processes(small_obstacle_scene, small_empty, cache_root,
                                                               monkeypatch):
    """The executor returns results in task order, the same wherever they were computed; each base
    gets the records ``CellEvaluator.evaluate`` gives there, and its home."""
    from ease_of_reach.exact import Executor, check_bases, verify_bases

    bases = [(0.3, 0.0), (0.0, -0.3), (-0.3, 0.3)]
    here = check_bases(small_obstacle_scene, bases, SEED, FAST)
    with Executor(2) as ex:
        there = check_bases(small_obstacle_scene, bases, SEED, FAST, executor=ex)
    ev = CellEvaluator(small_obstacle_scene, FAST)
    try:
        for b, h, t in zip(bases, here, there):
            p = ev.base_world(*b)
            want = ev.evaluate(0, 0, p, SEED)
            assert h.base_xy == t.base_xy == b
            np.testing.assert_array_equal(h.home, ev.home(p))
            np.testing.assert_array_equal(t.home, h.home)
            for got in (h.records, t.records):
                assert [r.status for r in got] == [r.status for r in want]
                for r, w in zip(got, want):
                    if w.status == OK:
                        np.testing.assert_array_equal(r.path, w.path)
    finally:
        ev.close()
    monkeypatch.setenv("ERS_CACHE_DIR", str(cache_root))  # the session's empty map, not ~/.cache
    checks = verify_bases(small_obstacle_scene, bases, SEED, FAST)
    assert [c["statuses"] for c in checks] == [[STATUSES[r.status] for r in h.records] for h in here]
    assert [c["cdgt"] for c in checks] == [h.cdgt for h in here]
    assert all(c["cdgt_max_empty"] == small_empty.map.cdgt_max_empty for c in checks)


def test_the_empty_maps_maximum_without_the_whole_map(small_empty_scene, small_empty, tmp_path, monkeypatch):
    """``empty_cdgt_max`` (the exact check's denominator) is the whole empty map's CDGT_max, found from
    the cells' IK bounds without evaluating every cell, and kept: asked again it evaluates nothing."""
    from ease_of_reach.exact.engine import empty_cdgt_max

    ev = CellEvaluator(small_empty_scene, FAST)
    try:  # the bound holds: no cell's CDGT is above the directions its IK reaches at the pre-grasp
        for (ix, iy), rows in _cells(small_empty).items():
            n = ev.reach_count(ev.base_world(small_empty.map.x[ix], small_empty.map.y[iy]))
            assert sum(r.status == OK for r in rows) <= n
    finally:
        ev.close()
    got = empty_cdgt_max(small_empty_scene, FAST, SEED, workers=1, cache_dir=tmp_path, packaged=False)
    assert got == small_empty.map.cdgt_max_empty > 0
    monkeypatch.setattr(CellEvaluator, "reach_count", lambda *a: pytest.fail("computed again"))
    assert empty_cdgt_max(small_empty_scene, FAST, SEED, workers=1, cache_dir=tmp_path, packaged=False) == got


def _cells(result) -> dict:
    out: dict = {}
    for r in result.records:
        out.setdefault((r.ix, r.iy), []).append(r)
    return out


def test_a_dead_worker_process_is_a_worker_lost_error():
    from ease_of_reach.exact import Executor, Work, WorkerLost

    with Executor(2) as ex:
        with pytest.raises(WorkerLost, match="worker process died"):
            ex.map(Work(_no_state, (), _die), [0, 1, 2])
        assert ex._pool is None  # stopped at once, not left to the garbage collector


def test_an_unclosed_evaluator_exits_silently():
    """An evaluator left open (its planner checks edges through it) in a fresh process: nothing on
    stderr at exit (no nanobind leak report from a reference cycle through OMPL)."""
    import subprocess
    import sys

    script = (
        "from ease_of_reach.exact.evaluator import CellEvaluator\n"
        "from ease_of_reach.scene import load_default_scene\n"
        "ev = CellEvaluator(load_default_scene())\n"
        "recs = ev.evaluate(0, 0, ev.base_world(-0.3, 0.05), 0)\n"
        "print(sum(r.status == 0 for r in recs))\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert int(out.stdout) > 0 and out.stderr == ""


def test_bisection_order_is_ompls():
    """bisection_order visits every state once, in OMPL's DiscreteMotionValidator order (its queue of
    ranges, middle first): for 7 states (nd = 8 in OMPL's terms) mid 4, then 2 and 6, then 1, 3, 5, 7."""
    from ease_of_reach.exact.evaluator import bisection_order

    assert list(bisection_order(7) + 1) == [4, 2, 6, 1, 3, 5, 7]
    for n in (1, 2, 3, 10, 301):
        o = bisection_order(n)
        assert sorted(o.tolist()) == list(range(n))
        assert o[0] == (n - 1) // 2
