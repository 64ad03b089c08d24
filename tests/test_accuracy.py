"""Accuracy guards: each shipped estimator against the exact map of one small real scene.

The scene is the embedded default one (its three obstacles within 0.4 m of the cup) on 8 x 8 cells
0.1 m apart around the cup, which are cells of the shipped models' own 20 x 20 grid (so both maps
divide by the same maximum CDGT of the empty scene, 15). The exact map is computed with the engine's
default settings (those the models were trained and evaluated with) on one process: about 2.5 s on
the lead's 2-core machine, its empty map included. Nothing here is a timing; the thresholds are on the
paper's ARE (Eq. 11) and on Type 3 cells (an infeasible base believed feasible, the error a user pays
for most).
"""

from __future__ import annotations

import pytest

from ease_of_reach.exact import ExactOptions, compute_exact
from ease_of_reach.metrics import accuracy
from ease_of_reach.scene import load_default_scene

from conftest import make_scene

GRID = {"cells": 8, "spacing": 0.1}


@pytest.fixture(scope="module")
def scene():
    return make_scene(load_default_scene().to_dict()["obstacles"], GRID)


@pytest.fixture(scope="module")
def exact(scene, cache_root):
    """The exact map (default settings, seed 0, one process; its empty map in the session cache)."""
    return compute_exact(scene, ExactOptions(), seed=0, workers=1, progress=False, cache_dir=cache_root).map


def test_the_scene_is_a_real_test(exact):
    """Enough relevant cells, some of them partly blocked: a map an estimate can get wrong."""
    assert exact.cdgt_max_empty == 15
    live = exact.ers > 0
    assert live.sum() >= 30
    assert ((exact.ers > 0) & (exact.ers < 1)).sum() >= 10


def test_default_estimate_accuracy(scene, exact):
    """The default (per-direction) estimate: ARE at most 0.01 and no Type 3 cell.

    Measured when the test was written (main at 5fc27d6): ARE 0.0015 over 44 relevant cells (one cell
    one direction off), Type 1 1, Type 2 0, Type 3 0. The threshold, 0.01, is about 6.6 times that:
    it allows some six (cell, direction) disagreements on this map and fails on a seventh, where the
    regressions worth catching (a blocking check that lets obstacles through, or blocks too much) move
    tens of cells by several directions. Checked: seven partly blocked cells one direction higher give
    ARE 0.012 (fails), one zero cell at 1/15 gives a Type 3 (fails), and either estimator ignoring the
    obstacles gives ARE 0.462 with 16 Type 3 cells.
    """
    from ease_of_reach.estimate import estimate

    est = estimate(scene)
    acc = accuracy(est.ers, exact.ers)
    assert acc.type3 == 0, acc
    assert acc.are <= 0.01, acc


def test_eq4_estimate_accuracy(scene, exact):
    """The paper's Eq. 4 (`--model eq4`, the shipped learned Gaussians): ARE at most 0.25 and no Type 3
    cell.

    Measured when the test was written (main at 5fc27d6): ARE 0.222 over 44 relevant cells (Type 1 43,
    Type 2 1, Type 3 0; above the exact ERS at 29 cells, below at 15). The threshold, 0.25, leaves 0.028
    of margin: raising every positive estimate by 0.1 fails it (ARE 0.254). Eq. 4 is deterministic
    given its model file, so only a change of the exact map, of the model or of Eq. 4's code moves it.
    On the 20 x 20 maps of Table 1 its ARE is 0.07-0.13 (docs/RESULTS.md): these 64 cells are the
    nearest to the obstacles, where it errs most.
    """
    from ease_of_reach.estimate import estimate, load_model, shipped_model_path

    est = estimate(scene, load_model(shipped_model_path(kind="eq4")))
    acc = accuracy(est.ers, exact.ers)
    assert acc.type3 == 0, acc
    assert acc.are <= 0.25, acc


def test_a_shifted_scene_is_new_to_the_memos_and_gives_the_same_map(scene):
    """evaluate.shifted (what the estimate's "new scene" timing estimates): every obstacle at a position
    no earlier call used, by far less than any verdict notices, so the same map."""
    import numpy as np

    from ease_of_reach.estimate import estimate
    from ease_of_reach.evaluate import shifted

    a, b = shifted(scene), shifted(scene)
    xs = {o.position[0] for sc in (scene, a, b) for o in sc.obstacles}
    assert len(xs) == 3 * len(scene.obstacles)
    one = shifted(scene, which={0})
    assert one.obstacles[0].position != scene.obstacles[0].position and list(one.obstacles[1:]) == list(scene.obstacles[1:])
    np.testing.assert_array_equal(estimate(a).ers, estimate(scene).ers)


