"""The lazy fine map's screen: a per-direction reach bound of a fine cell, cheaper than the engine, that the
placement reads before it computes its picks' cells (LazyFineMap.screen, CellEvaluator.reach_directions)."""

from __future__ import annotations

import copy
import json

import numpy as np

from ease_of_reach.blocking.directional import FINE_RATIO, DirectionalEmpty, fine_cells
from ease_of_reach.estimate import LazyFineMap, fine_bound, load_model
from ease_of_reach.scene import load_default_scene


def _lazy_copy(m, scene, reach_source=None, screen=True):
    """``m`` (the shipped JACO model) with its fine map computed where it is read from the shipped whole
    fine map, screened by ``reach_source``."""
    from ease_of_reach.exact.empty import empty_scene_for

    e = m.empty
    full = e.fine
    options = json.dumps({k: float(v) for k, v in m.options.items()}, sort_keys=True)
    lazy = LazyFineMap(empty_scene_for(scene, len(e.dx), 0.1), e.ok, options, None, False, quarter=False,
                       source=lambda cells: full[:, cells[:, 1], cells[:, 0]], reach_source=reach_source)
    out = copy.copy(m)
    out.empty = DirectionalEmpty(e.dx, e.dy, e.ok, e.cdgt_max_empty, e.fill, lazy)
    return out, lazy


def test_the_reach_screen_is_never_below_the_engine_and_tighter_than_the_bound():
    """At fine cells of the default cup where the loose bound and the engine's whole fine map disagree (the
    edge of the reach, where the placement's bound is loose), every direction the engine reaches the
    reach screen keeps, it counts what reach_count counts, and it drops some the bound allows."""
    from ease_of_reach.exact.empty import empty_scene_for
    from ease_of_reach.exact.engine import evaluator_for
    from ease_of_reach.exact.evaluator import cell_tasks
    from ease_of_reach.exact.records import ExactOptions

    m = load_model()
    scene = load_default_scene()
    fine = m.empty.fine
    bound = fine_bound(m.empty.ok, FINE_RATIO)
    es = empty_scene_for(scene, len(m.empty.dx), 0.1)
    fs = empty_scene_for(es, len(m.empty.dx) * FINE_RATIO, 0.02)
    options = ExactOptions(**{k: float(v) for k, v in m.options.items()})
    x, y = fs.grid_xy()
    tasks = cell_tasks(fs, options, x, y, 0, None)
    loose = [t for t in tasks if (bound[:, t.iy, t.ix] > fine[:, t.iy, t.ix]).sum() >= 3]
    assert len(loose) > 50
    rng = np.random.default_rng(3)
    pick = [loose[i] for i in rng.choice(len(loose), 12, replace=False)]
    ev = evaluator_for(fs.to_dict(), options.to_dict(), fs.file_hashes())
    dropped = 0
    for t in pick:
        p = ev.base_world(t.x, t.y)
        ks = ev.reach_directions(p)
        reach = np.zeros(17)
        reach[ks] = 1.0
        assert (fine[:, t.iy, t.ix] <= reach).all(), (t.ix, t.iy)  # never below the engine's map
        assert len(ks) == ev.reach_count(p)
        dropped += int(((bound[:, t.iy, t.ix] > 0.5) & (reach < 0.5)).sum())
    assert dropped > 0  # tighter than the loose bound


def test_the_reach_screen_of_a_box_target_turns_its_top_grasp_with_each_base():
    """A box's width along the closing axis turns with the top grasp's roll, which is about the base's
    bearing: the screen (and ``empty_cdgt_max``'s bound) reads each base's own, not the bearing of the base
    evaluated before it, so it keeps every direction the engine reaches (the UR5's plates, 5.5 cm, round a
    4.5 cm box turned 0.39 rad, as in heldout_ur5's heldout12, whose exact check's denominator is that
    bound's)."""
    from ease_of_reach.exact.engine import evaluator_for
    from ease_of_reach.exact.records import OK, ExactOptions
    from ease_of_reach.scene import scene_from_dict

    d = load_default_scene().to_dict()
    d["target"] = {"shape": "box", "position": [0.0, 0.0], "size": [0.045, 0.045, 0.12], "yaw": 0.39}
    d["arm"] = {"name": "ur5"}
    d["grid"] = {"cells": 12, "spacing": 0.1}
    scene = scene_from_dict(d).empty()
    options = ExactOptions()
    ev = evaluator_for(scene.to_dict(), options.to_dict(), scene.file_hashes())
    bases = [(-0.45, -0.05), (-0.05, -0.45), (-0.35, 0.35), (-0.45, 0.15)]
    top = 0
    for i, b in enumerate(bases):
        ev.evaluate(0, 0, ev.base_world(*bases[i - 1]), 0)  # the bearing of another base evaluated last
        p = ev.base_world(*b)
        ks = set(ev.reach_directions(p))
        ok = {r.direction for r in ev.evaluate(0, 0, p, 0) if r.status == OK}
        assert ok <= ks, (b, sorted(ok - ks))
        top += 16 in ok
    assert top >= 1  # the top grasp is reached somewhere: the test bites


