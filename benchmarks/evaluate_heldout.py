"""Evaluate a held-out family (benchmarks/scenes/heldout/ by default) with the shipped estimators of each scene's arm.

    nice -n 10 .venv/bin/python benchmarks/evaluate_heldout.py [--family DIR] [--out runs/eval-heldout] [--workers 2]
    nice -n 10 .venv/bin/python benchmarks/evaluate_heldout.py --family benchmarks/scenes/heldout_ur5 \\
        --out runs/eval-heldout-ur5 --workers 2 --accuracy-only --paths 1500 100 --summary benchmarks/results/heldout_ur5.json

The same as ``ers evaluate benchmarks/scenes/heldout/*.yaml --out OUT/per-direction`` and, on the same
exact maps (copied, then reused), ``... --out OUT/eq4 --model eq4``, through
:func:`ease_of_reach.evaluate.evaluate`, which also scores the family's scenes of two targets (on their
combined maps) that ``ers evaluate`` refuses. The models are those of each scene's own arm (the JACO
where a scene names none; the UR5 family's ``arm: {name: ur5}``); the Eq. 4 run is left out where no
Eq. 4 model ships for that arm. Then
``benchmarks/write_results.py ... --heldout OUT/per-direction OUT/eq4`` puts the table in
docs/RESULTS.md. Resumes: an exact map already in OUT for the same scene and settings is reused.

``--accuracy-only``: the exact maps and each estimator's ARE and Type 1/2/3 counts alone, without the
placement (which would compute each new target's fine map first) and the repeated timings; each
estimate's CPU seconds (this process and the engine's worker processes, ``cpu_time.py``) are recorded.
``--paths N ...`` (with it): also the shipped per-direction model re-planning where its body check
counts a direction (``DirectionalModel.with_paths(PathCheck(N))``, docs/BLOCKING.md "A path round the
obstacles") at each RRT-Connect budget N, on the same exact maps; its CPU seconds are a new scene's
(the targets' empty maps are already cached by the shipped model's run before it). ``--summary FILE``:
all the rows in one small JSON file (no maps).
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

FAMILY = Path(__file__).resolve().parent / "scenes" / "heldout"


def _arm_of(scene_paths) -> str | None:
    """The one arm the family's scenes name (None: the default arm); a family of mixed arms is refused."""
    from ease_of_reach.scene import load_scene

    arms = {load_scene(p).arm.name for p in scene_paths}
    if len(arms) > 1:
        raise SystemExit(f"the family's scenes name several arms: {sorted(map(str, arms))}")
    return arms.pop()


def exact_map_of(scene, path: Path, workers: int | None, progress: bool = True):
    """The exact map of ``scene`` (its targets' combined map where it has several) with default engine
    settings and seed 0, reused from ``path`` (``exact.json``, as :func:`ease_of_reach.evaluate.evaluate`
    writes it) where it is that scene's, else computed and written there."""
    from ease_of_reach.evaluate import _reusable_exact
    from ease_of_reach.exact import ENGINE_VERSION, ExactOptions, compute_exact, library_versions

    options = ExactOptions()
    m = _reusable_exact(path, scene, options, 0)
    if m is not None:
        return m
    if len(scene.targets) > 1:
        from ease_of_reach.arm.catalog import describe_arm
        from ease_of_reach.targets import compute_exact_targets

        m = compute_exact_targets(scene, options, seed=0, workers=workers, progress=progress).combined
        m.meta.update({"seed": 0, "options": options.to_dict(), "scene": scene.to_dict(),
                       **({"obstacle_files": files} if (files := scene.file_hashes()) else {}),
                       "engine_version": ENGINE_VERSION, "arm": describe_arm(scene.arm.name).identity(),
                       "versions": library_versions()})
    else:
        m = compute_exact(scene, options, seed=0, workers=workers, progress=progress).map
    path.parent.mkdir(parents=True, exist_ok=True)
    m.save(path)
    return m


_REPLAN = {}


def _replan_on(scene) -> None:
    """Make the estimate's re-plan (``blocking.paths.lost_pairs``) of ``scene`` run anew, not read from the
    user cache (``keep=False``), so that its CPU time is a new scene's, with the scene's own obstacles (a
    mesh as the mesh, whose hull the engine checks). The estimate itself passes them since 2026-12-25
    (``DirectionalModel._grasps``; before, it passed a mesh's towers, which overlap one another, and the
    engine's scene refused them: ``obstacles[k]: overlaps obstacles[j]``); the figures of
    docs/RESULTS.md were measured through this wrapper."""
    import ease_of_reach.blocking.paths as paths

    if "lost_pairs" not in _REPLAN:
        _REPLAN["lost_pairs"] = paths.lost_pairs

        def lost_pairs(empty_key, obstacles, cup_xy, counted, check, keep=True, progress=True, workers=None):
            own = _REPLAN["scene"]
            for i in range(len(own.targets)):  # the single-target scene of the target at cup_xy
                one = own.for_target(i) if len(own.targets) > 1 else own
                if tuple(map(float, one.target.position)) == tuple(map(float, cup_xy)):
                    obstacles = one.obstacles
                    break
            else:
                raise AssertionError(f"no target of the scene at {cup_xy}")
            return _REPLAN["lost_pairs"](empty_key, obstacles, cup_xy, counted, check, keep=False, progress=False,
                                         workers=workers)

        paths.lost_pairs = lost_pairs
    _REPLAN["scene"] = scene