#: The UR5's bottle scenes (``benchmarks/ur5_bottle_are.py``): the default table, a bottle 5 cm across
#: (inside the UR5's 5.5 cm plates) at the origin, and three obstacles around it.
UR5_TABLE = {"height": 0.75, "footprint": {"center": [0.4, 0.0], "size": [0.9, 1.4], "yaw": 0.0}}
UR5_BOTTLE = {"position": [0.0, 0.0], "radius": 0.025, "height": 0.15}
BOTTLE1 = [{"shape": "box", "position": [0.25, 0.10], "size": [0.15, 0.15, 0.20], "yaw": 0.0},
           {"shape": "cylinder", "position": [0.10, -0.22], "radius": 0.04, "height": 0.18},
           {"shape": "box", "position": [-0.05, 0.28], "size": [0.10, 0.10, 0.25], "yaw": 0.3}]
BOTTLE2 = [{"shape": "box", "position": [0.20, -0.05], "size": [0.12, 0.20, 0.30], "yaw": 0.0},
           {"shape": "cylinder", "position": [-0.02, -0.20], "radius": 0.05, "height": 0.22},
           {"shape": "box", "position": [0.05, 0.22], "size": [0.14, 0.14, 0.14], "yaw": 0.6}]


def _ur5_bottle_scene(obstacles, grid):
    from ease_of_reach.scene import scene_from_dict

    return scene_from_dict({"table": UR5_TABLE, "target": UR5_BOTTLE, "obstacles": obstacles, "grid": grid,
                            "arm": {"name": "ur5"}})


@pytest.mark.slow  # about a minute on 2 cores: the UR5's own empty map of the bottle and its other IK branches
def test_ur5_estimate_accuracy_on_a_bottle_its_plates_fit(cache_root):
    """The shipped UR5 estimate against its exact map on a scene its 5.5 cm plates can grasp: a bottle
    5 cm across and three obstacles around it (``benchmarks/ur5_bottle_are.py``'s ``bottle2``) on 8 x 8
    cells 0.1 m apart: ARE at most 0.01 and no Type 3 cell.

    The UR5's former model (1300 samples on the 8 cm cup its plates cannot grasp, trained before the
    arm's body was checked at the cached grasps) gave ARE 0.083 with 16 Type 3 cells on this scene's
    12 x 12 cells; the model trained around a 5 cm cup (25 samples, 2026-12-24) 0.0062 with none, and
    with the engine's re-plan where the body check counts (``body.paths``) 0.
    """
    from ease_of_reach.estimate import estimate

    scene = _ur5_bottle_scene(BOTTLE2, GRID)
    exact = compute_exact(scene, ExactOptions(), seed=0, workers=1, progress=False, cache_dir=cache_root).map
    assert exact.cdgt_max_empty == 17 and (exact.ers > 0).sum() >= 30
    est = estimate(scene)
    acc = accuracy(est.ers, exact.ers)
    assert acc.type3 == 0, acc
    assert acc.are <= 0.01, acc


@pytest.mark.slow  # about a minute on 2 cores: a 10 x 10 exact map, and the estimate's re-plan (~15 s of CPU)
def test_ur5_estimate_accuracy_where_the_engine_finds_no_path(cache_root):
    """The UR5 estimate re-planning where it counts (``body.paths``: off in the shipped model, which puts
    a new scene's speed first) on ``benchmarks/ur5_bottle_are.py``'s ``bottle1`` (a 15 cm cube 0.27 m
    from the bottle), 10 x 10 cells 0.1 m apart: ARE at most 0.01 and no Type 3 cell, where the body
    check alone is off (every cell it gets wrong an over-estimate: directions whose cached grasp is
    clear but to which RRT-Connect finds no path round the cube, ``no_path``).

    Measured when the test was written (2026-12-24): with the re-plan ARE 0 on these cells (0 on the
    scene's 12 x 12 too); without it 0.022 with 12 cells over, one of them Type 3 (0.0141 on the 12 x
    12). Both are asserted: the guard fails if the re-plan stops dropping those directions or the body
    check stops needing it.
    """
    from ease_of_reach.blocking.paths import PathCheck
    from ease_of_reach.estimate import estimate, load_model, shipped_model_path

    scene = _ur5_bottle_scene(BOTTLE1, {"cells": 10, "spacing": 0.1})
    exact = compute_exact(scene, ExactOptions(), seed=0, workers=1, progress=False, cache_dir=cache_root).map
    assert exact.cdgt_max_empty == 17 and (exact.ers > 0).sum() >= 50
    shipped = load_model(shipped_model_path(arm="ur5"))
    assert shipped.paths is None  # shipped without: a new scene in a tenth of a second, not in seconds
    model = shipped.with_paths(PathCheck())
    acc = accuracy(estimate(scene, model).ers, exact.ers)
    assert acc.type3 == 0, acc
    assert acc.are <= 0.01, acc
    without = accuracy(estimate(scene, model.with_paths(None)).ers, exact.ers)
    assert without.are > 0.01 and without.type1 >= 5, without  # the scene needs the re-plan
