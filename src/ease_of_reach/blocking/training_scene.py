"""The geometry the single-obstacle dataset is drawn in and every learned model holds for.

The cup of the paper's running example (radius 4 cm, height 12 cm) at the world origin, on a table top
0.75 m above the floor, with the arm base on the table plane. A leaf module: the dataset, the fits,
the per-direction model, the figures and the estimate's training-geometry warning all read these
numbers from here, so none of them imports another for a constant. Lengths are metres.
"""

from __future__ import annotations

#: The dataset's cup, as a scene's ``target`` entry.
TARGET = {"position": [0.0, 0.0], "radius": 0.04, "height": 0.12}
#: The dataset's table-top height above the floor (m).
TABLE_HEIGHT = 0.75
#: The cup's position (x, y), world frame, m.
CUP_XY = (float(TARGET["position"][0]), float(TARGET["position"][1]))
#: Height of the arm base above the table top (m) in every sample: on the table plane.
BASE_ABOVE_TABLE = 0.0


def training_scene_dict(obstacles=(), cells: int | None = None, spacing: float | None = None,
                        arm: str | None = None, target: dict | None = None) -> dict:
    """A scene dict (for :func:`ease_of_reach.scene.scene_from_dict`) of the training geometry with
    ``obstacles`` (scene entries), on a grid of ``cells`` cells ``spacing`` m apart (scene defaults),
    for the arm ``arm`` (a shipped name or an arm file; None: the default), around ``target`` (a
    dataset's own cup, :func:`narrower_cup`; None: :data:`TARGET`)."""
    t = TARGET if target is None else target
    d: dict = {"table": {"height": TABLE_HEIGHT}, "target": dict(t, position=list(TARGET["position"])),
               "obstacles": [dict(o) for o in obstacles]}
    if arm is not None:
        d["arm"] = {"name": arm}
    grid = {k: v for k, v in (("cells", cells), ("spacing", spacing)) if v is not None}
    if grid:
        d["grid"] = grid
    return d


#: How much narrower than the open hand (m, across) :func:`narrower_cup` makes a dataset's cup.
CUP_MARGIN = 0.005


def narrower_cup(opening: float) -> dict | None:
    """The cup a dataset is drawn around for a hand that opens ``opening`` m, which the training cup
    (:data:`TARGET`) does not fit: of the same height and position, :data:`CUP_MARGIN` narrower than the
    opening, its radius rounded down to the millimetre (the UR3's and UR5's 0.055 m plates: radius
    0.025 m), so that such an arm still gets a dataset and a model; None where no cup of 1 cm fits. m."""
    radius = int(round((float(opening) - CUP_MARGIN) / 2.0 * 1000.0, 6)) / 1000.0
    if radius < 0.005:
        return None
    return dict(TARGET, position=list(TARGET["position"]), radius=radius)