def test_a_screened_placement_chooses_what_the_whole_map_chooses_with_fewer_cells_computed():
    """Screened by a reach bound (here the whole fine map with some false directions added: any upper bound),
    the placement makes the whole map's picks and computes fewer cells than without a screen; a screened
    but uncomputed cell reads at most its loose bound and at least the whole map."""
    from ease_of_reach.placement import place

    m = load_model()
    scene = load_default_scene()
    full = m.empty.fine
    rng = np.random.default_rng(5)
    extra = rng.random(full.shape) < 0.1

    def reach(cells):
        return np.maximum(full, extra)[:, cells[:, 1], cells[:, 0]]

    whole = place(scene, model=m)
    plain_m, plain = _lazy_copy(m, scene)
    screened_m, screened = _lazy_copy(m, scene, reach)
    a, b = place(scene, model=plain_m), place(scene, model=screened_m)
    assert whole.best == a.best == b.best and whole.runners_up == a.runners_up == b.runners_up
    assert screened.screened_cells > 0
    assert screened.computed_cells < plain.computed_cells
    sc = (screened.reach_known & ~screened.part_known)
    assert sc.any()
    v = screened.values[:, sc]
    assert (v <= screened._bound[:, sc]).all() and (v >= full[:, sc]).all()
    assert (v < screened._bound[:, sc]).any()


def test_a_placement_rescores_only_the_bases_whose_fine_cells_changed(monkeypatch):
    """The placement's rounds score again only the bases whose readings read a fine cell that changed
    (``placement._Rescore``): the same picks and the same robust map, array for array, as every base
    scored every round, with far fewer bases scored; and every reading's cells are ``cells``'."""
    from ease_of_reach import placement as P

    m = load_model()
    scene = load_default_scene()
    full = m.empty.fine
    extra = np.random.default_rng(5).random(full.shape) < 0.1

    def reach(cells):
        return np.maximum(full, extra)[:, cells[:, 1], cells[:, 0]]

    scored = []
    bases = P._Rescore.bases

    def counted(self):
        out = bases(self)
        scored.append(len(out))
        return out

    monkeypatch.setattr(P._Rescore, "bases", counted)
    some = P.place(scene, model=_lazy_copy(m, scene, reach)[0])
    n_rounds, n_some = len(scored), sum(scored)
    monkeypatch.setattr(P._Rescore, "bases", lambda self: self.inside)
    every_m, every = _lazy_copy(m, scene, reach)
    all_ = P.place(scene, model=every_m)
    assert some.best == all_.best and some.runners_up == all_.runners_up
    np.testing.assert_array_equal(some.robust, all_.robust)
    assert n_rounds > 3 and n_some < 0.5 * n_rounds * scored[0]
    rel = np.random.default_rng(1).uniform(-0.9, 0.9, (50, 2))
    per = every.cells_per_point(rel)
    assert all(set(every.cells(rel[i:i + 1])) == set(per[i]) for i in range(len(rel)))


