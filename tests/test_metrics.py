"""The paper's accuracy measures (Eqs. 10-11, Type 1/2/3 errors) on small hand-made maps.

Every expected number below is worked out by hand in the comments, not computed by the code under test.
"""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.metrics import (AGREE, AGREE_ZERO, TYPE1, TYPE2, TYPE3, Accuracy, accuracy, are,
                                   error_types, relevant)

# A 3 x 3 example with every case in it. Cell by cell (row, col): act / est -> kind, |diff|
#   (0,0) 0   / 0    -> both zero, not in P
#   (0,1) 0.5 / 0.5  -> both positive and equal, diff 0
#   (0,2) 1.0 / 0.8  -> Type 1, diff 0.2
#   (1,0) 0   / 0.1  -> Type 3, diff 0.1
#   (1,1) 0.2 / 0    -> Type 2, diff 0.2
#   (1,2) 0   / 0    -> both zero, not in P
#   (2,0) 0.3 / 0.3  -> both positive and equal, diff 0
#   (2,1) 0   / 0.4  -> Type 3, diff 0.4
#   (2,2) 0   / 0    -> both zero, not in P
# #P = 6, sum of |diff| over P = 0.9, ARE = 0.15 (the plain mean over all 9 cells would be 0.1).
ACT = np.array([[0.0, 0.5, 1.0],
                [0.0, 0.2, 0.0],
                [0.3, 0.0, 0.0]])
EST = np.array([[0.0, 0.5, 0.8],
                [0.1, 0.0, 0.0],
                [0.3, 0.4, 0.0]])
P_EXPECTED = np.array([[False, True, True],
                       [True, True, False],
                       [True, True, False]])
TYPES_EXPECTED = np.array([[AGREE_ZERO, AGREE, TYPE1],
                           [TYPE3, TYPE2, AGREE_ZERO],
                           [AGREE, TYPE3, AGREE_ZERO]])


def test_codes_are_distinct():
    assert len({AGREE_ZERO, AGREE, TYPE1, TYPE2, TYPE3}) == 5


def test_relevant_set_excludes_cells_where_both_are_zero():
    P = relevant(EST, ACT)
    assert P.dtype == bool
    np.testing.assert_array_equal(P, P_EXPECTED)
    assert int(P.sum()) == 6


def test_are_is_the_mean_over_relevant_cells_only():
    assert are(EST, ACT) == pytest.approx(0.15, abs=1e-12)
    assert are(EST, ACT) != pytest.approx(np.abs(EST - ACT).mean())  # not the plain mean (0.1)
    # symmetric in its arguments: |est - act| and P are
    assert are(ACT, EST) == pytest.approx(0.15, abs=1e-12)


def test_error_types_per_cell():
    t = error_types(EST, ACT)
    assert t.shape == (3, 3)
    np.testing.assert_array_equal(t, TYPES_EXPECTED)


def test_accuracy_counts():
    a = accuracy(EST, ACT)
    assert isinstance(a, Accuracy)
    assert a.are == pytest.approx(0.15, abs=1e-12)
    assert (a.relevant, a.type1, a.type2, a.type3, a.cells) == (6, 1, 1, 2, 9)
    d = a.to_dict()
    assert set(d) == {"are", "relevant", "type1", "type2", "type3", "cells"}
    assert d["type3"] == 2


def test_swapping_est_and_act_swaps_type2_and_type3():
    a = accuracy(ACT, EST)  # now "est" is the former act
    assert (a.type1, a.type2, a.type3) == (1, 2, 1)


def test_all_zero_maps():
    z = np.zeros((3, 3))
    assert are(z, z) == 0.0
    a = accuracy(z, z)
    assert (a.are, a.relevant, a.type1, a.type2, a.type3, a.cells) == (0.0, 0, 0, 0, 0, 9)
    assert not relevant(z, z).any()
    assert (error_types(z, z) == AGREE_ZERO).all()


def test_identical_maps_have_no_error():
    a = accuracy(ACT, ACT.copy())
    # relevant cells of ACT: 0.5, 1.0, 0.2, 0.3 -> 4
    assert (a.are, a.relevant, a.type1, a.type2, a.type3) == (0.0, 4, 0, 0, 0)
    t = error_types(ACT, ACT)
    assert set(np.unique(t)) == {AGREE_ZERO, AGREE}


