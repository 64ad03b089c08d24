"""What the exact engine is asked and what it answers: its options, the five statuses of a (cell,
direction) and the record of one.

NumPy only (no OMPL, coal or pinocchio), so that the cache format and the dataset's settings can be
read without loading the engine. Lengths are metres, angles radians.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Iterable

import numpy as np

#: Status of one (cell, direction), as written to ``grasps.jsonl``.
STATUSES = ("ok", "unreachable", "in_collision", "approach_blocked", "no_path")
OK, UNREACHABLE, IN_COLLISION, APPROACH_BLOCKED, NO_PATH = range(5)
#: Bump when the engine's answer for the same inputs changes: it invalidates cached empty maps.
ENGINE_VERSION = 5


@dataclass(frozen=True)
class ExactOptions:
    """Settings of the exact engine; every length in metres, every angle in radians."""

    standoff: float = 0.10  # m, pre-grasp distance back along the approach direction
    approach_step: float = 0.01  # m, spacing of the IK/collision checks along the straight approach
    padding: float = 0.01  # m, safety margin added to every environment object
    max_approach_joint_step: float = 0.25  # rad, largest joint jump between approach steps (else a branch switch)
    home_ee_xyz: tuple[float, float, float] = (0.30, 0.0, 0.42)  # m, home EE position, base frame turned toward the cup
    planning_iterations: int = 1500  # RRT-Connect iterations of one query (the deterministic budget)
    planning_time: float = 5.0  # s, wall-clock cap of one query (a safety net; the iteration budget binds first)
    max_joint_step: float = 0.01  # rad, joint-space distance between two validity checks along a motion
    max_plan_attempts: int = 2  # IK branches planned for per direction
    straight_line_first: bool = True  # try the straight joint-space segment before RRT-Connect
    top_rolls: int = 4  # rolls of the top grasp about the vertical, π/top_rolls apart (grasps.top_rolls)
    continuous_window: float = 2 * np.pi  # rad, planning range of the joints whose range exceeds it (the JACO's 1, 4, 6: ±2π), centred on home; 0 = full range
    #: an empty map whose scene and arm turn alike under a quarter turn about the target may be computed
    #: on one quadrant of its cells and turned (blocking/body.py, empty_map_with_grasps: the estimate's own
    #: empty maps); False, the default and the exact map's, computes every cell. Part of the map's key only
    #: when True, so that every other key is as it was.
    quarter_turns: bool = False

    def planner(self):
        """The OMPL settings (:class:`~ease_of_reach.planning.PlannerOptions`) these options imply."""
        from ..planning import PlannerOptions

        return PlannerOptions(planning_time=self.planning_time, max_joint_step=self.max_joint_step,
                              max_iterations=self.planning_iterations)

    def to_dict(self) -> dict:
        """Plain JSON-able dict."""
        d = asdict(self)
        d["home_ee_xyz"] = list(self.home_ee_xyz)
        if not d["quarter_turns"]:
            del d["quarter_turns"]
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "ExactOptions":
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["home_ee_xyz"] = tuple(d["home_ee_xyz"])
        return cls(**d)


@dataclass
class GraspRecord:
    """The outcome of one (cell, direction): status; ``ok`` only: the pre-grasp configuration ``q``, the
    path home → ``q``, the approach configurations ``q`` → ``grasp_q`` and ``grasp_q``, the
    configuration at the grasp (the open hand in contact with the target)."""

    ix: int
    iy: int
    direction: int
    status: int
    q: np.ndarray | None = None
    path: np.ndarray | None = None
    approach: np.ndarray | None = None  # (ok only) configurations along the straight approach, pre-grasp first, grasp_q last
    grasp_q: np.ndarray | None = None  # (ok only) the configuration at the contact (grasp) pose

    def to_json(self, base_world: Iterable[float]) -> dict:
        """The ``grasps.jsonl`` line."""
        out = {
            "ix": self.ix,
            "iy": self.iy,
            "base_world": [round(float(v), 6) for v in base_world],
            "direction": self.direction,
            "status": STATUSES[self.status],
        }
        if self.status == OK:
            out["q"] = [float(v) for v in self.q]
            out["grasp_q"] = [float(v) for v in self.grasp_q]
            out["path"] = [[float(v) for v in row] for row in self.path]
        return out
