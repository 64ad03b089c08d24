"""The UR5's estimate against its exact map on bottle scenes its plates fit (issue 29).

Three small scenes: the default table, a bottle (radius 0.025 m, height 0.15 m: 5 cm across, inside the
UR5's 5.5 cm plates) at the origin and three obstacles around it, on 12 x 12 cells 0.1 m apart (cells of
the models' own 20 x 20 grid). For each: the exact map (default engine settings, seed 0) and the
estimate of a model (default: the shipped UR5 model), their ARE (Eq. 11) and Type 1/2/3 counts, and the
estimate's wall and CPU time (this process's and its worker processes' together, from ``/proc``: the re-plan
runs on the engine's workers, which ``time.process_time`` does not see; the first scene's includes the
bottle's own empty map's grasp files where they are not cached yet, and the workers' start). ``--paths N``: the estimate re-plans where the body
check counts a direction, with RRT-Connect's budget N (``body.paths.iterations``, docs/BLOCKING.md "A
path round the obstacles"); ``--paths 0``: it does not; default: as the model file says (no shipped
model re-plans).

    ERS_CACHE_DIR=/tmp/ers-cache-x python benchmarks/ur5_bottle_are.py [--model FILE] [--arm ur5] [--workers 2]
        [--paths N]
"""

from __future__ import annotations

import argparse
import time

from cpu_time import cpu_with_workers

BOTTLE = {"position": [0.0, 0.0], "radius": 0.025, "height": 0.15}
TABLE = {"height": 0.75, "footprint": {"center": [0.4, 0.0], "size": [0.9, 1.4], "yaw": 0.0}}
SCENES = {
    "bottle1": [{"shape": "box", "position": [0.25, 0.10], "size": [0.15, 0.15, 0.20], "yaw": 0.0},
                {"shape": "cylinder", "position": [0.10, -0.22], "radius": 0.04, "height": 0.18},
                {"shape": "box", "position": [-0.05, 0.28], "size": [0.10, 0.10, 0.25], "yaw": 0.3}],
    "bottle2": [{"shape": "box", "position": [0.20, -0.05], "size": [0.12, 0.20, 0.30], "yaw": 0.0},
                {"shape": "cylinder", "position": [-0.02, -0.20], "radius": 0.05, "height": 0.22},
                {"shape": "box", "position": [0.05, 0.22], "size": [0.14, 0.14, 0.14], "yaw": 0.6}],
    "bottle3": [{"shape": "cylinder", "position": [0.18, 0.16], "radius": 0.06, "height": 0.25},
                {"shape": "box", "position": [0.30, -0.15], "size": [0.20, 0.20, 0.20], "yaw": 0.2},
                {"shape": "cylinder", "position": [0.0, -0.25], "radius": 0.035, "height": 0.15}],
}


def scene_dict(name: str, arm: str, cells: int = 12, spacing: float = 0.1) -> dict:
    """The scene ``name`` of :data:`SCENES` for ``arm`` on ``cells`` x ``cells`` cells ``spacing`` m apart."""
    return {"table": TABLE, "target": dict(BOTTLE), "obstacles": SCENES[name],
            "grid": {"cells": cells, "spacing": spacing}, "arm": {"name": arm}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="ur5")
    ap.add_argument("--model", default=None, help="a model file (default: the arm's shipped model)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cells", type=int, default=12)
    ap.add_argument("--paths", type=int, default=None,
                    help="the re-plan's RRT-Connect budget (0: no re-plan; default: the model file's)")
    args = ap.parse_args()

    from ease_of_reach.estimate import estimate, load_model, shipped_model_path
    from ease_of_reach.exact import ExactOptions, compute_exact
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.scene import scene_from_dict

    model = load_model(args.model or shipped_model_path(arm=args.arm))
    if args.paths is not None:
        from ease_of_reach.blocking.paths import PathCheck

        model = model.with_paths(PathCheck(args.paths) if args.paths > 0 else None)
    for name in SCENES:
        scene = scene_from_dict(scene_dict(name, args.arm, args.cells))
        t0 = time.perf_counter()
        exact = compute_exact(scene, ExactOptions(), seed=0, workers=args.workers, progress=False).map
        t1, c1 = time.perf_counter(), cpu_with_workers()
        est = estimate(scene, model)
        t2, c2 = time.perf_counter(), cpu_with_workers()
        acc = accuracy(est.ers, exact.ers)
        print(f"{name}: ARE {acc.are:.4f} over {acc.relevant} cells, Type 1/2/3 {acc.type1}/{acc.type2}/{acc.type3}; "
              f"CDGT_max(empty) exact {exact.cdgt_max_empty}, estimate {est.cdgt_max_empty}; "
              f"exact {t1 - t0:.1f} s, estimate {t2 - t1:.1f} s ({c2 - c1:.1f} s CPU with the workers)", flush=True)


if __name__ == "__main__":
    main()
