"""The exact engine's approach following and near-copy tests, compiled and stacked
(``kernels.follow_approaches``, ``evaluator._Stacks``): the same answers as their NumPy twins
(``CellEvaluator.approach_configs_of``, ``approach_configs``, ``_is_known``, ``_is_near``)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ease_of_reach.arm import kernels
from ease_of_reach.exact import evaluator
from ease_of_reach.exact.evaluator import CellEvaluator, _Stacks


def _column(rng, steps: int, nb: int, dof: int):
    """An IK column (steps, nb, dof) rad of branches drifting along an approach, about 60 % of them
    solutions, some rows exact copies of another (ties)."""
    base = rng.uniform(-2, 2, (nb, dof))
    Q = base[None] + np.cumsum(rng.normal(0, 0.05, (steps, nb, dof)), axis=0)
    Q[:, 1::7] = Q[:, 0::7][:, :Q[:, 1::7].shape[1]]  # ties: the first of equals is chosen
    ok = rng.random((steps, nb)) < 0.6
    ok[0, :4] = True
    Q[~ok] = np.where(rng.random((~ok).sum()) < 0.5, np.nan, 5.0)[:, None]  # what a non-solution holds
    return Q, ok


@pytest.mark.parametrize("dof", [6, 7])
def test_the_compiled_approaches_are_the_numpy_twins(monkeypatch, dof):
    if not kernels.COMPILED:
        pytest.skip("no compiled kernels")
    rng = np.random.default_rng(dof)
    for trial in range(30):
        steps, nb = int(rng.integers(1, 12)), int(rng.integers(1, 60))
        Q, ok = _column(rng, steps, nb, dof)
        if trial % 10 == 9 and steps > 2:
            ok[steps // 2] = False  # a step without a solution: every approach breaks
        sol_q, sol_ok = Q[None], ok[None]
        fake = SimpleNamespace(options=SimpleNamespace(max_approach_joint_step=float(rng.choice([0.05, 0.2, 10.0]))))
        start = np.flatnonzero(ok[0])
        got = CellEvaluator.approach_configs_of(fake, sol_q, sol_ok, 0, start)
        one = [CellEvaluator.approach_configs(fake, sol_q, sol_ok, 0, int(b)) for b in start]
        with monkeypatch.context() as m:
            m.setattr(evaluator, "follow_approaches", lambda *a: None)  # the NumPy twin
            want = CellEvaluator.approach_configs_of(fake, sol_q, sol_ok, 0, start)
            want_one = [CellEvaluator.approach_configs(fake, sol_q, sol_ok, 0, int(b)) for b in start]
        for a, b, c, d in zip(got, want, one, want_one):
            assert (a is None) == (b is None) == (c is None) == (d is None)
            if a is not None:
                assert a.shape == (steps, dof) and np.array_equal(a, b) and np.array_equal(c, d) and np.array_equal(a, c)
    assert kernels.follow_approaches(np.zeros((3, 2, 8)), np.ones((3, 2), bool), [0], 1.0) is None  # 8 joints: the twin


def test_the_stacked_near_copies_are_the_one_by_one_verdicts():
    rng = np.random.default_rng(1)
    items = [rng.uniform(-1, 1, (11, 7)) for _ in range(12)] + [rng.uniform(-1, 1, (5, 7)), rng.uniform(-1, 1, (5, 7))]
    stacks = _Stacks(items[:6])
    for a in items[6:]:
        stacks.add(a)
    seen = [0, 0]
    for _ in range(300):
        src = items[int(rng.integers(len(items)))]
        q = src + rng.normal(0, 10.0 ** rng.uniform(-12, 0), src.shape)
        for tol in (1e-9, 0.05, 0.5):
            near = CellEvaluator._is_near(q, items, tol)
            assert stacks.within(q, tol) == near
            seen[near] += 1
        assert stacks.within(q, 1e-9, same_shape=True) == CellEvaluator._is_known(q, items)
    assert stacks.within(items[3].copy(), 0.0) and stacks.within(items[3].copy(), 1e-9, same_shape=True)
    assert not _Stacks([]).within(items[0], 1.0)
    assert seen[0] > 50 and seen[1] > 50  # both verdicts tested