def test_a_placement_tests_the_home_at_its_picks_alone_where_the_home_ik_is_dear(monkeypatch):
    """Where the home's IK is dear (``placement.dear_home``: the Panda's searched joint 7), a placement's
    scores count an untested home between the cells free (an upper bound) and its rounds test the homes
    at the picks' reading points alone: the same picks as every home tested, with far fewer tests."""
    from ease_of_reach import placement as P
    from ease_of_reach.evaluate import shifted

    m = load_model()
    scene = shifted(load_default_scene())  # obstacles no other test's placement has tested homes among
    runs = {}
    for dear in (True, False):  # (the scenes of the same obstacles share their home tests: the dear one first)
        monkeypatch.setattr(P, "dear_home", lambda name, dear=dear: dear)
        lazy_m, _ = _lazy_copy(m, scene)
        before = len(P.home_tests(lazy_m.prepare(scene)))
        result = P.place(scene, model=lazy_m)
        runs[dear] = result, len(P.home_tests(lazy_m.prepare(scene))) - before
    (every, n_every), (picked, n_picked) = runs[False], runs[True]
    assert picked.best == every.best and picked.runners_up == every.runners_up
    assert 0 < n_picked < 0.2 * n_every


def _default_lazy():
    """A new fine map, computed where it is read, of the shipped model's default scene (its 20 x 20 cells,
    no quarter turns), set up: what the saving tests write and read back (under ``ERS_CACHE_DIR``)."""
    from ease_of_reach.exact.empty import empty_scene_for

    m = load_model()
    options = json.dumps({k: float(v) for k, v in m.options.items()}, sort_keys=True)
    es = empty_scene_for(load_default_scene(), len(m.empty.dx), 0.1)
    out = LazyFineMap(es, m.empty.ok, options, None, False, quarter=False)
    out._setup()
    return out


def test_the_screen_is_cached_with_the_computed_cells(tmp_path, monkeypatch):
    """The screened cells are written beside the computed ones (``fine-part-*.npz``) and read back by the
    next map of the same scene; a file without them (an older one) still gives its computed cells."""
    from ease_of_reach.exact.cache import write_cache_npz

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    lazy = _default_lazy

    a = lazy()
    cells = np.array([[3, 40], [4, 40]])
    a.part_reach[:, cells[:, 1], cells[:, 0]] = 0.0
    a.part_reach[5, 40, 3] = 1.0
    a.reach_known[cells[:, 1], cells[:, 0]] = True
    a._save()
    b = lazy()
    assert b.reach_known.sum() == 2 and b.part_reach[:, 40, 3].sum() == 1.0 and b.part_reach[5, 40, 3] == 1.0
    assert not b.part_known.any()
    assert b.values[:, 40, 4].sum() == 0 and b.values[:, 40, 3].sum() <= 1
    write_cache_npz(b._path(), key=np.array(b._key), ok=b.part.astype(np.uint8), known=b.part_known)
    c = lazy()
    assert not c.reach_known.any()


def test_a_lazy_fine_map_saves_every_few_seconds_and_at_the_end(tmp_path, monkeypatch):
    """A map's first save writes at once; one within ``FINE_SAVE_EVERY`` s of it is held back (a placement's
    rounds come tens of milliseconds apart), until :meth:`flush` (the placement's end), the next save after
    that time, or another map of the scene in this process (which then reads every cell) writes it."""
    import importlib

    est = importlib.import_module("ease_of_reach.estimate")  # (the package's `estimate` is the function)
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    lazy = _default_lazy

    def on_disk(a) -> int:
        return int(np.load(a._path())["reach_known"].sum())

    a = lazy()
    a.reach_known[40, 3] = True
    a._save()
    assert on_disk(a) == 1
    a.reach_known[40, 4] = True
    a._save()  # held back
    assert on_disk(a) == 1 and a in est._UNSAVED
    a.flush()
    assert on_disk(a) == 2
    a.reach_known[40, 5] = True
    a._save()
    assert on_disk(a) == 2
    a._saved_at -= est.FINE_SAVE_EVERY  # the seconds passed: the next save writes
    a.reach_known[40, 6] = True
    a._save()
    assert on_disk(a) == 4
    a.reach_known[40, 7] = True
    a._save()
    assert on_disk(a) == 4
    assert lazy().reach_known.sum() == 5 and on_disk(a) == 5  # another map of the scene reads it all