def test_one_sided_maps():
    # est all zero against act with 3 positive cells: every relevant cell is a Type 2 error.
    act = np.array([[0.0, 0.6, 0.0], [0.3, 0.0, 0.0], [0.0, 0.0, 0.9]])
    est = np.zeros((3, 3))
    a = accuracy(est, act)
    # ARE = (0.6 + 0.3 + 0.9) / 3 = 0.6
    assert a.are == pytest.approx(0.6, abs=1e-12)
    assert (a.relevant, a.type1, a.type2, a.type3) == (3, 0, 3, 0)
    b = accuracy(act, est)
    assert (b.relevant, b.type1, b.type2, b.type3) == (3, 0, 0, 3)


def test_type1_only_when_values_differ():
    act = np.array([[0.5, 0.25]])
    est = np.array([[0.5, 0.75]])
    a = accuracy(est, act)
    # P = both cells; diffs 0 and 0.5 -> ARE 0.25; one Type 1
    assert a.are == pytest.approx(0.25, abs=1e-12)
    assert (a.relevant, a.type1, a.type2, a.type3) == (2, 1, 0, 0)


def test_floating_point_noise_is_not_an_error():
    act = np.array([[0.0, 0.5], [0.25, 0.0]])
    est = act + np.array([[1e-12, 1e-13], [-1e-13, 0.0]])  # noise below the default tol 1e-9
    a = accuracy(est, act)
    # (0,0): 1e-12 counts as zero, so it is not relevant and no Type 3
    assert (a.relevant, a.type1, a.type2, a.type3) == (2, 0, 0, 0)
    assert a.are < 1e-12
    # with tol = 0 the same noise is a Type 3 and a Type 1 error
    b = accuracy(est, act, tol=0.0)
    assert (b.relevant, b.type1, b.type3) == (3, 2, 1)


def test_accepts_lists_and_1d():
    assert are([0.0, 1.0, 0.5], [0.0, 0.5, 0.5]) == pytest.approx(0.25)  # P = 2 cells, diffs 0.5, 0


@pytest.mark.parametrize("shape_b", [(3, 1), (2, 2), (9,), (3, 3, 1)])
def test_shape_mismatch_raises_are(shape_b):
    with pytest.raises(ValueError, match="shape"):
        are(np.ones((3, 3)), np.ones(shape_b))


@pytest.mark.parametrize("shape_b", [
    (3, 1), (2, 2), (9,),
    (3, 3, 1),
])
def test_shape_mismatch_raises_accuracy(shape_b):
    with pytest.raises(ValueError):
        accuracy(np.ones((3, 3)), np.ones(shape_b))


@pytest.mark.parametrize("func", [error_types, relevant], ids=["error_types", "relevant"])
def test_shape_mismatch_raises_for_broadcastable_shapes(func):
    with pytest.raises(ValueError):
        func(np.ones((3, 3)), np.ones((3, 1)))


@pytest.mark.parametrize("func", [error_types, relevant], ids=["error_types", "relevant"])
def test_shape_mismatch_raises_for_incompatible_shapes(func):
    with pytest.raises(ValueError):
        func(np.ones((3, 3)), np.ones((2, 2)))


def test_summary_table_quotes_the_paper_only_for_its_scenes():
    from ease_of_reach.evaluate import PAPER_ARE, paper_are, summary_markdown

    assert paper_are("scene2") == PAPER_ARE[1] and paper_are("scene7") == PAPER_ARE[6]
    assert paper_are("val01") is None and paper_are("scene8") is None and paper_are("scene10") is None
    row = {"obstacles": 3, "are": 0.05, "relevant": 10, "type1": 1, "type2": 0, "type3": 2,
           "placement_quality": 1.0, "reranked_quality": 1.0, "exact_seconds": 9.0, "estimate_seconds": 5e-4}
    text = summary_markdown([dict(row, scene="scene2", estimator="recheck"), dict(row, scene="val01", estimator="eq4")])
    lines = text.strip().splitlines()
    assert [ln.split("|")[-2].strip() for ln in lines[2:4]] == ["recheck", "eq4"]  # each row names its estimator
    assert lines[2].split("|")[4].strip() == "0.091"  # scene2: the paper's value
    assert lines[3].split("|")[4].strip() == ""  # not a Table 1 scene: none
    assert lines[4].split("|")[4].strip() == ""  # no mean of the paper's over other scenes than ours
    lines = summary_markdown([dict(row, scene="scene2"), dict(row, scene="scene4")]).strip().splitlines()
    assert lines[4].split("|")[4].strip() == f"{(PAPER_ARE[1] + PAPER_ARE[3]) / 2:.3f}"
