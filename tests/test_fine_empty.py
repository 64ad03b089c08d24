"""The empty map read between its cells from the same scene's exact map on finer cells (DirectionalEmpty's fine map)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from ease_of_reach.blocking.directional import (FINE_RATIO, DirectionalEmpty, DirectionalModel, fine_cells,
                                                pack_fine)
from ease_of_reach.blocking.hand import TOP
from ease_of_reach.errors import ErsError
from ease_of_reach.estimate import ers_estimate_at, estimator, load_model, shipped_model_path
from ease_of_reach.scene import load_default_scene

N_DIR = 17


def synthetic(fine_given: bool = True, calls: list | None = None):
    """A 4 x 4 map 0.1 m apart whose direction 0 reaches up to x = -0.07 m (the fine map knows; the cells
    at x = -0.15 and -0.05 say 1 and 0), every other direction everywhere."""
    dx = np.array([-0.15, -0.05, 0.05, 0.15])
    fdx = fine_cells(dx)
    ok = np.ones((N_DIR, 4, 4))
    ok[0, :, 1:] = 0
    fine = np.ones((N_DIR, 20, 20))
    fine[0] = (fdx[None, :] <= -0.07 + 1e-9).astype(float)

    def source():
        if calls is not None:
            calls.append(1)
        return fine, None

    return DirectionalEmpty(dx, dx, ok, 17, fine=fine if fine_given else source), fine


def test_fine_cells_hold_every_cell_of_the_map():
    dx = (np.arange(20) - 9.5) * 0.1
    f = fine_cells(dx)
    assert len(f) == 100 and np.allclose(np.diff(f), 0.02)
    np.testing.assert_allclose(f[FINE_RATIO * np.arange(20) + FINE_RATIO // 2], dx, atol=1e-12)
    np.testing.assert_allclose(f, (np.arange(100) - 49.5) * 0.02, atol=1e-12)  # the 2 cm grid on the cup


def test_between_cells_the_fine_map_is_read_and_at_them_the_map():
    e, fine = synthetic()
    at_fine = np.array([[-0.09, 0.05], [-0.07, 0.05], [-0.05 - 0.02 * 0.5, 0.05]])
    got = e.read.at(at_fine)[:, 0]
    np.testing.assert_allclose(got[:2], [1.0, 1.0])  # reached up to -0.07 m: the bilinear reading said 0.4 and 0.2
    assert got[2] == pytest.approx(0.5)  # half way between a fine cell that reaches and one that does not
    np.testing.assert_allclose(e.at(at_fine[:2])[:, 0], [0.4, 0.2])  # the map's own cells, bilinearly
    assert e.at_cells(np.array([[-0.15, 0.05], [0.05, -0.05]]))
    assert not e.at_cells(np.array([[-0.15, 0.05], [0.06, -0.05]]))
    np.testing.assert_allclose(e.fine_total.at(at_fine[:1]), [17.0])
    np.testing.assert_allclose(e.weighted(np.ones(TOP), fine=True).at(at_fine[1:2]), [16.0])


def test_sharpen_keeps_the_blocked_fraction_and_is_the_values_at_the_cells():
    e, fine = synthetic()
    values = e.ok.copy()
    values[3] *= 0.25  # a direction the body check gives a quarter chance everywhere
    sharp = e.sharpen(values)
    at = FINE_RATIO * np.arange(4) + FINE_RATIO // 2
    np.testing.assert_allclose(sharp[:, at[:, None], at[None, :]], values)
    np.testing.assert_allclose(sharp[3], 0.25 * fine[3])
    np.testing.assert_allclose(sharp[0], fine[0])  # nothing blocked: the fine map itself


def test_a_fine_map_given_as_a_function_is_computed_on_the_first_reading_between_cells_only():
    calls: list = []
    e, fine = synthetic(fine_given=False, calls=calls)
    assert e.has_fine and not calls
    assert e.at_cells(np.array([[-0.15, -0.15]]))  # a reading at the cells needs no fine map
    np.testing.assert_allclose(e.read.at(np.array([[-0.09, 0.05]]))[:, 0], [1.0])
    e.read.at(np.array([[-0.07, 0.05]]))
    assert len(calls) == 1


def test_the_model_file_round_trips_its_fine_map_and_rejects_a_bad_one():
    m = load_model()
    assert m.empty.fine is not None and m.empty.fine.shape == (N_DIR, 100, 100)
    d = m.to_dict()
    back = DirectionalModel.from_dict(json.loads(json.dumps(d)))
    np.testing.assert_array_equal(back.empty.fine, m.empty.fine)
    bad = copy.deepcopy(d)
    bad["empty"]["fine"]["bits"] = d["empty"]["fine"]["bits"][:-8]
    with pytest.raises(ErsError, match=r"empty\.fine.*bytes"):
        DirectionalModel.from_dict(bad, source="m.json")
    bad["empty"]["fine"]["bits"] = "not base64!"
    with pytest.raises(ErsError, match=r"empty\.fine.*base64"):
        DirectionalModel.from_dict(bad, source="m.json")
    other = m.empty.fine.copy()
    other[:, 2, 2] = 1 - other[:, 2, 2]  # a cell of the map's own (index 5 k + 2)
    bad["empty"]["fine"]["bits"] = pack_fine(other)
    with pytest.raises(ErsError, match=r"m\.json.*empty\.fine.*differs from ok at 17"):
        DirectionalModel.from_dict(bad, source="m.json")
    bad["empty"]["fine"] = {"ratio": 4, "bits": d["empty"]["fine"]["bits"]}
    with pytest.raises(ErsError, match=r"empty\.fine.*odd"):
        DirectionalModel.from_dict(bad, source="m.json")
    del bad["empty"]["fine"]  # optional: a model from before reads between its cells as before
    assert DirectionalModel.from_dict(bad).empty.fine is None


def test_the_shipped_model_is_read_at_the_placement_lattice_from_its_fine_map():
    """With no obstacles the estimate at a base of the 2 cm lattice (through the cells) is the fine map's
    count there, a whole number of directions; on the map's cells, with obstacles, it is what the map
    alone gives (the fine map changes nothing there)."""
    m = load_model()
    scene = load_default_scene()
    cup = np.asarray(scene.target.position)
    e = m.empty
    rng = np.random.default_rng(3)
    iy, ix = rng.integers(20, 80, 40), rng.integers(20, 80, 40)
    rel = np.column_stack([e.fdx[ix], e.fdy[iy]])
    empty = scene.model_copy(update={"obstacles": ()})
    cdgt = ers_estimate_at(empty, cup + rel, m) * m.cdgt_max_empty
    np.testing.assert_allclose(cdgt, e.fine.sum(axis=0)[iy, ix], atol=1e-9)
    coarse = m.with_empty(e.on_cells())
    gx, gy = scene.grid_xy()
    cells = np.stack(np.meshgrid(gx, gy), -1).reshape(-1, 2)
    np.testing.assert_array_equal(ers_estimate_at(scene, cells, m), ers_estimate_at(scene, cells, coarse))
    np.testing.assert_array_equal(m.direction_survival(scene, cells), coarse.direction_survival(scene, cells))
    between = cells + [0.02, -0.04]
    assert np.abs(ers_estimate_at(scene, between, m) - ers_estimate_at(scene, between, coarse)).max() > 0.05


def test_the_count_is_the_sum_of_the_directions_between_cells_too():
    m = load_model()
    scene = load_default_scene()
    rng = np.random.default_rng(5)
    p = np.asarray(scene.target.position) + rng.uniform(-0.7, 0.7, (300, 2))
    ps = estimator(m, scene=scene).prepare(scene)
    np.testing.assert_allclose(m.direction_survival(ps, p).sum(axis=1) / m.cdgt_max_empty,
                               ers_estimate_at(ps, p), atol=1e-9)


def test_the_shipped_per_direction_models_carry_their_fine_maps():
    """The JACO's and the Panda's. The UR5's has none: its empty map is engine 4's, of the trained cup,
    which is wider than its hand (today's engine reaches it from no base, and the estimate refuses it)."""
    for arm in ("jaco", "panda"):
        d = json.loads(shipped_model_path(arm).read_text())
        assert d["empty"]["fine"]["ratio"] == FINE_RATIO, arm
        m = load_model(arm=arm)
        np.testing.assert_array_equal(m.empty.fine[:, 2::5, 2::5], m.empty.ok)


def lazy_copy(m, scene, source=None):
    """``m`` (the shipped JACO model) with its empty map's fine map computed where it is read: from the
    shipped whole fine map (``source`` None) or from the exact engine (``source`` "engine")."""
    from ease_of_reach.estimate import LazyFineMap
    from ease_of_reach.exact.empty import empty_scene_for

    e = m.empty
    full = e.fine
    options = json.dumps({k: float(v) for k, v in m.options.items()}, sort_keys=True)
    src = None if source == "engine" else (lambda cells: full[:, cells[:, 1], cells[:, 0]])
    lazy = LazyFineMap(empty_scene_for(scene, len(e.dx), 0.1), e.ok, options, None, False, quarter=False,
                       source=src)
    out = copy.copy(m)
    out.empty = DirectionalEmpty(e.dx, e.dy, e.ok, e.cdgt_max_empty, e.fill, lazy)
    return out, lazy


def test_the_fine_bound_holds_the_shipped_fine_maps():
    from ease_of_reach.estimate import fine_bound

    for arm in ("jaco", "panda"):
        m = load_model(arm=arm)
        bound = fine_bound(m.empty.ok, FINE_RATIO)
        assert not ((m.empty.fine > 0.5) & (bound < 0.5)).any(), arm  # no fine cell reaches beyond its bound
        np.testing.assert_array_equal(bound[:, 2::5, 2::5], m.empty.ok)
        assert bound.sum() < 0.9 * bound.size  # a bound, not everything


def test_the_window_max_is_scipys_maximum_filter():
    """The fine bound's 5 x 5 window, in NumPy (no ``scipy.ndimage`` import in a placement): the numbers of
    scipy's ``maximum_filter`` with zeros beyond the edge, negative entries and small planes included."""
    from scipy.ndimage import maximum_filter

    from ease_of_reach.estimate import window_max

    rng = np.random.default_rng(3)
    for shape in [(17, 40, 40), (3, 5, 7), (2, 1, 1), (1, 3, 2)]:
        a = rng.normal(size=shape)
        for half in (1, 2):
            want = maximum_filter(a, size=(1, 2 * half + 1, 2 * half + 1), mode="constant", cval=0.0)
            np.testing.assert_array_equal(window_max(a, half), want)


def test_a_fine_map_computed_where_it_is_read_gives_the_same_estimates_and_placement():
    """Read between the cells, the lazily computed fine map is the whole one; the placement, which scores
    every base on its bounds and computes only its picks' cells, chooses what the whole map chooses."""
    from ease_of_reach.placement import place

    m = load_model()
    scene = load_default_scene()
    lazy_m, lazy = lazy_copy(m, scene)
    rng = np.random.default_rng(11)
    p = np.asarray(scene.target.position) + rng.uniform(-0.6, 0.6, (40, 2))
    np.testing.assert_allclose(ers_estimate_at(scene, p, lazy_m), ers_estimate_at(scene, p, m), atol=1e-12)
    np.testing.assert_allclose(lazy_m.direction_survival(scene, p), m.direction_survival(scene, p), atol=1e-12)
    assert (lazy.known & ~lazy.coarse).sum() <= 4 * len(p)  # the four fine cells around each base read

    lazy_m, lazy = lazy_copy(m, scene)
    a, b = place(scene, model=m), place(scene, model=lazy_m)
    assert a.best == b.best and a.runners_up == b.runners_up
    assert (lazy.known & ~lazy.coarse).sum() < 0.15 * lazy.known.size
    with lazy.bounds():  # inside, nothing is computed: the bound reads at least the whole map's estimate
        q = np.asarray(scene.target.position) + rng.uniform(-0.6, 0.6, (200, 2))
        before = lazy.known.sum()
        assert (ers_estimate_at(scene, q, lazy_m) >= ers_estimate_at(scene, q, m) - 1e-12).all()
        assert lazy.known.sum() == before


def test_a_reading_whose_fine_cells_were_computed_since_its_bounds_reads_them():
    """Where the obstacles block no cached grasp, the count between the cells is one grid of the fine
    map weighted by the hand's terms, kept in the model's memo: a fine map computed where it is read
    must not give the grid built on its bounds again once it has gained cells (heldout02's placement
    scored a base on its bounds, 14 directions where the computed fine cells hold 9)."""
    from ease_of_reach.scene import scene_from_dict

    m = load_model()
    d = load_default_scene().to_dict()
    d["obstacles"] = [{"shape": "box", "position": [0.8, -0.65], "size": [0.03, 0.03, 0.03], "yaw": 0.0}]
    scene = scene_from_dict(d)
    rng = np.random.default_rng(5)
    p = np.asarray(scene.target.position) + rng.uniform(-0.6, 0.6, (60, 2))
    whole = ers_estimate_at(scene, p, m)
    lazy_m, lazy = lazy_copy(m, load_default_scene())
    lazy_m.memo = copy.copy(m.memo)  # its own memo (a copy starts empty), as a model built on its own map has
    prepared = lazy_m.prepare(scene)
    assert prepared.body_grasps is None  # the path in question: nothing blocked, one weighted grid
    with lazy.bounds():  # the placement's first pass: upper bounds where nothing is computed yet
        bound = ers_estimate_at(prepared, p)
    assert (bound > whole + 1e-9).sum() >= 5 and (bound >= whole - 1e-12).all()
    np.testing.assert_allclose(ers_estimate_at(prepared, p), whole, atol=1e-12)  # computed now: the whole map's
    assert lazy.covered(p - np.asarray(scene.target.position))


def test_the_engine_computes_a_fine_cell_as_the_whole_fine_map_has_it(tmp_path, monkeypatch):
    """A few fine cells of the default cup computed by the exact engine on their own are the shipped whole
    fine map's there (the engine's seeds are per cell), and they are cached for the next process."""
    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    m = load_model()
    scene = load_default_scene()
    lazy_m, lazy = lazy_copy(m, scene, "engine")
    # a fine cell's centre (it alone is read) and a point half way between two fine cells, 0.3-0.4 m out
    rel = np.array([[-0.33, -0.11], [-0.30, 0.17]])
    lazy_m.empty.cover(rel)
    got = lazy.known & ~lazy.coarse
    assert got.sum() == 3
    np.testing.assert_array_equal(lazy.values[:, got], m.empty.fine[:, got])
    assert list(tmp_path.glob("fine-part-*.npz"))
    _, again = lazy_copy(m, scene, "engine")
    assert again.covered(rel) and again.computed_cells == 0


def test_a_placement_of_two_targets_computes_their_picks_cells_and_chooses_the_same():
    from ease_of_reach.placement import place
    from ease_of_reach.scene import scene_from_dict

    m = load_model()
    d = load_default_scene().to_dict()
    d["target"] = [{"position": [0.0, 0.0]}, {"position": [0.25, -0.45], "weight": 0.5}]
    scene = scene_from_dict(d)
    lazy_m, lazy = lazy_copy(m, load_default_scene())  # both cups read the one cup-relative fine map
    a, b = place(scene, model=m), place(scene, model=lazy_m)
    assert a.best == b.best and a.runners_up == b.runners_up
    assert 0 < (lazy.known & ~lazy.coarse).sum() < 0.3 * lazy.known.size


def test_every_round_of_the_lazy_fine_map_has_a_bar_on_a_terminal_and_its_lines_say_what_runs():
    """The UR3's first placement of a bottle computed five rounds of 54-100 bases (30-40 s each on 2
    loaded cores) with a line each and no bar; then a round of 50 bases or fewer said nothing at all
    (a JACO box of one's own: 32 of 36 rounds, 27 s in silence). Every round has its bar on a terminal
    (--no-progress, bars_drawn, turns it off); a large round, a map's first and then one round every few
    seconds have their line, with the rounds since."""
    from ease_of_reach.estimate import fine_round_progress
    from ease_of_reach.exact.executor import bars_drawn

    for n in (1, 50, 500):
        bar = fine_round_progress("compute", n, True, True)
        assert bar is not None and bar.desc == "fine map" and bar.unit == "cell"
    assert fine_round_progress("screen", 3, True, False) is None  # on a pipe or a log file: the line alone
    assert fine_round_progress("compute", 500, False, True) is None  # no progress: no line, no bar
    assert fine_round_progress("compute", 0, True, True) is None  # nothing to compute
    with bars_drawn(False):
        assert fine_round_progress("compute", 5, True, True).bar(5).disable


def test_a_small_round_of_the_lazy_fine_map_is_announced(tmp_path, monkeypatch, capsys):
    """A round of one base, through the engine: its screen and its computation each call the round's
    progress (a bar on a terminal), the map's first round prints its line, a later small one its line once
    the seconds between lines have passed (and a large one always); ``progress`` False: nothing."""
    import importlib

    from ease_of_reach.estimate import LazyFineMap
    from ease_of_reach.exact.empty import empty_scene_for

    monkeypatch.setenv("ERS_CACHE_DIR", str(tmp_path))
    m = load_model()
    options = json.dumps({k: float(v) for k, v in m.options.items()}, sort_keys=True)
    rel = np.array([[-0.33, -0.11]])  # a fine cell's centre 0.35 m out: one base read
    est = importlib.import_module("ease_of_reach.estimate")  # (the package's `estimate` is the function)
    calls = []
    progress = est.fine_round_progress
    monkeypatch.setattr(est, "fine_round_progress", lambda kind, n, *a, **k: calls.append((kind, n)) or
                        progress(kind, n, *a, **k))

    def lazy(on):
        out = LazyFineMap(empty_scene_for(load_default_scene(), len(m.empty.dx), 0.1), m.empty.ok, options, None,
                          on, quarter=False)
        out._setup()
        return out

    quiet = lazy(False)
    with quiet.screening():
        assert quiet.cover(rel)
    assert quiet.cover(rel) and quiet.computed_cells == 1
    assert calls == [("screen", 1), ("compute", 1)] and capsys.readouterr().err == ""
    quiet.flush()  # (else the next map of the scene would write what it holds back)
    for f in tmp_path.glob("fine-part-*.npz"):
        f.unlink()  # computed again, not read from the cache
    said = lazy(True)
    with said.screening():
        assert said.cover(rel)
    assert capsys.readouterr().err.splitlines() == [
        "ers: the fine map between the cells: screening 1 of its bases (the directions an IK branch reaches)"]
    said.rounds.last_line -= est.FINE_LINE_EVERY  # the seconds between two lines passed
    assert said.cover(rel) and said.computed_cells == 1
    assert calls[2:] == [("screen", 1), ("compute", 1)]
    assert capsys.readouterr().err.splitlines() == [
        "ers: the fine map between the cells: computing 1 of its bases (then cached; round 2: 1 bases screened, "
        "1 computed so far)"]
    st = est.FineRounds(rounds=2, last_line=said.rounds.last_line)
    progress("compute", 3, True, False, state=st)  # a small round within the seconds: no line
    progress("compute", est.FINE_ROUND_SAID + 1, True, False, state=st)  # a large one: its line
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and f"computing {est.FINE_ROUND_SAID + 1} of its bases" in err[0] and st.rounds == 4
    # what a base took so far known: a round said for its expected time, not its size
    progress("screen", 2 * est.FINE_ROUND_SAID, True, False, state=st, seconds_each=0.002)  # 0.2 s: no line
    progress("screen", 40, True, False, state=st, seconds_each=est.FINE_LINE_EVERY / 20)  # 10 s: its line
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "screening 40 of its bases" in err[0] and st.rounds == 6


def test_a_direction_only_the_fine_cells_reach_is_checked_at_its_own_grasp():
    """A fine cell's direction that no cell of the map around reaches has no cached grasp for the body
    check; ``fine_only_blocked`` checks the fine cell's own grasps (every IK branch's pre-grasp and
    approach, in the empty scene) against the scene's obstacles: lost where a box stands over that base
    (the arm's lower links in it at every grasp), kept where the only obstacle is far away, nothing to
    say without obstacles."""
    from ease_of_reach.scene import scene_from_dict

    m = load_model()
    e = m.empty
    fine = e.fine
    rel, where, reach = e._fine_points
    fiy, fix = 40, 30  # a fine cell 0.39 m and 0.19 m from the cup, between the map's cells
    k = int(np.flatnonzero(fine[:, fiy, fix] > 0.5)[0])  # a direction it reaches
    ok = e.ok.copy()
    (i, j, t, u), n = where, len(e.fdx)
    ii, jj = int(i[fiy * n + fix]), int(j[fiy * n + fix])
    ok[k, max(jj - 1, 0):jj + 1, max(ii - 1, 0):ii + 1] = 0.0  # no cell around reaches it now
    doctored = m.with_empty(DirectionalEmpty(e.dx, e.dy, ok, e.cdgt_max_empty, e.fill, fine))
    cup = load_default_scene().target.position
    d = load_default_scene().to_dict()

    def scene(obstacles):
        return scene_from_dict({**d, "obstacles": obstacles})

    assert doctored.fine_only_blocked(scene([]), cup) is None
    base = np.asarray(cup, dtype=float) + [e.fdx[fix], e.fdy[fiy]]
    wall = [{"shape": "box", "position": [float(base[0]), float(base[1])], "size": [0.16, 0.16, 0.5], "yaw": 0.0}]
    lost = doctored.fine_only_blocked(scene(wall), cup)
    assert lost is not None and lost[k, fiy, fix]
    far = [{"shape": "box", "position": [0.8, 0.6], "size": [0.1, 0.1, 0.1], "yaw": 0.0}]
    got = doctored.fine_only_blocked(scene(far), cup)
    assert got is None or not got[k, fiy, fix]


def test_between_the_cells_the_home_at_the_base_itself_is_checked(monkeypatch):
    """A base between the map's cells whose home meets an obstacle that the homes of the cells around
    miss: the engine finds no home there (every direction ``in_collision``), and the estimate is 0 there
    (``home_blocked``), where reading the cells around alone it is not; at the cells around it is the
    cells' own. Sound on the bases around it: called blocked only where the engine finds no home."""
    from ease_of_reach.arm.recheck import place
    from ease_of_reach.exact.evaluator import CellEvaluator
    from ease_of_reach.exact.records import ExactOptions
    from ease_of_reach.scene import scene_from_dict

    m = load_model()
    e = m.empty
    d = load_default_scene().to_dict()
    empty_scene = scene_from_dict({**d, "obstacles": []})
    cup = np.asarray(empty_scene.target.position, dtype=float)
    p = cup + [-0.41, 0.09]  # between the cells (-0.45 / -0.35, 0.05 / 0.15 from the cup)
    assert not e.at_cells((p - cup)[None])
    z = empty_scene.base_height
    ev = CellEvaluator(empty_scene, ExactOptions())
    try:
        branches = ev.home_branches(np.array([p[0], p[1], z]))
    finally:
        ev.close()
    assert branches
    # a thin post under the lowest finger sphere of the home there, its top 1 cm into it
    hand = np.flatnonzero(ev.cover.joint == ev.cover.joint.max())
    C, _, _ = place(ev.cover, branches[0][None], p[None], z)
    low = hand[np.argmin(C[0, hand, 2] - ev.cover.radius[hand])]
    top = float(C[0, low, 2] - ev.cover.radius[low] + 0.01 - empty_scene.table.height)
    post = {"shape": "box", "position": [float(C[0, low, 0]), float(C[0, low, 1])], "size": [0.02, 0.02, top],
            "yaw": 0.0}
    scene = scene_from_dict({**d, "obstacles": [post]})
    cells = cup + np.array([[x, y] for x in (-0.45, -0.35) for y in (0.05, 0.15)])
    engine = CellEvaluator(scene, ExactOptions())
    try:
        assert engine.home(np.array([p[0], p[1], z])) is None  # the engine: nowhere to start a path from
        assert all(engine.home(np.array([c[0], c[1], z])) is not None for c in cells)
        around = p + np.array([[dx, dy] for dx in (-0.035, 0.0, 0.035) for dy in (-0.035, 0.0, 0.035)])
        said = m.home_blocked(scene, cup, around)
        none = np.array([engine.home(np.array([b[0], b[1], z])) is None for b in around])
    finally:
        engine.close()
    assert said[4] and not said.all()
    assert not (said & ~none).any()  # never blocked where the engine finds a home
    assert (m.ers_at(scene, cells) > 0).all()  # the cells around keep their homes
    assert m.ers_at(scene, p[None])[0] == 0.0
    assert (m.direction_survival(scene, p[None]) == 0.0).all()
    monkeypatch.setattr(DirectionalModel, "home_blocked", lambda *a, **k: None)
    assert m.ers_at(scene, p[None])[0] > 0.0  # the cells around alone: not 0


def test_the_home_configurations_of_many_bases_are_the_engines():
    """``home_configurations`` (every base at once, as ``home_blocked`` asks) gives at each base the IK
    answers ``home`` tries there, bit for bit."""
    from ease_of_reach.exact.evaluator import CellEvaluator
    from ease_of_reach.exact.records import ExactOptions

    sc = load_default_scene()
    ev = CellEvaluator(sc, ExactOptions())
    try:
        rng = np.random.default_rng(3)
        P = np.column_stack([rng.uniform(-0.8, 0.8, (24, 2)), np.full(24, sc.base_height)])
        q, ok = ev.home_configurations(P)
        assert q.shape[:2] == ok.shape and ok.any()
        for i, p in enumerate(P):
            qh, okh, _, _ = ev._home_solutions(p)
            np.testing.assert_array_equal(okh, ok[i])
            np.testing.assert_array_equal(qh[okh], q[i][ok[i]])
    finally:
        ev.close()