def test_two_maps_of_one_scene_held_back_save_each_other_once(tmp_path, monkeypatch):
    """Two maps of the same scene in one process (two targets of one size, each its own estimator), both
    holding cells back: a save of either writes both sets once (it flushes the other first), and the
    other's save does not flush it again (each calling the other's would never end)."""
    import importlib

    est = importlib.import_module("ease_of_reach.estimate")
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(est, "FINE_SAVE_EVERY", 1e9)  # every save after a map's first is held back
    lazy = _default_lazy

    a, b = lazy(), lazy()
    a.reach_known[40, 3] = True
    a._save()  # the first save writes at once
    b.reach_known[41, 3] = True
    b._save()
    a.reach_known[40, 4] = True
    a._save()  # held back
    b.reach_known[41, 4] = True
    b._save()  # held back
    assert a in est._UNSAVED and b in est._UNSAVED
    a.flush()
    assert a not in est._UNSAVED and b not in est._UNSAVED
    on_disk = np.load(a._path())["reach_known"]
    assert on_disk[40, 3] and on_disk[40, 4] and on_disk[41, 3] and on_disk[41, 4] and on_disk.sum() == 4


def test_a_placements_rounds_on_the_workers_left_running_give_the_same_cells(tmp_path, monkeypatch):
    """Within ``workers_held`` (a placement's rounds) a round of ``HELD_ROUND`` bases or more runs on the idle
    worker pool, through one executor for every round: the same screens and engine cells as in this
    process; with no pool running nothing is held."""
    import importlib

    import executor_works as W

    from ease_of_reach.exact.executor import Executor, Work, kept_workers, shutdown_workers

    est = importlib.import_module("ease_of_reach.estimate")
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    cells = np.array([[25 + i, 60] for i in range(est.HELD_ROUND + 2)])  # (ix, iy), 0.4-0.5 m from the cup
    lazy = _default_lazy

    shutdown_workers()
    here = lazy()
    with here.workers_held():
        assert here._held is None  # no pool running: nothing to hold
        here._compute(cells)  # (screened first)
    here.flush()
    for f in tmp_path.glob("fine-part-*.npz"):
        f.unlink()
    with Executor(2, keep_workers=True) as ex:  # a pool left running, as a new target's empty map leaves it
        ex.map(Work(W.no_state, (), W.blas_threads), [1, 2])
    assert kept_workers() == 2
    there = lazy()
    assert not there.part_known.any()
    try:
        with there.workers_held():
            assert there._held is not None
            there._compute(cells)
            assert kept_workers() == 0  # the pool is the placement's until its end
        assert kept_workers() == 2  # handed back
    finally:
        shutdown_workers()
    ix, iy = cells[:, 0], cells[:, 1]
    assert here.part_known[iy, ix].all() and there.part_known[iy, ix].all()
    np.testing.assert_array_equal(there.part_reach[:, iy, ix], here.part_reach[:, iy, ix])
    np.testing.assert_array_equal(there.part[:, iy, ix], here.part[:, iy, ix])
    assert here.part[:, iy, ix].sum() > 0


def test_the_screen_stages_are_the_reading_points_by_weight():
    from ease_of_reach.placement import reading_points, reading_stages

    base = np.array([[0.3, -0.2], [-0.4, 0.1]])
    stages = reading_stages(base, 0.03)
    assert [len(s) for s in stages] == [2, 8, 8]
    np.testing.assert_array_equal(stages[0], base)
    got = np.unique(np.round(np.concatenate(stages), 12), axis=0)
    want = np.unique(np.round(reading_points(base, 0.03), 12), axis=0)
    np.testing.assert_array_equal(got, want)
    assert len(reading_stages(base, 0.0)) == 1


def test_the_search_tests_each_base_footprint_once():
    from ease_of_reach.placement import rows_kept

    asked = []

    def fn(idx):
        asked.extend(idx.tolist())
        return np.column_stack([idx % 2 == 0, idx > 3])

    rows = rows_kept(fn)
    np.testing.assert_array_equal(rows(np.array([5, 2, 5])), fn(np.array([5, 2, 5])))
    asked.clear()
    np.testing.assert_array_equal(rows(np.array([2, 7])), [[True, False], [False, True]])
    assert asked == [7]  # 2 was kept
    assert rows(np.array([], dtype=int)).shape == (0, 2)