def accuracy_only(scene_paths, out: Path, workers: int | None, paths: list[int], summary: Path | None) -> int:
    """Exact maps, then the shipped per-direction and Eq. 4 estimates and the re-plans at each budget of
    ``paths``: ARE, Type 1/2/3 and CPU seconds per scene, printed and written to ``out/accuracy.json``."""
    from cpu_time import cpu_with_workers

    from ease_of_reach.estimate import estimate, load_model, shipped_model_path
    from ease_of_reach.evaluate import shifted
    from ease_of_reach.fileio import atomic_write_text
    from ease_of_reach.metrics import accuracy
    from ease_of_reach.scene import load_scene

    arm = _arm_of(scene_paths)
    scenes = [(Path(p).stem, load_scene(p)) for p in scene_paths]
    exact = {}
    for name, sc in scenes:
        t = time.perf_counter()
        exact[name] = exact_map_of(sc, out / name / "exact.json", workers)
        print(f"{name}: exact map ({exact[name].seconds or time.perf_counter() - t:.0f} s), "
              f"CDGT_max(empty) {exact[name].cdgt_max_empty}", flush=True)
    shipped = load_model(arm=arm)
    runs = {"per-direction": shipped}
    if shipped_model_path(arm, "eq4").is_file():
        runs["eq4"] = load_model("eq4", arm=arm)
    if paths:
        from ease_of_reach.blocking.paths import PathCheck

        runs.update({f"paths{n}": shipped.with_paths(PathCheck(n)) for n in paths})
    result = {"family": str(Path(scene_paths[0]).parent), "arm": arm or "jaco", "grid": None,
              "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "runs": {}}
    for kind, model in runs.items():
        rows = []
        for name, sc in scenes:
            if kind.startswith("paths"):
                _replan_on(sc)
            c0, t0 = cpu_with_workers(), time.perf_counter()
            est = estimate(sc, model)
            c1, t1 = cpu_with_workers(), time.perf_counter()
            row = {"scene": name, "obstacles": len(sc.obstacles), "targets": len(sc.targets),
                   **accuracy(est.ers, exact[name].ers).to_dict(), "cpu_seconds": round(c1 - c0, 3),
                   "wall_seconds": round(t1 - t0, 3)}
            if not kind.startswith("paths"):  # a new scene's cost once the targets' empty maps are cached
                c2 = cpu_with_workers()
                estimate(shifted(sc), model)
                row["cpu_seconds_new_scene"] = round(cpu_with_workers() - c2, 3)
            rows.append(row)
            print(f"{kind} {name}: ARE {row['are']:.4f} ({row['type1']}/{row['type2']}/{row['type3']}), "
                  f"{row['cpu_seconds']:.2f} CPU-s", flush=True)
        mean = sum(r["are"] for r in rows) / len(rows)
        result["runs"][kind] = {"mean_are": mean, "largest_are": max(r["are"] for r in rows), "scenes": rows}
        print(f"{kind}: mean ARE {mean:.4f}", flush=True)
    g = scenes[0][1].grid
    result["grid"] = {"cells": g.cells, "spacing": g.spacing}
    text = json.dumps(result, indent=1) + "\n"
    atomic_write_text(out / "accuracy.json", text)
    if summary is not None:
        summary.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(summary, text)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--family", type=Path, default=FAMILY,
                    help="the family's folder (default benchmarks/scenes/heldout; the second: .../heldout2)")
    ap.add_argument("--out", type=Path, default=Path("runs/eval-heldout"))
    ap.add_argument("--workers", type=int, default=None, help="exact-engine processes (default: all cores)")
    ap.add_argument("--accuracy-only", action="store_true",
                    help="the exact maps and each estimate's ARE alone: no placement, no repeated timings")
    ap.add_argument("--paths", type=int, nargs="*", default=[],
                    help="with --accuracy-only: also the re-plan at these RRT-Connect budgets")
    ap.add_argument("--summary", type=Path, default=None, help="with --accuracy-only: also write the rows here (JSON)")
    args = ap.parse_args(argv)
    scenes = sorted(str(p) for p in args.family.glob("heldout*.yaml"))
    if not scenes:
        ap.error(f"{args.family}: no heldout*.yaml scene in it")
    if args.accuracy_only:
        return accuracy_only(scenes, args.out, args.workers, args.paths, args.summary)
    if args.paths or args.summary:
        ap.error("--paths and --summary need --accuracy-only")

    from ease_of_reach.estimate import load_model, shipped_model_path
    from ease_of_reach.evaluate import evaluate

    arm = _arm_of(scenes)
    first, eq4 = args.out / "per-direction", args.out / "eq4"
    rows = evaluate(scenes, first, workers=args.workers, progress=True)
    if not shipped_model_path(arm, "eq4").is_file():
        for r in rows:
            print(f"{r['scene']}: ARE {r['are']:.3f} ({r['type1']}/{r['type2']}/{r['type3']}); no Eq. 4 model ships "
                  f"for the arm {arm}")
        return 0
    for r in rows:
        (eq4 / r["scene"]).mkdir(parents=True, exist_ok=True)
        shutil.copy(first / r["scene"] / "exact.json", eq4 / r["scene"] / "exact.json")
    rows4 = evaluate(scenes, eq4, workers=args.workers, model=load_model(shipped_model_path(arm, kind="eq4")))
    for r, r4 in zip(rows, rows4):
        print(f"{r['scene']}: ARE {r['are']:.3f} ({r['type1']}/{r['type2']}/{r['type3']}), "
              f"Eq. 4 {r4['are']:.3f} ({r4['type1']}/{r4['type2']}/{r4['type3']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
