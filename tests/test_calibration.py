"""The calibrated chance that a base is feasible, and placement asking for a base the estimate is sure of."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.blocking import calibration as C
from ease_of_reach.blocking.calibration import Calibration, calibration_for
from ease_of_reach.errors import ErsError
from ease_of_reach.estimate import load_model, shipped_model_path


def test_fit_is_monotone_and_matches_the_shares():
    rng = np.random.default_rng(0)
    e = rng.uniform(0, 12, 20000)
    f = rng.random(20000) < np.clip(e / 6, 0, 1)  # true chance rises with the count
    e[:500], f[:500] = 0.0, False
    cal = Calibration.fit(e, f)
    assert all(a <= b for a, b in zip(cal.p, cal.p[1:])) and cal.p0 == 0.0
    k = np.searchsorted(np.asarray(cal.edges), e, side="right") - 1
    for b in range(len(cal.p)):
        m = (k == b) & (e > 0)
        if m.sum() > 200:
            assert cal.p[b] == pytest.approx(f[m].mean(), abs=0.02)
    assert cal.p_feasible(np.array([0.0]))[0] == 0.0 and cal.p_feasible(np.array([11.0]))[0] > 0.95
    # a violation pooled away: a lower share after a higher one
    bad = Calibration.fit(np.r_[np.full(100, 0.3), np.full(100, 0.7)], np.r_[np.ones(100, bool), np.zeros(100, bool)])
    assert bad.p[0] == bad.p[1] == pytest.approx(0.5) and bad.edges == (0.0, 0.5)  # the empty bins merged


def test_a_bin_of_no_cells_carries_no_chance():
    # counts 0.3 (never feasible) and 2.5 (always): the bins 0–0.25, 0.5–1, 1–2 and 3 up see no cell
    e = np.r_[np.full(40, 0.3), np.full(60, 2.5)]
    f = np.r_[np.zeros(40, bool), np.ones(60, bool)]
    cal = Calibration.fit(e, f)
    assert cal.n == (40, 60) and cal.p == (0.0, 1.0)  # only bins some cell fell in
    assert cal.edges == (0.0, 2.0)  # 0–0.25 and 0.25–0.5 .. 1–2 are one bin; 2–3 and up another
    got = cal.p_feasible(np.array([0.1, 0.3, 0.9, 1.9, 2.5, 9.0]))
    assert got.tolist() == [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]  # 0.9 and 1.9 read the bin below them, not a guess
    # a table written with a placeholder in a bin of no cells loads without it
    old = Calibration.from_dict({"edges": [0.0, 0.25, 0.5, 1.0], "p": [0.0, 0.5, 0.9, 1.0], "n": [66, 0, 112, 5]})
    assert old.edges == (0.0, 0.5, 1.0) and old.p == (0.0, 0.9, 1.0) and old.n == (66, 112, 5)
    assert 0.5 not in old.p_feasible(np.linspace(0.01, 3, 300))
    assert Calibration.from_dict({"edges": [0.0, 1.0], "p": [0.2, 0.9], "n": [0, 7]}).edges == (0.0,)
    with pytest.raises(ValueError, match="nothing to calibrate"):
        Calibration.fit(np.zeros(5), np.zeros(5, bool))


def test_shipped_calibrations_load_for_their_arm_and_kind():
    for arm in ("jaco", "panda"):
        for kind in ("recheck", "eq4"):
            cal = calibration_for(load_model(shipped_model_path(arm, kind)))
            assert cal is not None and all(a <= b for a, b in zip(cal.p, cal.p[1:])) and sum(cal.n) > 1000
            assert min(cal.n) > 0  # every bin's chance was measured on some cells
    # the UR5's was fitted on cup scenes its plates cannot grasp (engine 4 refuses them): none ships
    assert calibration_for(load_model(shipped_model_path("ur5"))) is None
    assert calibration_for(load_model(shipped_model_path("jaco"))).p0 <= 0.01  # at an estimate of 0: almost never feasible
    with pytest.raises(ErsError, match="not a calibration table"):
        Calibration.from_dict({"edges": [0, 1], "p": [0.9, 0.1], "n": [1, 1]})


def test_placement_asks_for_a_base_the_estimate_is_sure_of(monkeypatch):
    from ease_of_reach.placement import PlacementOptions, place
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()
    # a wide localisation error, so that the robust choice is not the base of the largest count (with the
    # default 3 cm it is, in this scene, since the arm's body at the cached grasps is checked)
    opts = PlacementOptions(localisation_sigma=0.2)
    usual = place(scene, opts).best
    assert usual.p_feasible is not None and usual.p_feasible >= C.MIN_FEASIBLE
    cmax = load_model().cdgt_max_empty
    est = usual.ers * cmax
    # a calibration that doubts every base estimated within half a direction of the usual choice's count
    # or above it (the re-check counts whole directions at its cells: no base there beats that count by a
    # fraction) and trusts the others
    doubt = Calibration((0.0, est - 0.5), (0.99, 0.5), (1, 1))
    monkeypatch.setattr(C, "calibration_for", lambda e: doubt)
    sure = place(scene, opts).best
    assert sure.ers * cmax < est - 0.5 and sure.p_feasible == 0.99 and tuple(sure.base_xy) != tuple(usual.base_xy)
    # no base is sure: the best one anyway, its doubt reported
    monkeypatch.setattr(C, "calibration_for", lambda e: Calibration((0.0,), (0.5,), (1,)))
    anyway = place(scene, opts).best
    assert tuple(anyway.base_xy) == tuple(usual.base_xy) and anyway.p_feasible == 0.5