def test_the_lazy_fine_maps_bound_holds_for_a_low_mount(tmp_path, monkeypatch):
    """With the arm base 0.2 m below the table top (heldout12's first target: a cylinder 3 cm x 18 cm) the
    2 x 2 cells' bound (``fine_bound``) missed fine cells the engine reaches (25 pairs on heldout12's 20 x 20
    map, 40 on this 8 x 8 one), so a placement depended on whether the whole fine map was cached. The lazy
    map's bound, before any screen and with every cell screened (``LazyFineMap.screen_all``), is at least
    the whole fine map's exact value at every fine cell and direction, and equal to it at the map's own
    cells."""
    from ease_of_reach.estimate import _own_empty_records, own_fine_empty
    from ease_of_reach.exact.empty import empty_scene_for
    from ease_of_reach.scene import scene_from_dict

    d = load_default_scene().to_dict()
    d["target"] = {"position": [0.0, 0.0], "radius": 0.03, "height": 0.18}
    d["arm"]["base_height"] = d["table"]["height"] - 0.2
    d["obstacles"] = []
    m = load_model()
    options = json.dumps({k: float(v) for k, v in m.engine_options.items()}, sort_keys=True)
    es = empty_scene_for(scene_from_dict(d), 8, 0.1)
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "whole"))
    ok, _ = _own_empty_records(json.dumps(es.to_dict(), sort_keys=True), options, False)
    whole, _ = own_fine_empty(es, ok, options, None, progress=False)  # the engine at every fine cell
    assert (whole > fine_bound(ok, FINE_RATIO) + 0.5).sum() > 0  # the old bound misses some
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "lazy"))  # the whole map not cached: computed where read
    lazy = LazyFineMap(es, ok, options, None, False)
    with lazy.bounds():  # before any screen: every direction (1) between the map's cells
        assert (lazy()[0] >= whole).all()
    assert lazy.screen_all()  # the tightest bound it holds without the engine
    with lazy.bounds():
        values = lazy()[0].copy()
    assert not lazy.complete and lazy.computed_cells == 0 and lazy.screened_cells > 0
    assert (values >= whole).all()
    at = FINE_RATIO * np.arange(8) + FINE_RATIO // 2
    np.testing.assert_array_equal(values[:, at[:, None], at[None, :]], ok)
    assert values.sum() < 1.1 * whole.sum()  # and close: the screen is tight


def test_on_a_table_plane_the_lazy_map_bounds_by_its_cells(tmp_path, monkeypatch):
    """On a table plane (the arm base at the table top) the lazy fine map starts from the 2 x 2 cells' bound
    (``fine_bound``: a third of the screens of a placement), which holds there: on a small 8 x 8 map of a
    bottle no fine cell within the map's outer cells reaches a direction beyond it (as on the whole 20 x 20
    fine maps of ``PLANE_BOUND_HELD``, every fine cell; on this small map one pair at its corner, 0.55 m
    out, where the bound reads nothing beyond the map); beside a slab (the test above) it starts from
    every direction."""
    from ease_of_reach.estimate import _own_empty_records, own_fine_empty
    from ease_of_reach.exact.empty import empty_scene_for
    from ease_of_reach.scene import scene_from_dict

    d = load_default_scene().to_dict()
    d["target"] = {"position": [0.0, 0.0], "radius": 0.03, "height": 0.18}
    d["obstacles"] = []
    m = load_model()
    options = json.dumps({k: float(v) for k, v in m.engine_options.items()}, sort_keys=True)
    es = empty_scene_for(scene_from_dict(d), 8, 0.1)
    assert not es.table_is_slab
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "whole"))
    ok, _ = _own_empty_records(json.dumps(es.to_dict(), sort_keys=True), options, False)
    whole, _ = own_fine_empty(es, ok, options, None, progress=False)
    bound = fine_bound(ok, FINE_RATIO)
    d = fine_cells((np.arange(8) - 3.5) * 0.1)
    inside = np.abs(d) <= 0.35 + 1e-9  # within the map's outer cells
    assert whole.sum() > ok.sum() and (whole <= bound)[:, inside[:, None] & inside[None, :]].all()
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path / "lazy"))
    lazy = LazyFineMap(es, ok, options, None, False)
    with lazy.bounds():
        np.testing.assert_array_equal(lazy()[0], bound)
    assert not lazy.sound
