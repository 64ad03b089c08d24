"""Several targets' maps on one grid, combined: the weighted mean and the minimum over the targets.

Each target's map is the single-target map of :meth:`~ease_of_reach.scene.Scene.for_target` (the estimate's,
:func:`ease_of_reach.estimate.estimate_targets`, or the exact engine's, :func:`ease_of_reach.targets.compute_exact_targets`);
this module only combines them (:mod:`ease_of_reach.targets` has the rules). Lengths are metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import ErsError
from .grid import ErsMap

#: What ``place`` may maximise over the targets: the weighted mean ERS, or the minimum over the targets.
OBJECTIVES = ("weighted", "min")


def target_dir_name(i: int) -> str:
    """The folder of target ``i``'s outputs in ``--out``: ``target-<i>`` (0 is the primary)."""
    return f"target-{i}"


def combine_values(values: np.ndarray, weights: np.ndarray, objective: str = "weighted") -> np.ndarray:
    """Combine per-target values ``values`` (n_targets, ...) with ``weights`` (n_targets,): their
    weighted mean (``objective="weighted"``, weights normalised to sum 1) or their minimum (``"min"``)."""
    v = np.asarray(values, dtype=float)
    if objective == "min":
        return v.min(axis=0)
    if objective != "weighted":
        raise ErsError(f"objective: must be one of {', '.join(OBJECTIVES)} (got {objective!r})")
    w = np.asarray(weights, dtype=float)
    w = w / w.sum()
    return np.tensordot(w, v, axes=1)


@dataclass
class TargetMaps:
    """Every target's map and their combinations, on one grid: ``maps[i]`` target i's (the map of
    ``scene.for_target(i)``), ``combined`` the weighted mean (``meta["combined"]`` says so, and
    ``meta["ers_min"]`` holds the minimum over the targets), ``minimum`` the minimum (ny, nx);
    ``results`` the exact engine's results (records) per target, None for an estimate."""

    scene: object
    maps: list[ErsMap]
    combined: ErsMap
    minimum: np.ndarray
    results: list | None = field(default=None)

    @property
    def weights(self) -> np.ndarray:
        """The targets' weights, normalised to sum 1."""
        return self.scene.weights


def combine(scene, maps: list[ErsMap], seconds: float | None = None) -> tuple[ErsMap, np.ndarray]:
    """The combined map of per-target ``maps`` of ``scene`` (the weighted mean, same ``kind``, no CDGT) and
    the minimum over the targets (ny, nx). The maps must be on the same cells (they are, from
    :meth:`~ease_of_reach.scene.Scene.for_target`); else an :class:`ErsError`."""
    first = maps[0]
    for i, m in enumerate(maps[1:], start=1):
        if not (np.array_equal(m.x, first.x) and np.array_equal(m.y, first.y)):
            raise ErsError(f"target {i}: its map is not on the cells of target 0's (internal error)")
    stack = np.stack([np.asarray(m.ers, dtype=float) for m in maps])
    w = scene.weights
    ers = combine_values(stack, w, "weighted")
    minimum = stack.min(axis=0)
    meta = {"combined": {"of": "weighted mean of the targets' ERS, sum_i w_i ERS_i / sum_i w_i",
                         "targets": len(maps), "weights": [float(t.weight) for t in scene.targets],
                         "maps": [f"{target_dir_name(i)}/map.json" for i in range(len(maps))]},
            "ers_min": [[float(v) for v in row] for row in minimum]}
    if any("scene" in m.meta for m in maps):
        meta["scene"] = scene.to_dict()
    out = ErsMap(kind=first.kind, x=np.asarray(first.x), y=np.asarray(first.y), ers=ers, cdgt=None,
                 cdgt_max_empty=None, directions=first.directions,
                 seconds=float(sum(m.seconds for m in maps) if seconds is None else seconds), meta=meta)
    return out, minimum
