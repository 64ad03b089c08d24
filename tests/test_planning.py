"""Tests of the OMPL seam (ease_of_reach.planning): RRT-Connect in joint space behind one checker."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ease_of_reach.planning import Planner, PlannerOptions, plan

TAU = 2.0 * np.pi
LOWER = np.array([-TAU, 0.82, 0.33, -TAU, 0.52, -TAU])
UPPER = np.array([TAU, 5.46, 5.95, TAU, 5.76, TAU])
START = np.array([-1.0, 2.0, 2.0, 0.0, 2.0, 0.0])
GOAL = np.array([1.0, 3.5, 3.5, 0.5, 3.5, 0.5])
CENTRE = (START + GOAL) / 2.0  # a joint-space ball obstacle of radius 1 rad between start and goal


def free(q: np.ndarray) -> bool:
    return True


def ball(q: np.ndarray) -> bool:
    d = q - CENTRE
    return float(d @ d) > 1.0


def dense_valid(path: np.ndarray, is_valid, step: float) -> bool:
    """Every consecutive pair of rows, interpolated at most `step` apart, satisfies is_valid."""
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        for t in np.linspace(0.0, 1.0, n + 1):
            if not is_valid(a + t * (b - a)):
                return False
    return True


def test_free_space_path_has_the_endpoints():
    path = plan(START, GOAL, free, LOWER, UPPER, seed=1)
    assert path is not None
    assert path.dtype == np.float64 and path.ndim == 2 and path.shape[1] == 6 and path.shape[0] >= 2
    np.testing.assert_array_equal(path[0], START)
    np.testing.assert_array_equal(path[-1], GOAL)
    assert np.all(path >= LOWER) and np.all(path <= UPPER)


@pytest.mark.parametrize("simplify", [False, True])
def test_path_around_a_ball_is_densely_valid(simplify):
    opts = PlannerOptions(simplify=simplify)
    assert not ball(np.linspace(START, GOAL, 11)[5])  # the straight line is blocked
    for seed in (1, 2, 3):
        path = plan(START, GOAL, ball, LOWER, UPPER, opts, seed=seed)
        assert path is not None
        np.testing.assert_array_equal(path[0], START)
        np.testing.assert_array_equal(path[-1], GOAL)
        assert path.shape[0] >= 3
        assert dense_valid(path, ball, opts.max_joint_step / 4.0)


def test_checker_receives_a_float_vector():
    seen = []

    def record(q):
        seen.append((type(q), q.dtype, q.shape))
        return True

    assert plan(START, GOAL, record, LOWER, UPPER, seed=1) is not None
    assert seen and set(seen) == {(np.ndarray, np.dtype(np.float64), (6,))}


def test_edges_are_checked_at_max_joint_step():
    # a full-blocking slab |q0| < 0.006 (thicker than one 0.01 rad step) must never be tunnelled through
    def slab(q):
        return abs(q[0]) >= 0.006

    opts = PlannerOptions(planning_time=0.2, max_joint_step=0.01)
    assert plan(START, GOAL, slab, LOWER, UPPER, opts, seed=1) is None


def test_invalid_start_or_goal_returns_none_quickly():
    opts = PlannerOptions(planning_time=5.0)
    t = time.perf_counter()
    assert plan(START, CENTRE, ball, LOWER, UPPER, opts, seed=1) is None  # goal inside the ball
    assert plan(CENTRE, GOAL, ball, LOWER, UPPER, opts, seed=1) is None  # start inside the ball
    outside = GOAL.copy()
    outside[1] = 6.0  # beyond the joint-1 bound
    assert plan(START, outside, free, LOWER, UPPER, opts, seed=1) is None
    assert time.perf_counter() - t < 0.5


def test_enclosed_goal_returns_none_after_the_budget():
    def shell(q):  # the goal sits inside an invalid spherical shell
        r = float(np.linalg.norm(q - GOAL))
        return not (0.3 < r < 0.5)

    opts = PlannerOptions(planning_time=0.2)
    t = time.perf_counter()
    assert plan(START, GOAL, shell, LOWER, UPPER, opts, seed=1) is None
    elapsed = time.perf_counter() - t
    assert 0.18 <= elapsed < 1.0
    # an iteration cap ends it earlier, deterministically
    t = time.perf_counter()
    assert plan(START, GOAL, shell, LOWER, UPPER, PlannerOptions(planning_time=5.0, max_iterations=20), seed=1) is None
    assert time.perf_counter() - t < 0.5


def test_same_seed_same_path_whatever_ran_before():
    first = plan(START, GOAL, ball, LOWER, UPPER, seed=5)
    for seed in (7, 8, None, 9):  # other queries in between, seeded and not
        plan(START, GOAL, ball, LOWER, UPPER, seed=seed)
        plan(START, GOAL, free, LOWER, UPPER, seed=seed)
    again = plan(START, GOAL, ball, LOWER, UPPER, seed=5)
    assert first is not None and again is not None
    np.testing.assert_array_equal(first, again)


def test_reused_planner_matches_plan():
    with Planner(ball, LOWER, UPPER) as planner:
        got = {s: planner.plan(START, GOAL, seed=s) for s in (5, 6, 7, 5, 6)}
        assert planner.plan(START, GOAL, seed=6) is not None
        again = planner.plan(START, GOAL, seed=5)
    for s in (5, 6, 7):
        np.testing.assert_array_equal(got[s], plan(START, GOAL, ball, LOWER, UPPER, seed=s))
    np.testing.assert_array_equal(again, got[5])


def test_simplified_path_is_deterministic_too():
    opts = PlannerOptions(simplify=True)
    a = plan(START, GOAL, ball, LOWER, UPPER, opts, seed=11)
    plan(START, GOAL, ball, LOWER, UPPER, opts, seed=12)
    b = plan(START, GOAL, ball, LOWER, UPPER, opts, seed=11)
    np.testing.assert_array_equal(a, b)


def test_different_seeds_give_different_paths():
    paths = [plan(START, GOAL, ball, LOWER, UPPER, seed=s) for s in range(1, 6)]
    assert all(p is not None for p in paths)
    distinct = {p.tobytes() for p in paths}
    assert len(distinct) >= 4


def test_fresh_process_reproduces_the_path_and_prints_nothing():
    """A seeded query gives the same path first in a fresh process as after other queries here; the
    process writes nothing to stderr (no OMPL log lines, no nanobind leak report at exit)."""
    plan(START, GOAL, ball, LOWER, UPPER, seed=3)  # make sure OMPL's RNG has been used in this process
    here = plan(START, GOAL, ball, LOWER, UPPER, seed=42)
    script = textwrap.dedent(
        """
        import sys, numpy as np
        sys.path[:0] = [sys.argv[1]]
        import test_planning as t
        from ease_of_reach.planning import plan
        p = plan(t.START, t.GOAL, t.ball, t.LOWER, t.UPPER, seed=42)
        sys.stdout.write(p.tobytes().hex())
        """
    )
    test_dir = __file__.rsplit("/", 1)[0]
    out = subprocess.run([sys.executable, "-c", script, test_dir], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
    np.testing.assert_array_equal(np.frombuffer(bytes.fromhex(out.stdout)).reshape(here.shape), here)


def test_no_console_output(capfd):
    plan(START, GOAL, ball, LOWER, UPPER, seed=1)
    plan(START, CENTRE, ball, LOWER, UPPER, seed=2)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_bad_arguments_raise():
    with pytest.raises(ValueError):
        PlannerOptions(max_joint_step=0.0)
    with pytest.raises(ValueError):
        plan(START[:5], GOAL, free, LOWER, UPPER)
    with pytest.raises(ValueError):
        Planner(free, UPPER, LOWER)


def balls(Q: np.ndarray) -> bool:
    """``ball`` of every row of Q, batched."""
    d = np.atleast_2d(Q) - CENTRE
    return bool(np.all(np.einsum("ij,ij->i", d, d) > 1.0))


def test_batched_edge_checks_give_the_same_paths():
    """With ``check_states`` the edges are checked in one batch each (the states OMPL's own validator
    checks): the same path for every seed, with and without the ball; the batch is really used."""
    calls = []

    def counted(Q):
        calls.append(len(Q))
        return balls(Q)

    for valid, batch in ((ball, counted), (free, lambda Q: True)):
        for seed in range(1, 9):
            with Planner(valid, LOWER, UPPER) as p1, Planner(valid, LOWER, UPPER, check_states=batch) as p2:
                a, b = p1.plan(START, GOAL, seed=seed), p2.plan(START, GOAL, seed=seed)
            assert a is not None and b is not None
            np.testing.assert_array_equal(a, b)
    assert len(calls) > 8 and max(calls) > 10


def test_batched_edge_checks_print_nothing_at_exit():
    """A planner with batched edge checks, in a fresh process: no nanobind leak report at exit."""
    script = textwrap.dedent(
        """
        import sys, numpy as np
        sys.path[:0] = [sys.argv[1]]
        import test_planning as t
        from ease_of_reach.planning import Planner
        p = Planner(t.ball, t.LOWER, t.UPPER, check_states=t.balls)
        assert p.plan(t.START, t.GOAL, seed=4) is not None
        q = Planner(t.ball, t.LOWER, t.UPPER, check_states=t.balls)
        q.plan(t.START, t.GOAL, seed=5)
        q.close()
        """
    )
    test_dir = __file__.rsplit("/", 1)[0]
    out = subprocess.run([sys.executable, "-c", script, test_dir], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stderr == ""
