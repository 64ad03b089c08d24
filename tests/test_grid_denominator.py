"""Eq. 2's denominator: the estimate divides each target's count by what the exact map divides its CDGT
by, the largest count of that target's empty scene over the bases of the scene's grid (docs/MODEL.md,
"The denominator"), not by the largest over its empty map's own cells."""

from __future__ import annotations

import numpy as np
import pytest

from ease_of_reach.estimate import ers_estimate_at, estimate, estimate_targets, load_model
from ease_of_reach.exact import ExactOptions, compute_exact
from ease_of_reach.exact.engine import empty_cdgt_max
from ease_of_reach.scene import load_default_scene, scene_from_dict


@pytest.fixture(scope="module")
def two_targets():
    """Two of the trained cup (no own empty map to compute) on a 4 x 4 grid 0.1 m apart that leaves out
    the empty map's best cells: the primary's cells are its empty map's, the second cup's bases lie
    between its cells (2 cm fine cells, at which the fine map is the engine's own)."""
    d = load_default_scene().to_dict()
    c = d["target"]["position"]
    d["target"] = [{"position": [c[0], c[1]]}, {"position": [c[0] + 0.02, c[1] - 0.38], "weight": 0.5}]
    d["obstacles"] = []
    d["grid"] = {"cells": 4, "spacing": 0.1, "center": [c[0] + 0.6, c[1] + 0.4]}
    return scene_from_dict(d)


def test_each_targets_denominator_is_the_exact_maps(two_targets):
    """Each target's estimated map is divided by the exact map's CDGT_max(empty) of that target on this
    grid, here smaller than the largest of the empty map's own cells (which the estimate divided by)."""
    maps = estimate_targets(two_targets).maps
    exact = [empty_cdgt_max(two_targets.for_target(i), ExactOptions(), 0, workers=1) for i in range(2)]
    assert [m.cdgt_max_empty for m in maps] == exact
    assert max(exact) < load_model().empty.cdgt_max_empty  # the grid leaves out the best cells


def test_the_empty_estimate_is_the_exact_empty_map(two_targets):
    """Each target alone on the table: the estimate on the grid is the exact map's ERS at every cell (the
    counts are the engine's at these bases, and so is now the denominator), 1 at its best base; and the
    placement's reading (``ers_estimate_at``) of the same bases is the same."""
    x, y = two_targets.grid_xy()
    X, Y = np.meshgrid(x, y)
    bases = np.column_stack([X.ravel(), Y.ravel()])
    for i in range(2):
        alone = two_targets.for_target(i).empty()
        est = estimate(alone)
        exact = compute_exact(alone, ExactOptions(), seed=0, workers=1, progress=False, packaged=False).map
        np.testing.assert_allclose(est.ers, exact.ers, atol=1e-12)
        assert float(np.max(est.ers)) == 1.0
        np.testing.assert_allclose(ers_estimate_at(alone, bases).reshape(est.ers.shape) * est.cdgt_max_empty,
                                   np.asarray(est.ers) * est.cdgt_max_empty, atol=0.5)


def test_a_grid_between_the_estimates_cells_is_read_at_its_own_cells():
    """A grid whose cells lie between the estimate's own (a 6 x 6 grid 0.2 m apart: cells 0.1 m off the
    target, the estimate's 0.05 m off) gets the target's own map on cells through it, read at its own
    cells with their own grasps (between them it missed a gap one base fits in: 0 where the exact map has
    0.54); a spacing that no shift puts on them (0.15 m) is one warning naming the grid's fields; a grid on
    them and Eq. 4 (no cells of its own) are neither."""
    from ease_of_reach.blocking.estimator import grid_shift
    from ease_of_reach.estimate import estimator, load_model, off_cells_warning
    from ease_of_reach.scene import load_default_scene

    scene = load_default_scene()

    def on(cells, spacing):
        return scene.model_copy(update={"grid": scene.grid.model_copy(update={"cells": cells, "spacing": spacing})})

    cells = load_model().cell_centres
    assert grid_shift(scene, cells) is None and off_cells_warning(scene) is None  # 20 x 20, 0.1 m: its own
    assert grid_shift(on(6, 0.3), cells) is None and off_cells_warning(on(6, 0.3)) is None  # +-0.15 ...: among
    assert grid_shift(on(6, 0.2), cells) == (-0.05, -0.05) and off_cells_warning(on(6, 0.2)) is None
    assert grid_shift(on(5, 0.1), cells) == (-0.05, -0.05)  # 0, +-0.1, +-0.2
    w = off_cells_warning(on(6, 0.15))
    assert w is not None and w.startswith("grid.cells, grid.spacing: the grid's cells lie between") and "\n" not in w
    assert off_cells_warning(on(6, 0.15), load_model("eq4")) is None
    six = on(6, 0.2)
    from ease_of_reach.blocking.estimator import for_scene

    own = for_scene(estimator(load_model(), scene=six), six)
    dx, dy = own.cell_centres
    x, y = six.grid_xy()
    assert all(np.min(np.abs(dx - v)) < 1e-9 for v in x) and all(np.min(np.abs(dy - v)) < 1e-9 for v in y)
